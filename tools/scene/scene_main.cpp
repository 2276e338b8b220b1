// occ4d-scene: publishes the built-in moving-box scene to occ4d-server over DDS, as oracle
// forecasts (its exact future) or as observations for the server's own forecaster.

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <thread>

#include "occ4d/client/publisher.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/scene/box_scene.hpp"

int main(int argc, char** argv) {
  CLI::App app{"occ4d-scene: publish the built-in moving-box scene to occ4d-server."};
  int domain = 0, frames = 6, horizon = 6;
  double rate = 2.0, dt = 0.5, start = 0.0;
  std::string grid_name = "coarse", mode = "oracle", source = "occ4d-scene";
  bool truth = false;
  app.add_option("-d,--domain", domain, "DDS domain id")->check(CLI::Range(0, 232));
  app.add_option("-n,--frames", frames, "frames to publish (one every dt of scene time)")
      ->check(CLI::PositiveNumber);
  app.add_option("-r,--rate", rate, "frames per wall-clock second (0 = as fast as the server takes them)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--dt", dt, "scene time between frames and forecast steps (s)")->check(CLI::PositiveNumber);
  app.add_option("--start", start, "scene time of the first frame (s)");
  app.add_option("-f,--horizon", horizon, "forecast steps f (oracle mode)")->check(CLI::Range(1, 15));
  app.add_option("-g,--grid", grid_name, "coarse (200x200x16) or fine (512x512x40)")
      ->check(CLI::IsMember({"coarse", "fine"}));
  app.add_option("-m,--mode", mode, "oracle: publish exact forecasts; observed: publish observations")
      ->check(CLI::IsMember({"oracle", "observed"}));
  app.add_option("--source", source, "source id of the frames");
  app.add_flag("--truth", truth,
               "print where each object is at each published time and exit without publishing");
  CLI11_PARSE(app, argc, argv);

  const occ4d::scene::BoxScene scene = occ4d::scene::BoxScene::demo();
  const occ4d::GridSpec grid = grid_name == "fine" ? occ4d::GridSpec::fine() : occ4d::GridSpec::coarse();
  if (truth) {
    for (int i = 0; i < frames + horizon; ++i) {
      const double t = start + i * dt;
      std::printf("t=%.2f ego=(%.2f, 0.00)", t, scene.egoPoseAt(t).translation().x());
      for (const auto& b : scene.boxes)
        std::printf("  %s=(%.2f, %.2f)", b.name.c_str(), b.centerAt(t).x(), b.centerAt(t).y());
      std::printf("\n");
    }
    return 0;
  }
  try {
    occ4d::client::Options options;
    options.domain_id = domain;
    occ4d::client::FramePublisher publisher(options);
    if (!publisher.waitForServer(std::chrono::seconds(10))) {
      std::cerr << "occ4d-scene: no occ4d-server on DDS domain " << domain << " within 10 s\n";
      return 1;
    }
    const auto period =
        rate > 0 ? std::chrono::duration<double>(1.0 / rate) : std::chrono::duration<double>(0);
    auto next = std::chrono::steady_clock::now();
    for (int i = 0; i < frames; ++i) {
      const double t = start + i * dt;
      if (mode == "oracle")
        publisher.publish(scene.forecast(t, uint32_t(horizon), dt, grid, source, uint64_t(i)));
      else
        publisher.publish(scene.observe(t, grid), source, uint64_t(i));
      std::fprintf(stderr, "\rocc4d-scene: published %s frame %d/%d (t = %.2f s)", mode.c_str(), i + 1,
                   frames, t);
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      std::this_thread::sleep_until(next);
    }
    std::fprintf(stderr, "\n");
    // Reliable delivery: give the last (multi-megabyte) frame time to be acknowledged.
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  } catch (const std::exception& e) {
    std::cerr << "occ4d-scene: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
