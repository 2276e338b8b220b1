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

#include "live.hpp"
#include "occ4d/sim/progress.hpp"
#include "occ4d/sim/sequence.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using namespace occ4d::sim;

namespace {

/// What the command line asks for; the defaults are those --help shows.
struct SimOptions {
  std::string out_dir;
  std::string grid_name = "coarse";
  std::string layout = "random";
  uint64_t seed = 0;
  uint64_t first = 0;
  int count = 100;
  int jobs = int(std::min(2u, std::max(1u, std::thread::hardware_concurrency())));
  bool quiet = false;
  bool force = false;
  bool no_observation = false;
  bool no_occlusion = false;
  std::string sensor = "voxel";
  std::string traffic = "default";
  SequenceParams params;
};

/// The set's shape, the scene's traffic and the observation model's options.
void addSceneOptions(CLI::App& app, SimOptions& o) {
  SequenceParams& params = o.params;
  app.add_option("-o,--out", o.out_dir, "output directory (one sub-directory per sequence)");
  app.add_option("-n,--count", o.count, "number of sequences")
      ->check(CLI::Range(1, 1000000))
      ->capture_default_str();
  app.add_option("--seed", o.seed, "seed of the set; sequence i uses Rng(seed, i)")->capture_default_str();
  app.add_option("--first", o.first, "index of the first sequence")->capture_default_str();
  app.add_option("--grid", o.grid_name, "coarse (200x200x16, 0.512 m) or fine (512x512x40, 0.2 m)")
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
  app.add_option("--layout", o.layout, "random, straight, curve or intersection")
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
  app.add_option("--traffic", o.traffic,
                 "default, or real-span: per scene slower or faster traffic, more parked cars and standing "
                 "pedestrians, spanning the real nuScenes and PandaSet sequences")
      ->check(CLI::IsMember({"default", "real-span"}))
      ->capture_default_str();
}

/// The observation model's options, and how the set is written.
void addObservationAndRunOptions(CLI::App& app, SimOptions& o) {
  ObservationParams& obs = o.params.observation;
  app.add_flag("--no-observation-noise", o.no_observation,
               "observations are the ground truth (no occlusion, dropout, ...)");
  app.add_flag("--no-occlusion", o.no_occlusion, "observation model without occlusion");
  app.add_option("--sensor", o.sensor,
                 "voxel (all ground seen), nuscenes32 or pandar64 (whose scan rings sample the ground), "
                 "nuscenes32-rays or pandar64-rays (the sensor's rays cast against the scene)")
      ->check(CLI::IsMember(sensorNames()))
      ->capture_default_str();
  app.add_option("--obs-range", obs.max_range, "sensor range (m)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--obs-dropout", obs.dropout)->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--obs-far-dropout", obs.far_dropout)->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app.add_option("--obs-false-positives", obs.false_positive_rate, "false voxels per seen voxel")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("--obs-flow-noise", obs.flow_noise, "sd of flow noise (m)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--obs-range-noise", obs.range_noise, "sd of the range of a return (m; -rays sensors)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app.add_option("-j,--jobs", o.jobs, "worker threads")->check(CLI::Range(1, 64))->capture_default_str();
  app.add_flag("-q,--quiet", o.quiet, "no progress bar");
  app.add_flag("-f,--force", o.force, "write into an output directory that already holds sequences");
}

/// The sequence parameters from the named options (grid, layout, sensor, observation switches),
/// or why they are invalid.
Status applyOptions(SimOptions& o) {
  SequenceParams& params = o.params;
  params.grid = o.grid_name == "fine" ? GridSpec::fine() : GridSpec::coarse();
  if (o.layout != "random") params.scene.layout = layoutFromName(o.layout);
  if (o.no_observation) params.observation.enabled = false;
  if (o.no_occlusion) params.observation.occlusion = false;
  params.observation.sensor = *sensorFromName(o.sensor);
  params.scene.traffic = *trafficFromName(o.traffic);
  return params.isValid();
}

/// 0 when --out names a directory that may be written (created if missing), else the exit code:
/// 2 for a wrong --out, 1 when it cannot be created (the reason on stderr).
int prepareOutputDirectory(const SimOptions& o) {
  if (o.out_dir.empty()) {
    std::cerr << "occ4d-sim: --out DIR is required (where to write the sequences)\n";
    return 2;
  }
  std::error_code ec;
  if (fs::exists(o.out_dir, ec) && !fs::is_directory(o.out_dir, ec)) {
    std::cerr << "occ4d-sim: " << o.out_dir << " exists and is not a directory\n";
    return 2;
  }
  if (!o.force && fs::exists(fs::path(o.out_dir) / "dataset.json", ec)) {
    std::cerr << "occ4d-sim: " << o.out_dir << " already holds a dataset; pass --force to overwrite it\n";
    return 2;
  }
  fs::create_directories(o.out_dir, ec);
  if (ec) {
    std::cerr << "occ4d-sim: cannot create " << o.out_dir << ": " << ec.message() << "\n";
    return 1;
  }
  return 0;
}

/// Name and layout of each sequence written, in index order.
struct WrittenSequences {
  std::vector<std::string> names;
  std::vector<std::string> layouts;
};

/// Generates and writes the -n sequences on -j worker threads, with a progress bar; or the first
/// write error (the workers then stop taking sequences).
StatusOr<WrittenSequences> writeSequences(const SimOptions& o) {
  const int count = o.count;
  ProgressBar bar("occ4d-sim", size_t(count), !o.quiet);
  std::atomic<int> next{0}, done{0};
  std::mutex err_mutex;
  std::string first_error;
  WrittenSequences written;
  written.names.resize(static_cast<size_t>(count));
  written.layouts.resize(static_cast<size_t>(count));
  auto worker = [&] {
    for (int i = next++; i < count; i = next++) {
      const SequenceData seq = generateSequence(o.params, o.seed, o.first + uint64_t(i));
      if (Status st = writeSequence(seq, (fs::path(o.out_dir) / seq.name).string()); !st.ok()) {
        std::lock_guard<std::mutex> lock(err_mutex);
        if (first_error.empty()) first_error = std::move(st.message);
        next = count;
      }
      written.names[size_t(i)] = seq.name;
      written.layouts[size_t(i)] = seq.layout;
      bar.update(size_t(++done));
    }
  };
  std::vector<std::thread> pool;
  for (int k = 0; k < std::min(o.jobs, count); ++k) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  bar.finish();
  if (!first_error.empty()) return Status::error(first_error);
  return written;
}

/// The set's index, dataset.json: how it was made and its sequences in order.
void writeDatasetIndex(const SimOptions& o, const WrittenSequences& written) {
  nlohmann::ordered_json index;
  index["format"] = "occ4d-sim-dataset/1";
  index["seed"] = o.seed;
  index["first"] = o.first;
  index["count"] = o.count;
  index["grid"] = o.grid_name;
  index["dt"] = o.params.dt;
  index["history"] = o.params.history;
  index["future"] = o.params.future;
  index["layout"] = o.layout;
  index["observation_model"] = o.params.observation.enabled;
  // Only sets that differ from the defaults say so: the default sets' index stays as it was.
  if (castsRays(o.params.observation.sensor)) index["sensor"] = o.sensor;
  if (o.params.scene.traffic != TrafficMix::kDefault) index["traffic"] = o.traffic;
  nlohmann::ordered_json seqs = nlohmann::ordered_json::array();
  for (int i = 0; i < o.count; ++i)
    seqs.push_back({{"name", written.names[size_t(i)]}, {"layout", written.layouts[size_t(i)]}});
  index["sequences"] = seqs;
  std::ofstream(fs::path(o.out_dir) / "dataset.json") << index.dump(1) << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"occ4d-sim: seeded driving scenes with Cam4DOcc-style ground truth"};
  SimOptions o;
  addSceneOptions(app, o);
  addObservationAndRunOptions(app, o);
  LiveOptions live;
  addLiveOptions(app, live);
  CLI11_PARSE(app, argc, argv);

  if (const Status st = applyOptions(o); !st.ok()) {
    std::cerr << "occ4d-sim: invalid settings: " << st.message << "\n";
    return 2;
  }
  if (live.publish) return runLive(o.params, o.seed, o.first, o.count, live, o.quiet);
  if (const int rc = prepareOutputDirectory(o); rc != 0) return rc;
  const auto t0 = std::chrono::steady_clock::now();
  const StatusOr<WrittenSequences> written = writeSequences(o);
  if (!written.ok()) {
    std::cerr << "occ4d-sim: " << written.status().message << "\n";
    return 1;
  }
  writeDatasetIndex(o, *written);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!o.quiet)
    std::cerr << "occ4d-sim: wrote " << o.count << " sequences to " << o.out_dir << " in " << secs << " s\n";
  return 0;
}
