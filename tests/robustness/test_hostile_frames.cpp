// The hostile-frame corpus: a peer written against the IDL alone (raw Cyclone C API) sends a
// real occ4d-server process malformed ForecastFrames and ObservationFrames. Each must be refused
// with its reason (the per-reason counter in status moves by exactly one), the map must answer
// exactly as before, later real frames must still fuse, and the server's memory stays bounded.
// Issue 15's crashes (2^30 x 2^30 x 16 grids, 65535^2 grids, a 100 m voxel, 65535^2 observations)
// and wipes (stamps 1e18 / 1e30, translation 1e30, quaternion (2,0,0,0), a voxel listed 50 times)
// are cases of it.

#include <dds/dds.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <thread>

#include "../integration/test_domains.hpp"
#include "hostile_peer.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/transport/participant.hpp"
#include "process.hpp"
#include "raw_frames.hpp"

using namespace occ4d;
using namespace std::chrono_literals;
using occ4d::testing::ChildProcess;
using namespace occ4d::hostile;

namespace {

// DDS domains of this file: see tests/integration/test_domains.hpp.
constexpr int kDomainCorpus = occ4d::testing::domains::kHostileFrames;
constexpr int kDomainBurst = occ4d::testing::domains::kFrameBurst;
constexpr int kDomainSources = occ4d::testing::domains::kManySources;

struct Case {
  std::string name, reason;
  std::function<void(hostile::RawForecast&)> forecast;        // bends a good forecast, or
  std::function<void(hostile::RawObservation&)> observation;  // bends a good observation
};

Case F(std::string name, std::string reason, std::function<void(hostile::RawForecast&)> f) {
  return {std::move(name), std::move(reason), std::move(f), nullptr};
}
Case O(std::string name, std::string reason, std::function<void(hostile::RawObservation&)> o) {
  return {std::move(name), std::move(reason), nullptr, std::move(o)};
}

void setDims(occ4d_msgs_GridSpec& g, uint32_t nx, uint32_t ny, uint32_t nz) {
  g.nx = nx;
  g.ny = ny;
  g.nz = nz;
}

std::vector<Case> corpus() {
  const float nan = std::nanf("");
  std::vector<Case> c = {
      // Time first: the jump rule compares with the map's newest stamp while it is being fed.
      F("stamp_1e18_new_source", "stamp_out_of_range",
        [](auto& f) {
          f.source_id = "clock-gone-wild";
          f.stamp = 1e18;
        }),
      F("stamp_1e30", "stamp_out_of_range", [](auto& f) { f.stamp = 1e30; }),
      F("stamp_minus_1e30", "stamp_out_of_range", [](auto& f) { f.stamp = -1e30; }),
      F("horizon_past_stamp_range", "stamp_out_of_range",
        [](auto& f) {
          f.stamp = 1e10 - 1;
          f.dt = 9;
        }),
      F("stamp_1000s_ahead_new_source", "stamp_too_far_ahead",
        [](auto& f) {
          f.source_id = "from-the-future";
          f.stamp = 1001;
        }),
      F("stale_new_source", "stale",
        [](auto& f) {
          f.source_id = "from-the-past";
          f.stamp = -100;
        }),
      F("time_backwards", "time_backwards",
        [](auto& f) {
          f.source_id = "world-model";
          f.stamp = 0.5;
        }),
      F("stamp_nan", "non_finite", [](auto& f) { f.stamp = std::nan(""); }),
      F("dt_inf", "non_finite", [](auto& f) { f.dt = INFINITY; }),
      F("dt_zero", "bad_time_step", [](auto& f) { f.dt = 0; }),
      F("dt_negative", "bad_time_step", [](auto& f) { f.dt = -0.5; }),
      F("dt_absurd_horizon", "bad_time_step", [](auto& f) { f.dt = 1e9; }),
      // Grids: crashes (1)-(3) of issue 15, and other sizes.
      F("grid_2e30_2e30_16_empty_steps", "bad_grid",
        [](auto& f) {
          setDims(f.grid, 1u << 30, 1u << 30, 16);
          for (auto& s : f.steps) s.voxels.clear();
        }),
      F("grid_65535_65535_1_one_voxel", "bad_grid",
        [](auto& f) {
          setDims(f.grid, 65535, 65535, 1);
          for (auto& s : f.steps) s.voxels = {voxel(0)};
        }),
      F("voxel_100m_grid_1x1x1", "bad_grid",
        [](auto& f) {
          f.grid = {-50, -50, -50, 100, 100, 100, 1, 1, 1};
          for (auto& s : f.steps) s.voxels = {voxel(0)};
        }),
      F("grid_uint32_max_cubed", "bad_grid",
        [](auto& f) { setDims(f.grid, 0xFFFFFFFFu, 0xFFFFFFFFu, 0xFFFFFFFFu); }),
      F("grid_zero_dim", "bad_grid", [](auto& f) { f.grid.nz = 0; }),
      F("grid_negative_voxel", "bad_grid", [](auto& f) { f.grid.voxel_y = -0.5f; }),
      F("grid_nan_voxel", "bad_grid", [nan](auto& f) { f.grid.voxel_x = nan; }),
      F("grid_tiny_voxel", "bad_grid", [](auto& f) { f.grid.voxel_z = 1e-30f; }),
      F("grid_nan_origin", "bad_grid", [nan](auto& f) { f.grid.origin_x = nan; }),
      F("grid_origin_1e30", "bad_grid", [](auto& f) { f.grid.origin_y = 1e30f; }),
      F("grid_one_long_axis", "bad_grid", [](auto& f) { setDims(f.grid, 1, 1, 1u << 20); }),
      // Pose.
      F("quaternion_2000", "bad_pose", [](auto& f) { f.pose = {0, 0, 0, 2, 0, 0, 0}; }),
      F("quaternion_1100", "bad_pose", [](auto& f) { f.pose = {0, 0, 0, 1, 1, 0, 0}; }),
      F("quaternion_zero", "non_finite", [](auto& f) { f.pose = {0, 0, 0, 0, 0, 0, 0}; }),
      F("quaternion_nan", "non_finite", [](auto& f) { f.pose.qz = std::nan(""); }),
      F("translation_1e30", "bad_pose", [](auto& f) { f.pose.x = 1e30; }),
      F("translation_outside_octree", "bad_pose", [](auto& f) { f.pose.y = 7000; }),
      F("translation_nan", "non_finite", [](auto& f) { f.pose.z = std::nan(""); }),
      // Steps and sizes.
      F("no_steps", "size_mismatch", [](auto& f) { f.steps.clear(); }),
      F("step_numbering", "size_mismatch", [](auto& f) { f.steps[2].j = 7; }),
      F("step_j_uint32_max", "size_mismatch", [](auto& f) { f.steps[0].j = 0xFFFFFFFFu; }),
      F("seventeen_steps", "oversized",
        [](auto& f) {
          while (f.steps.size() < 17) {
            auto s = f.steps.back();
            s.j = uint32_t(f.steps.size());
            f.steps.push_back(s);
          }
        }),
      F("voxels_over_step_limit", "oversized",
        [](auto& f) {
          f.steps[0].voxels.clear();
          for (uint32_t i = 0; i < 60001; ++i) f.steps[0].voxels.push_back(voxel(i));
        }),
      F("map_reports_over_frame_limit", "oversized",
        [](auto& f) {
          // 0.8 m voxels (4 map voxels at 0.2 m, 64 reports each) x 5 steps x 60000 > 16 M.
          f.grid = {-51.2f, -51.2f, -6.4f, 0.8f, 0.8f, 0.8f, 128, 128, 16};
          for (auto& s : f.steps) {
            s.voxels.clear();
            for (uint32_t i = 0; i < 60000; ++i) s.voxels.push_back(voxel(i));
          }
        }),
      F("more_voxels_than_cells", "size_mismatch",
        [](auto& f) {
          f.grid = {-1, -1, -1, 0.5f, 0.5f, 0.5f, 2, 2, 2};
          f.steps[0].voxels.assign(9, voxel(0));
        }),
      // Voxels.
      F("index_past_grid", "index_out_of_grid",
        [](auto& f) { f.steps[1].voxels[3].index = 200 * 200 * 16 + 5; }),
      F("index_uint32_max", "index_out_of_grid", [](auto& f) { f.steps[0].voxels[0].index = 0xFFFFFFFFu; }),
      F("voxel_listed_50_times", "duplicate_voxel",
        [](auto& f) {
          for (int k = 0; k < 49; ++k) f.steps[1].voxels.push_back(f.steps[1].voxels[0]);
        }),
      F("probability_nan", "non_finite", [nan](auto& f) { f.steps[0].voxels[0].probability = nan; }),
      F("flow_inf", "non_finite", [](auto& f) { f.steps[0].voxels[0].flow_x = INFINITY; }),
      F("flow_minus_inf", "non_finite", [](auto& f) { f.steps[2].voxels[1].flow_z = -INFINITY; }),
      F("free_probability_nan", "non_finite", [nan](auto& f) { f.steps[3].free_probability = nan; }),
      // Finite but absurd flow: fused, it overflowed the render's grouping of moving objects
      // (UBSan, found by occ4d_fuzz_peer over DDS, issue 30).
      F("flow_1e30", "flow_out_of_range", [](auto& f) { f.steps[0].voxels[0].flow_x = 1e30f; }),
      F("flow_minus_101m", "flow_out_of_range", [](auto& f) { f.steps[1].voxels[2].flow_y = -101.0f; }),
      F("probability_1_2", "probability_out_of_range",
        [](auto& f) { f.steps[3].voxels[9].probability = 1.2f; }),
      F("probability_negative", "probability_out_of_range",
        [](auto& f) { f.steps[0].voxels[4].probability = -0.01f; }),
      F("free_probability_2", "probability_out_of_range",
        [](auto& f) { f.steps[1].free_probability = 2.0f; }),
      F("class_42", "unknown_class", [](auto& f) { f.steps[0].voxels[2].cls = 42; }),
      F("class_255", "unknown_class", [](auto& f) { f.steps[4].voxels[0].cls = 255; }),
      F("class_free_listed", "unknown_class", [](auto& f) { f.steps[0].voxels[5].cls = 0; }),
      F("class_17", "unknown_class", [](auto& f) { f.steps[2].voxels[0].cls = 17; }),
      // Strings.
      F("source_id_1MB", "bad_source_id", [](auto& f) { f.source_id.assign(1 << 20, 'x'); }),
      F("source_id_257_bytes_control_chars", "bad_source_id", [](auto& f) { f.source_id.assign(257, '\n'); }),
      // Observations: crash (4) of issue 15, and the same checks.
      O("observation_grid_65535_65535_1", "bad_grid", [](auto& o) { setDims(o.grid, 65535, 65535, 1); }),
      O("observation_grid_2e30", "bad_grid", [](auto& o) { setDims(o.grid, 1u << 30, 1u << 30, 16); }),
      O("observation_voxel_100m", "bad_grid",
        [](auto& o) {
          o.grid = {-50, -50, -50, 100, 100, 100, 1, 1, 1};
          o.voxels = {voxel(0)};
        }),
      O("observation_stamp_1e30", "stamp_out_of_range", [](auto& o) { o.stamp = 1e30; }),
      O("observation_stamp_nan", "non_finite", [](auto& o) { o.stamp = std::nan(""); }),
      O("observation_quaternion_2000", "bad_pose", [](auto& o) { o.pose = {0, 0, 0, 2, 0, 0, 0}; }),
      O("observation_translation_1e30", "bad_pose", [](auto& o) { o.pose.x = -1e30; }),
      O("observation_index_past_grid", "index_out_of_grid", [](auto& o) { o.voxels[0].index = 640000; }),
      O("observation_voxel_twice", "duplicate_voxel", [](auto& o) { o.voxels.push_back(o.voxels[1]); }),
      O("observation_class_99", "unknown_class", [](auto& o) { o.voxels[0].cls = 99; }),
      O("observation_probability_inf", "non_finite", [](auto& o) { o.voxels[1].probability = INFINITY; }),
      O("observation_flow_1e30", "flow_out_of_range", [](auto& o) { o.voxels[0].flow_z = 1e30f; }),
      O("observation_free_probability_minus", "probability_out_of_range",
        [](auto& o) { o.free_probability = -1; }),
      O("observation_voxels_over_limit", "oversized",
        [](auto& o) {
          o.voxels.clear();
          for (uint32_t i = 0; i < 60001; ++i) o.voxels.push_back(voxel(i));
        }),
      O("observation_source_id_1MB", "bad_source_id", [](auto& o) { o.source_id.assign(1 << 20, 'y'); }),
  };
  return c;
}

}  // namespace

TEST(HostileFrames, EveryMalformedFrameIsRefusedWithItsReasonAndTheMapIsUntouched) {
  auto server = startServer(kDomainCorpus, {"--set", "limits.max_voxels_per_step=60000"});
  HostilePeer peer(kDomainCorpus);
  ASSERT_TRUE(peer.waitForServer(20s));
  client::Client c(options(kDomainCorpus));
  const scene::BoxScene scene = scene::BoxScene::demo();
  const GridSpec grid = GridSpec::coarse();
  auto good = hostile::rawOf(scene.forecast(1.0, 4, 0.5, grid, "world-model", 1));
  ASSERT_EQ(peer.send(good), DDS_RETCODE_OK);
  waitFused(c, 1);

  const std::vector<Eigen::Vector3d> probes = {{scene.boxes[0].centerAt(1.0).x(), 0, -1},
                                               {scene.boxes[0].centerAt(2.0).x(), 0, -1},
                                               {scene.boxes[0].centerAt(1.0).x() + 5, 0, -1},
                                               {300, 0, 0}};
  auto snapshot = [&] {
    std::vector<client::OccupancyAnswer> all;
    for (double t : {0.0, 0.5, 1.0, 2.0}) {
      auto a = c.occupancy(probes, {t, true, false});
      all.insert(all.end(), a.begin(), a.end());
    }
    return all;
  };
  const auto before = snapshot();
  ASSERT_EQ(before[0].state, client::State::kOccupied);
  ASSERT_EQ(before[2].state, client::State::kFree);
  const long rss_before = rssKb(server->pid());

  const std::vector<Case> cases = corpus();
  ASSERT_GE(cases.size(), 40u);
  const ObservedFrame seen = scene.observe(1.5, grid);
  for (const Case& k : cases) {
    const uint64_t n_before = rejectedFor(c.status(), k.reason);
    if (k.forecast) {
      // The frame covers every probe, so even a partial fusion of it would move their answers.
      auto f = hostile::rawOf(scene.forecast(1.5, 4, 0.5, grid, "hostile", 2));
      k.forecast(f);
      ASSERT_EQ(peer.send(f), DDS_RETCODE_OK) << k.name;
    } else {
      hostile::RawObservation o;
      for (size_t i = 0; i < 8 && i < seen.occupancy.voxels.size(); ++i)
        o.voxels.push_back(voxel(seen.occupancy.voxels[i].index));
      k.observation(o);
      ASSERT_EQ(peer.send(o), DDS_RETCODE_OK) << k.name;
    }
    EXPECT_EQ(waitRejected(c, k.reason, n_before), n_before + 1)
        << k.name << " should be refused as " << k.reason;
  }

  const auto after = snapshot();
  ASSERT_EQ(after.size(), before.size());
  for (size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(after[i].state, before[i].state) << "probe " << i;
    EXPECT_FLOAT_EQ(after[i].probability, before[i].probability) << "probe " << i;
  }
  const auto st = c.status();
  EXPECT_EQ(st.frames_fused, 1u);
  EXPECT_EQ(st.frames_rejected, cases.size());
  EXPECT_EQ(st.observations_received, 0u);
  const long rss_after = rssKb(server->pid());
  std::printf("server RSS %ld kB before the corpus, %ld kB after %zu hostile frames\n", rss_before, rss_after,
              cases.size());
  EXPECT_LT(rss_after - rss_before, 300 * 1024) << "kB";

  // A later real frame still fuses and is answered (a wild stamp must not have wiped the map).
  auto next = hostile::rawOf(scene.forecast(2.0, 4, 0.5, grid, "world-model", 2));
  ASSERT_EQ(peer.send(next), DDS_RETCODE_OK);
  waitFused(c, 2);
  const auto now = c.occupancy({{scene.boxes[0].centerAt(2.0).x(), 0, -1}}, {0.0, true, false});
  EXPECT_EQ(now[0].state, client::State::kOccupied);
  EXPECT_EQ(c.status().layers.size() >= 5, true);

  server->signal(SIGINT);
  EXPECT_EQ(server->wait(20s), 0) << server->output();
  // Reasons are logged, but never a megabyte source id whole.
  EXPECT_NE(server->output().find("rejected forecast frame"), std::string::npos);
  EXPECT_EQ(server->output().find(std::string(1000, 'x')), std::string::npos);
  EXPECT_LT(server->output().size(), size_t(1 << 20));
}

TEST(HostileFrames, ABurstIsFusedOrCountedNeverLostWithoutAWord) {
  // Issue 15: a burst of 100 frames fused 32; the rest vanished uncounted.
  auto server = startServer(kDomainBurst, {"--set", "forecaster=none"});
  HostilePeer peer(kDomainBurst);
  ASSERT_TRUE(peer.waitForServer(20s));
  client::Client c(options(kDomainBurst));
  const scene::BoxScene scene = scene::BoxScene::demo();
  constexpr int kFrames = 100;
  for (int i = 0; i < kFrames; ++i) {
    auto f = hostile::rawOf(scene.forecast(1.0 + 0.01 * i, 4, 0.5, GridSpec::coarse(), "burst", uint64_t(i)));
    ASSERT_EQ(peer.send(f), DDS_RETCODE_OK);
  }
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  client::ServerStatus st;
  for (;;) {
    st = c.status();
    if (st.frames_fused + rejectedFor(st, "dropped") >= uint64_t(kFrames) ||
        std::chrono::steady_clock::now() > deadline)
      break;
    std::this_thread::sleep_for(50ms);
  }
  std::printf("burst of %d: %llu fused, %llu counted as dropped\n", kFrames,
              (unsigned long long)st.frames_fused, (unsigned long long)rejectedFor(st, "dropped"));
  EXPECT_EQ(st.frames_fused + st.frames_rejected, uint64_t(kFrames));
  EXPECT_EQ(st.frames_rejected, rejectedFor(st, "dropped"));
}

TEST(HostileFrames, ThousandsOfSourceIdsDoNotGrowMemory) {
  // Issue 15: every source id was kept for good (10 MB ids too). Sources past the bound are
  // forgotten least recently heard first; the server's RSS stays flat.
#if defined(__SANITIZE_ADDRESS__)
  // ASan keeps freed blocks in a quarantine (256 MB by default) before reusing them, so under it
  // RSS grows with every allocation until the quarantine is full. The server started here gets a
  // 4 MB one: growth then still means state kept, and use-after-free is still caught.
  const char* asan = std::getenv("ASAN_OPTIONS");
  const std::string asan_options = std::string(asan ? asan : "") + ":quarantine_size_mb=4";
  ::setenv("ASAN_OPTIONS", asan_options.c_str(), 1);
#endif
  auto server = startServer(kDomainSources);
  HostilePeer peer(kDomainSources);
  ASSERT_TRUE(peer.waitForServer(20s));
  client::Client c(options(kDomainSources));
  auto observationFrom = [](int i) {
    hostile::RawObservation o;
    o.source_id = "sensor-" + std::to_string(i) + "-" + std::string(200, 'z');
    o.stamp = 1.0;
    o.grid = {-2, -2, -1, 0.5f, 0.5f, 0.5f, 8, 8, 4};
    o.voxels = {voxel(uint32_t(i % 256))};
    return o;
  };
  // Paced in batches of 6 (the frame queue keeps 8), so that every observation arrives.
  auto sendRange = [&](int from, int to) {
    for (int b = from; b < to; b += 6) {
      for (int i = b; i < std::min(b + 6, to); ++i) {
        auto o = observationFrom(i);
        ASSERT_EQ(peer.send(o), DDS_RETCODE_OK);
      }
      const auto deadline = std::chrono::steady_clock::now() + 30s;
      while (c.status().observations_received < uint64_t(std::min(b + 6, to))) {
        ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "observations not all received";
        std::this_thread::sleep_for(5ms);
      }
    }
  };
  sendRange(0, 1200);
  const long rss_warm = rssKb(server->pid());
  sendRange(1200, 3600);
  const long rss_after = rssKb(server->pid());
  std::printf("server RSS %ld kB after 1200 sources, %ld kB after 3600\n", rss_warm, rss_after);
  EXPECT_LT(rss_after - rss_warm, 16 * 1024) << "kB: per-source state must be bounded";
  EXPECT_EQ(c.status().frames_rejected, 0u);
}
