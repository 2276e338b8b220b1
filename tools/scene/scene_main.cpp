// occ4d-scene: publishes the built-in moving-box scene to occ4d-server over DDS, as oracle
// forecasts (its exact future) or as observations for the server's own forecaster, then waits for
// the server's verdict on each frame (FramePublisher::verdict) and says what the server did: exit
// 0 when every frame was accepted, 2 when one was refused (with the server's reason), 3 when a
// verdict did not come within --verdict-timeout, 1 on other errors (no server).

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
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
  double verdict_timeout = 30.0;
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
  app.add_option("--verdict-timeout", verdict_timeout,
                 "seconds to wait, after the last frame, for the server's verdict on every frame (exit 2 "
                 "when one is refused, 3 when a verdict does not come)")
      ->check(CLI::PositiveNumber);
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
    const bool observation = mode != "oracle";
    // The server acknowledges every frame (accepted, or refused with a reason): collect the
    // verdicts as they come, so that what is reported is what the server did, not what was sent.
    std::map<int, occ4d::client::FramePublisher::Verdict> verdicts;
    int next_unresolved = 0;
    auto collect = [&](std::chrono::milliseconds wait, int upto) {
      for (; next_unresolved < upto; ++next_unresolved) {
        const auto v = publisher.verdict(source, uint64_t(next_unresolved), wait, observation);
        if (!v) return;
        verdicts[next_unresolved] = *v;
      }
    };
    auto next = std::chrono::steady_clock::now();
    for (int i = 0; i < frames; ++i) {
      const double t = start + i * dt;
      if (mode == "oracle")
        publisher.publish(scene.forecast(t, uint32_t(horizon), dt, grid, source, uint64_t(i)));
      else
        publisher.publish(scene.observe(t, grid), source, uint64_t(i));
      std::fprintf(stderr, "\rocc4d-scene: published %s frame %d/%d (t = %.2f s)", mode.c_str(), i + 1,
                   frames, t);
      collect(std::chrono::milliseconds(0), i);  // what has come so far (the publisher keeps 4096)
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      std::this_thread::sleep_until(next);
    }
    std::fprintf(stderr, "\n");
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                               std::chrono::duration<double>(verdict_timeout));
    for (int i = next_unresolved; i < frames; ++i) {  // a lost frame's wait must not hide later verdicts
      const auto left = std::max(
          std::chrono::milliseconds(0),
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
      if (const auto v = publisher.verdict(source, uint64_t(i), left, observation)) verdicts[i] = *v;
    }
    int accepted = 0, refused = 0;
    for (const auto& [i, v] : verdicts) {
      if (v.accepted) {
        ++accepted;
        continue;
      }
      if (++refused <= 10)
        std::fprintf(stderr,
                     "occ4d-scene: the server refused %s frame %d (sequence %d, t = %.2f s): %s: %s\n",
                     mode.c_str(), i + 1, i, start + i * dt, v.reason.c_str(), v.message.c_str());
    }
    if (refused > 10) std::fprintf(stderr, "occ4d-scene: ... and %d more refused\n", refused - 10);
    const int missing = frames - accepted - refused;
    std::fprintf(stderr, "occ4d-scene: the server accepted %d of %d frames, refused %d", accepted, frames,
                 refused);
    if (missing > 0)
      std::fprintf(stderr,
                   ", no verdict on %d within %.1f s (lost before the server read them, or it is slower)",
                   missing, verdict_timeout);
    std::fprintf(stderr, "\n");
    if (refused > 0) return 2;
    if (missing > 0) return 3;
  } catch (const std::exception& e) {
    std::cerr << "occ4d-scene: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
