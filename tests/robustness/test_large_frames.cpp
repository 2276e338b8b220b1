// Issue 30 D4: the largest legal frames, and samples larger than any legal one.
//
// A producer sends frames of the default limits' largest size (limits.max_total_voxels voxels,
// limits.max_voxels_per_step per step, spread over the fine grid so that every voxel becomes a
// new leaf: the costliest frame for the map) as fast as the server takes them, while a safety
// monitor asks one-point occupancy queries every 2 ms. Each frame is applied under the map's
// writer lock, which the queries wait for. With the first defaults (4 x 4 M voxels, 384 MB on
// the wire) the server reached 5 GB and a query waited 2.7-2.9 s; now the frames are a quarter
// of that, the node memory their new leaves need is faulted in before the lock is taken, and a
// query waits 0.3-0.6 s at worst here (the bounds below leave more than twice that).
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

namespace {

/// `steps` steps of `voxels_per_step` occupied voxels each, spread over the whole grid by a
/// stride coprime with its cell count (fine 2^21 x 5, coarse 2^10 x 5^4), shifted per frame:
/// every voxel a new leaf.
ForecastFrame spreadFrame(const std::string& source, uint64_t seq, double stamp, size_t steps,
                          size_t voxels_per_step, const GridSpec& grid = GridSpec::fine()) {
  ForecastFrame f;
  f.source_id = source;
  f.sequence = seq;
  f.stamp = stamp;
  f.grid = grid;
  const uint64_t cells = uint64_t(f.grid.numVoxels());
  const uint64_t stride = 2654435761ull % cells;  // odd, and not a multiple of 5 for either grid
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

client::Options options(int domain) {
  client::Options o = hostile::options(domain);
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
  // The two largest: fine frames at the voxel limits (one map voxel each at the default 0.2 m),
  // and coarse frames at the map-report limit (a 0.512 m voxel counts 27, becomes ~16 leaves).
  struct Shape {
    const char* name;
    GridSpec grid;
    size_t steps, per_step;
    int frames;
  };
  const size_t fine_steps = std::min(limits.max_steps, limits.max_total_voxels / limits.max_voxels_per_step);
  const size_t coarse_steps = 7;
  const Shape shapes[] = {
      {"fine", GridSpec::fine(), fine_steps, limits.max_voxels_per_step, 4},
      {"coarse", GridSpec::coarse(), coarse_steps, size_t(limits.max_map_reports / 27 / coarse_steps), 3}};
  auto server = hostile::startServer(kDomain);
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
  uint64_t seq = 0;
  int frames = 0;
  for (const Shape& shape : shapes) {
    for (int i = 0; i < shape.frames; ++i, ++seq, ++frames) {
      publisher.publish(
          spreadFrame("largest", seq, 1.0 * double(seq), shape.steps, shape.per_step, shape.grid));
      const auto verdict = publisher.verdict("largest", seq, 300s);
      ASSERT_TRUE(verdict.has_value()) << "no verdict for " << shape.name << " frame " << seq;
      EXPECT_TRUE(verdict->accepted) << verdict->reason << ": " << verdict->message;
      peak_rss_kb = std::max(peak_rss_kb, occ4d::testing::rssKb(server->pid()));
    }
    std::printf("%d %s frames of %zu x %zu voxels; %.1f ms to fuse the last\n", shape.frames, shape.name,
                shape.steps, shape.per_step, monitor.status().fuse_ms_last);
  }
  done = true;
  asker.join();
  const client::ServerStatus status = monitor.status();
  const double p99 = percentile(waits_ms, 0.99), worst = percentile(waits_ms, 1.0);
  std::printf("%zu one-point queries: p50 %.2f ms, p99 %.2f ms, worst %.1f ms; server peak RSS %ld MB\n",
              waits_ms.size(), percentile(waits_ms, 0.5), p99, worst, peak_rss_kb / 1024);
  EXPECT_EQ(status.frames_fused, uint64_t(frames));
  EXPECT_LT(worst, 1500.0) << "a one-point query waited that long behind a legal frame";
  EXPECT_LT(peak_rss_kb / 1024, 4096) << "MB of server memory for legal frames";
}

TEST(LargestLegalFrames, ASampleBeyondEveryLegalOneIsDroppedBeforeTheServerHoldsIt) {
  constexpr int kDomain = occ4d::testing::domains::kBeyondLargestSample;
  // Small limits make the bound small (about 38 MB: eight steps with their largest masks and
  // 100 000 voxels, doubled), so a 96 MB sample is far beyond it.
  auto server = hostile::startServer(
      kDomain, {"--set", "limits.max_steps=8", "--set", "limits.max_voxels_per_step=100000", "--set",
                "limits.max_total_voxels=100000", "--set", "requests.max_box_voxels=1000", "--set",
                "requests.max_stream_mb=1"});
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
