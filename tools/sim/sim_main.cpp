// occ4d-sim: generates a set of Cam4DOcc-style sequences from seeded procedural driving scenes
// (files, docs/SIMULATOR.md), or plays them live over DDS to occ4d-server.

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "occ4d/sim/progress.hpp"
#include "occ4d/sim/sequence.hpp"
#include "occ4d/sim/sequence_io.hpp"

#ifdef OCC4D_SIM_WITH_CLIENT
#include "live.hpp"
#endif

namespace fs = std::filesystem;
using namespace occ4d;
using namespace occ4d::sim;

int main(int argc, char** argv) {
  CLI::App app{"occ4d-sim: seeded driving scenes with Cam4DOcc-style ground truth"};
  std::string out_dir, grid_name = "coarse", layout = "random";
  uint64_t seed = 0, first = 0;
  int count = 100;
  int jobs = int(std::min(2u, std::max(1u, std::thread::hardware_concurrency())));
  bool quiet = false, force = false, no_observation = false, no_occlusion = false;
  SequenceParams params;
  app.add_option("-o,--out", out_dir, "output directory (one sub-directory per sequence)");
  app.add_option("-n,--count", count, "number of sequences")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--seed", seed, "seed of the set; sequence i uses Rng(seed, i)")->capture_default_str();
  app.add_option("--first", first, "index of the first sequence")->capture_default_str();
  app.add_option("--grid", grid_name, "coarse (200x200x16, 0.512 m) or fine (512x512x40, 0.2 m)")
      ->check(CLI::IsMember({"coarse", "fine"}))
      ->capture_default_str();
  app.add_option("--history", params.history, "past frames h")
      ->check(CLI::Range(0, 20))
      ->capture_default_str();
  app.add_option("--future", params.future, "future frames f (the paper uses 4 and 6)")
      ->check(CLI::Range(1, 20))
      ->capture_default_str();
  app.add_option("--dt", params.dt, "seconds between frames")
      ->check(CLI::Range(0.05, 5.0))
      ->capture_default_str();
  app.add_option("--layout", layout, "random, straight, curve or intersection")
      ->check(CLI::IsMember({"random", "straight", "curve", "intersection"}))
      ->capture_default_str();
  app.add_option("--min-vehicles", params.scene.min_vehicles)
      ->check(CLI::Range(0, 200))
      ->capture_default_str();
  app.add_option("--max-vehicles", params.scene.max_vehicles)
      ->check(CLI::Range(0, 200))
      ->capture_default_str();
  app.add_option("--max-pedestrians", params.scene.max_pedestrians)
      ->check(CLI::Range(0, 200))
      ->capture_default_str();
  app.add_option("--max-cyclists", params.scene.max_cyclists)
      ->check(CLI::Range(0, 200))
      ->capture_default_str();
  app.add_option("--max-parked", params.scene.max_parked)->check(CLI::Range(0, 200))->capture_default_str();
  app.add_option("--traffic-speed-scale", params.scene.traffic_speed_scale,
                 "desired speeds of vehicles and cyclists x this (< 1: slow, queueing traffic)")
      ->check(CLI::Range(0.05, 2.0))
      ->capture_default_str();
  app.add_flag("--no-observation-noise", no_observation,
               "observations are the ground truth (no occlusion, dropout, ...)");
  app.add_flag("--no-occlusion", no_occlusion, "observation model without occlusion");
  std::string sensor = "voxel";
  app.add_option("--sensor", sensor,
                 "whose scan rings sample the ground: voxel (all ground seen), nuscenes32 (HDL-32E) or "
                 "pandar64")
      ->check(CLI::IsMember(sensorNames()))
      ->capture_default_str();
  app.add_option("--obs-range", params.observation.max_range, "sensor range (m)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--obs-dropout", params.observation.dropout)
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--obs-far-dropout", params.observation.far_dropout)
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--obs-false-positives", params.observation.false_positive_rate,
                 "false voxels per seen voxel")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--obs-flow-noise", params.observation.flow_noise, "sd of flow noise (m)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("-j,--jobs", jobs, "worker threads")->check(CLI::Range(1, 64))->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "no progress bar");
  app.add_flag("-f,--force", force, "write into an output directory that already holds sequences");
#ifdef OCC4D_SIM_WITH_CLIENT
  LiveOptions live;
  addLiveOptions(app, live);
#endif
  CLI11_PARSE(app, argc, argv);

  params.grid = grid_name == "fine" ? GridSpec::fine() : GridSpec::coarse();
  if (layout != "random") params.scene.layout = layoutFromName(layout);
  if (no_observation) params.observation.enabled = false;
  if (no_occlusion) params.observation.occlusion = false;
  params.observation.sensor = *sensorFromName(sensor);
  if (const Status st = params.isValid(); !st.ok()) {
    std::cerr << "occ4d-sim: invalid settings: " << st.message << "\n";
    return 2;
  }
#ifdef OCC4D_SIM_WITH_CLIENT
  if (live.publish) return runLive(params, seed, first, count, live, quiet);
#endif
  if (out_dir.empty()) {
    std::cerr << "occ4d-sim: --out DIR is required (where to write the sequences)\n";
    return 2;
  }
  std::error_code ec;
  if (fs::exists(out_dir, ec) && !fs::is_directory(out_dir, ec)) {
    std::cerr << "occ4d-sim: " << out_dir << " exists and is not a directory\n";
    return 2;
  }
  if (!force && fs::exists(fs::path(out_dir) / "dataset.json", ec)) {
    std::cerr << "occ4d-sim: " << out_dir << " already holds a dataset; pass --force to overwrite it\n";
    return 2;
  }
  fs::create_directories(out_dir, ec);
  if (ec) {
    std::cerr << "occ4d-sim: cannot create " << out_dir << ": " << ec.message() << "\n";
    return 1;
  }

  const auto t0 = std::chrono::steady_clock::now();
  ProgressBar bar("occ4d-sim", size_t(count), !quiet);
  std::atomic<int> next{0}, done{0};
  std::mutex err_mutex;
  std::string first_error;
  std::vector<std::string> names(static_cast<size_t>(count));
  std::vector<std::string> layouts(static_cast<size_t>(count));
  auto worker = [&] {
    for (int i = next++; i < count; i = next++) {
      const SequenceData seq = generateSequence(params, seed, first + uint64_t(i));
      if (Status st = writeSequence(seq, (fs::path(out_dir) / seq.name).string()); !st.ok()) {
        std::lock_guard<std::mutex> lock(err_mutex);
        if (first_error.empty()) first_error = std::move(st.message);
        next = count;
      }
      names[size_t(i)] = seq.name;
      layouts[size_t(i)] = seq.layout;
      bar.update(size_t(++done));
    }
  };
  std::vector<std::thread> pool;
  for (int k = 0; k < std::min(jobs, count); ++k) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  bar.finish();
  if (!first_error.empty()) {
    std::cerr << "occ4d-sim: " << first_error << "\n";
    return 1;
  }
  nlohmann::ordered_json index;
  index["format"] = "occ4d-sim-dataset/1";
  index["seed"] = seed;
  index["first"] = first;
  index["count"] = count;
  index["grid"] = grid_name;
  index["dt"] = params.dt;
  index["history"] = params.history;
  index["future"] = params.future;
  index["layout"] = layout;
  index["observation_model"] = params.observation.enabled;
  nlohmann::ordered_json seqs = nlohmann::ordered_json::array();
  for (int i = 0; i < count; ++i)
    seqs.push_back({{"name", names[size_t(i)]}, {"layout", layouts[size_t(i)]}});
  index["sequences"] = seqs;
  std::ofstream(fs::path(out_dir) / "dataset.json") << index.dump(1) << "\n";
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!quiet)
    std::cerr << "occ4d-sim: wrote " << count << " sequences to " << out_dir << " in " << secs << " s\n";
  return 0;
}
