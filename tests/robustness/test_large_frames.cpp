// Issue 30 D4: the largest legal frames, and samples larger than any legal one.
//
// A producer sends frames of the default limits' largest size (limits.max_total_voxels voxels,
// limits.max_voxels_per_step per step, spread over the fine grid so that every voxel becomes a
// new leaf: the costliest frame for the map) as fast as the server takes them, while a safety
// monitor asks one-point occupancy queries every 2 ms. Each frame is applied under the map's
// writer lock, which the queries wait for. With the first defaults (4 x 4 M voxels, 384 MB on
// the wire) the server reached 5 GB and a query waited 2.7-2.9 s; now the frames are a quarter
// of that, the node memory their new leaves need is faulted in before the lock is taken, and a
// query waits ~0.1-0.5 s at worst here (the bounds below leave three times that).
//
// A sample beyond every legal frame and reply is dropped by Cyclone before it is reassembled
// (MaxSampleSize, set from the limits): the server never holds it, and counts the gap it leaves
// in its producer's sequence numbers as a dropped frame.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "../integration/test_domains.hpp"
#include "hostile_peer.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/model/validation.hpp"

using namespace occ4d;
using namespace std::chrono_literals;
using occ4d::testing::ChildProcess;

namespace {

/// `steps` steps of `voxels_per_step` occupied voxels each, spread over the whole fine grid by a
/// stride coprime with its cell count (2^21 x 5), shifted per frame: every voxel a new leaf.
ForecastFrame spreadFrame(const std::string& source, uint64_t seq, double stamp, size_t steps,
                          size_t voxels_per_step) {
  ForecastFrame f;
  f.source_id = source;
  f.sequence = seq;
  f.stamp = stamp;
  f.grid = GridSpec::fine();
  const uint64_t cells = uint64_t(f.grid.numVoxels());
  const uint64_t stride = 2654435761ull % cells;
  for (size_t s = 0; s < steps; ++s) {
    ForecastStep step;
    step.j = uint32_t(s);
    step.occupancy.voxels.resize(voxels_per_step);
    for (size_t v = 0; v < voxels_per_step; ++v) {
      VoxelReport& r = step.occupancy.voxels[v];
      r.index = uint32_t((uint64_t(v) * stride + seq * 7919 + s) % cells);
      r.cls = uint8_t(1 + (v % 16));
      r.probability = 0.9f;
    }
    std::sort(step.occupancy.voxels.begin(), step.occupancy.voxels.end(),
              [](const VoxelReport& a, const VoxelReport& b) { return a.index < b.index; });
    f.steps.push_back(std::move(step));
  }
  return f;
}

std::unique_ptr<ChildProcess> startServer(int domain, std::vector<std::string> extra = {}) {
  std::vector<std::string> argv = {OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level",
                                   "warn"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  auto p = std::make_unique<ChildProcess>(argv);
  EXPECT_TRUE(p->waitForOutput("ready", 120s)) << p->output();
  return p;
}

client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 60000ms;  // a query that waits long is measured, not failed
  return o;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(q * double(v.size())))];
}

}  // namespace

TEST(LargestLegalFrames, OnePointQueriesWaitLittleAndMemoryStaysBoundedWhileTheyArrive) {
  constexpr int kDomain = occ4d::testing::domains::kLargestLegalFrames;
  const FrameLimits limits;  // the server's defaults (limits.* keys)
  const size_t per_step = limits.max_voxels_per_step;
  const size_t steps = std::min(limits.max_steps, limits.max_total_voxels / per_step);
  auto server = startServer(kDomain);
  client::Client monitor(options(kDomain));
  client::FramePublisher publisher(options(kDomain));
  ASSERT_TRUE(publisher.waitForServer(60s));

  std::atomic<bool> done{false};
  std::vector<double> waits_ms;
  std::thread asker([&] {
    while (!done.load()) {
      const auto t0 = std::chrono::steady_clock::now();
      (void)monitor.occupancy({Eigen::Vector3d(5, 5, 0.5)}, {0.0, true, false});
      waits_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      std::this_thread::sleep_until(t0 + 2ms);
    }
  });
  long peak_rss_kb = 0;
  constexpr int kFrames = 4;
  for (int i = 0; i < kFrames; ++i) {
    publisher.publish(spreadFrame("largest", uint64_t(i), 1.0 * i, steps, per_step));
    const auto verdict = publisher.verdict("largest", uint64_t(i), 300s);
    ASSERT_TRUE(verdict.has_value()) << "no verdict for frame " << i;
    EXPECT_TRUE(verdict->accepted) << verdict->reason << ": " << verdict->message;
    peak_rss_kb = std::max(peak_rss_kb, occ4d::testing::rssKb(server->pid()));
  }
  done = true;
  asker.join();
  const client::ServerStatus status = monitor.status();
  const double p99 = percentile(waits_ms, 0.99), worst = percentile(waits_ms, 1.0);
  std::printf(
      "%d frames of %zu x %zu voxels (%.1f ms to fuse the last); %zu one-point queries: p50 %.2f ms, "
      "p99 %.2f ms, worst %.1f ms; server peak RSS %ld MB\n",
      kFrames, steps, per_step, status.fuse_ms_last, waits_ms.size(), percentile(waits_ms, 0.5), p99, worst,
      peak_rss_kb / 1024);
  EXPECT_EQ(status.frames_fused, uint64_t(kFrames));
  EXPECT_LT(worst, 1500.0) << "a one-point query waited that long behind a legal frame";
  EXPECT_LT(peak_rss_kb / 1024, 4096) << "MB of server memory for legal frames";
}

TEST(LargestLegalFrames, ASampleBeyondEveryLegalOneIsDroppedBeforeTheServerHoldsIt) {
  constexpr int kDomain = occ4d::testing::domains::kBeyondLargestSample;
  // Small limits make the bound small (about 38 MB: eight steps with their largest masks and
  // 100 000 voxels, doubled), so a 96 MB sample is far beyond it.
  auto server =
      startServer(kDomain, {"--set", "limits.max_steps=8", "--set", "limits.max_voxels_per_step=100000",
                            "--set", "limits.max_total_voxels=100000", "--set",
                            "requests.max_box_voxels=1000", "--set", "requests.max_stream_mb=1"});
  client::Client client(options(kDomain));
  client::FramePublisher publisher(options(kDomain));
  ASSERT_TRUE(publisher.waitForServer(60s));
  const long rss_before_kb = occ4d::testing::rssKb(server->pid());

  publisher.publish(spreadFrame("huge", 0, 0.0, 1, 1000));
  ASSERT_TRUE(publisher.verdict("huge", 0, 120s).has_value());
  publisher.publish(spreadFrame("huge", 1, 0.5, 2, 2'000'000));  // 96 MB
  // Frames of one writer arrive in order: frame 2's verdict comes after frame 1's would have.
  publisher.publish(spreadFrame("huge", 2, 1.0, 1, 1000));
  const auto small = publisher.verdict("huge", 2, 120s);
  ASSERT_TRUE(small.has_value()) << "the frame after the huge one got no verdict: Cyclone's writer stalled";
  EXPECT_TRUE(small->accepted) << small->reason << ": " << small->message;
  EXPECT_FALSE(publisher.verdict("huge", 1, 1ms).has_value())
      << "the 96 MB sample reached the server (it was refused as "
      << publisher.verdict("huge", 1, 1ms)->reason << " after being received whole)";
  const client::ServerStatus status = client.status();
  EXPECT_EQ(status.rejected.count("dropped") ? status.rejected.at("dropped") : 0, 1u)
      << "the gap in the sequence numbers is the producer's sign";
  const long grown_mb = (occ4d::testing::rssKb(server->pid()) - rss_before_kb) / 1024;
  EXPECT_LT(grown_mb, 40) << "MB the server grew by for a sample it never read";
}
