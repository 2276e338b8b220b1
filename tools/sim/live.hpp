#pragma once
// occ4d-sim --publish: plays continuous drives (occ4d::sim::LiveDrive) to occ4d-server over DDS
// through occ4d::client::FramePublisher, as observations (for the server's own forecaster) or as
// oracle forecasts (the ground truth of the next f steps), at real time or faster.

#include <CLI/CLI.hpp>
#include <chrono>
#include <iostream>
#include <thread>

#include "occ4d/client/publisher.hpp"
#include "occ4d/sim/live_drive.hpp"
#include "occ4d/sim/progress.hpp"

namespace occ4d::sim {

struct LiveOptions {
  bool publish = false;
  int domain = 0;
  double rate = 1.0;  ///< x real time; 0 = as fast as the server takes them
  std::string mode = "observed";
  double duration = 30.0;  ///< s per drive
  double wait = 10.0;      ///< s to wait for a server
  std::string source = "occ4d-sim";
};

inline void addLiveOptions(CLI::App& app, LiveOptions& o) {
  app.add_flag("--publish", o.publish,
               "publish live over DDS instead of writing files (-n = number of drives)");
  app.add_option("--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  app.add_option("--rate", o.rate, "playback speed, x real time (0 = as fast as possible)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--mode", o.mode, "observed (perception frames) or oracle (ground-truth forecasts)")
      ->check(CLI::IsMember({"observed", "oracle"}))
      ->capture_default_str();
  app.add_option("--duration", o.duration, "seconds of driving per drive")
      ->check(CLI::Range(1.0, 3600.0))
      ->capture_default_str();
  app.add_option("--wait", o.wait, "seconds to wait for occ4d-server")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--source", o.source, "source id of the published frames")->capture_default_str();
}

inline int runLive(const SequenceParams& params, uint64_t seed, uint64_t first, int count,
                   const LiveOptions& o, bool quiet) {
  client::Options copts;
  copts.domain_id = o.domain;
  client::FramePublisher pub(copts);
  if (!pub.waitForServer(std::chrono::milliseconds(int64_t(o.wait * 1000.0)))) {
    std::cerr << "occ4d-sim: no occ4d-server answered on DDS domain " << o.domain << " within " << o.wait
              << " s (start it, or check --domain)\n";
    return 1;
  }
  const int steps_per_drive = int(std::floor(o.duration / params.dt + 1e-9)) + 1;
  ProgressBar bar("occ4d-sim live", size_t(count) * size_t(steps_per_drive), !quiet);
  const auto start = std::chrono::steady_clock::now();
  uint64_t seq = 0;
  double offset = 0.0;  // drives follow each other in time
  size_t sent = 0;
  for (int i = 0; i < count; ++i) {
    const LiveDrive drive(params, seed, first + uint64_t(i), o.duration);
    for (int k = 0; k < drive.steps(); ++k) {
      const double stamp = offset + k * params.dt;
      if (o.rate > 0.0)
        std::this_thread::sleep_until(start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                  std::chrono::duration<double>(stamp / o.rate)));
      if (o.mode == "oracle") {
        ForecastFrame f = drive.oracle(k, params.future, o.source, seq++);
        f.stamp = stamp;
        pub.publish(f);
      } else {
        ObservedFrame f = drive.observed(k);
        f.stamp = stamp;
        pub.publish(f, o.source, seq++);
      }
      bar.update(++sent);
    }
    offset += drive.steps() * params.dt;
  }
  bar.finish();
  if (!quiet)
    std::cerr << "occ4d-sim: published " << sent << " " << o.mode << " frames on domain " << o.domain << "\n";
  return 0;
}

}  // namespace occ4d::sim
