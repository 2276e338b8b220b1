// Time with several sources (issue 30, W1 and Build item 2): one source's clock must not decide
// the others' present. Peers written against the IDL send a real occ4d-server process frames
// from an honest world model and from a source whose clock runs ahead inside the allowed lead.

#include <gtest/gtest.h>

#include "../integration/test_domains.hpp"
#include "hostile_peer.hpp"
#include "occ4d/scene/box_scene.hpp"

using namespace occ4d;
using namespace occ4d::hostile;
using namespace std::chrono_literals;

namespace {

constexpr int kDomainClock = occ4d::testing::domains::kClockSources;
constexpr int kDomainHandover = occ4d::testing::domains::kClockHandover;

/// A point inside the demo scene's parked truck (it never moves).
Eigen::Vector3d truckPoint(const scene::BoxScene& scene) {
  const scene::MovingBox& truck = scene.boxes.at(3);
  EXPECT_EQ(truck.name, "parked_truck");
  return {truck.start_world.x(), truck.start_world.y(), truck.z_bottom + 1.0};
}

/// The honest world model's forecast at t (4 steps, 0.5 s apart).
RawForecast honestFrame(const scene::BoxScene& scene, double t, uint64_t seq) {
  return rawOf(scene.forecast(t, 4, 0.5, GridSpec::coarse(), "world-model", seq));
}

/// A legal frame that says "nothing is here" over the whole grid (no voxel listed), at t.
RawForecast emptyFrame(const scene::BoxScene& scene, double t, uint64_t seq, const std::string& source) {
  RawForecast f = rawOf(scene.forecast(t, 4, 0.5, GridSpec::coarse(), source, seq));
  for (RawStep& s : f.steps) s.voxels.clear();
  return f;
}

/// Waits until the server has handled `n` frames in all (fused or refused), up to 30 s.
void waitHandled(client::Client& c, uint64_t n) {
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  for (;;) {
    const client::ServerStatus st = c.status();
    if (st.frames_fused + st.frames_rejected >= n) return;
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frames never handled";
    std::this_thread::sleep_for(20ms);
  }
}

client::State stateAtPresent(client::Client& c, const Eigen::Vector3d& p) {
  return c.occupancy({p}, {0.0, true, false}).at(0).state;
}

}  // namespace

TEST(TimeSources, ASourceStampedAheadCannotMoveThePresentOrMakeHonestFramesStale) {
  // Issue 30 W1: five empty frames from a new source, each 9.9 s ahead of the newest stamp,
  // turned the parked truck into "free p=0.12" and made every honest frame after them stale.
  auto server = startServer(kDomainClock, {"--set", "forecaster=none"});
  HostilePeer honest(kDomainClock), attacker(kDomainClock);
  ASSERT_TRUE(honest.waitForServer(20s));
  ASSERT_TRUE(attacker.waitForServer(20s));
  client::Client c(options(kDomainClock));
  const scene::BoxScene scene = scene::BoxScene::demo();
  const Eigen::Vector3d truck = truckPoint(scene);

  uint64_t seq = 0;
  for (double t : {1.0, 1.5}) {
    auto f = honestFrame(scene, t, ++seq);
    ASSERT_EQ(honest.send(f), DDS_RETCODE_OK);
    waitFused(c, seq);
  }
  ASSERT_DOUBLE_EQ(c.status().newest_stamp, 1.5);
  ASSERT_EQ(stateAtPresent(c, truck), client::State::kOccupied);

  double newest = 1.5;
  for (uint64_t i = 0; i < 5; ++i) {
    newest += 9.9;  // inside the allowed lead of the newest stamp as the old rule saw it
    auto f = emptyFrame(scene, newest, i, "early-clock");
    ASSERT_EQ(attacker.send(f), DDS_RETCODE_OK);
  }
  waitHandled(c, seq + 5);
  client::ServerStatus st = c.status();
  EXPECT_DOUBLE_EQ(st.newest_stamp, 1.5) << "another source's clock moved the present";
  EXPECT_EQ(stateAtPresent(c, truck), client::State::kOccupied);

  // Every honest frame after the attack is fused, and the truck stays where it is.
  const uint64_t fused_before = st.frames_fused, stale_before = rejectedFor(st, "stale");
  for (double t = 2.0; t <= 4.0 + 1e-9; t += 0.5) {
    auto f = honestFrame(scene, t, ++seq);
    ASSERT_EQ(honest.send(f), DDS_RETCODE_OK);
    waitHandled(c, st.frames_fused + st.frames_rejected + 1);
    st = c.status();
    EXPECT_DOUBLE_EQ(st.newest_stamp, t) << "the honest frame at " << t << " s was not fused as the present";
    EXPECT_EQ(stateAtPresent(c, truck), client::State::kOccupied) << "t = " << t;
  }
  EXPECT_EQ(st.frames_fused, fused_before + 5);
  EXPECT_EQ(rejectedFor(st, "stale"), stale_before);

  server->signal(SIGINT);
  EXPECT_EQ(server->wait(20s), 0) << server->output();
}

TEST(TimeSources, WhenTheClockSourceFallsSilentAnotherTakesThePresentOver) {
  // The present must not freeze with its source: once the clock source has sent nothing for the
  // handover time (5 s of the server's clock), the next source heard moves the present.
  auto server = startServer(kDomainHandover, {"--set", "forecaster=none"});
  HostilePeer peer(kDomainHandover);
  ASSERT_TRUE(peer.waitForServer(20s));
  client::Client c(options(kDomainHandover));
  const scene::BoxScene scene = scene::BoxScene::demo();
  auto first = honestFrame(scene, 1.0, 1);
  ASSERT_EQ(peer.send(first), DDS_RETCODE_OK);
  waitFused(c, 1);

  // A second world model on the same clock: while the first is heard it follows the present.
  uint64_t seq = 0;
  double t = 1.5;
  auto second = rawOf(scene.forecast(t, 4, 0.5, GridSpec::coarse(), "world-model-2", ++seq));
  ASSERT_EQ(peer.send(second), DDS_RETCODE_OK);
  waitFused(c, 2);
  EXPECT_DOUBLE_EQ(c.status().newest_stamp, 1.0);

  // The first stays silent; the second keeps sending (0.5 s of its clock per 0.5 s of wall time)
  // until its frames move the present.
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  client::ServerStatus st;
  for (;;) {
    st = c.status();
    if (st.newest_stamp > 1.0) break;
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "the present stayed with a silent source";
    std::this_thread::sleep_for(500ms);
    t += 0.5;
    auto f = rawOf(scene.forecast(t, 4, 0.5, GridSpec::coarse(), "world-model-2", ++seq));
    ASSERT_EQ(peer.send(f), DDS_RETCODE_OK);
    waitHandled(c, 1 + seq);
  }
  EXPECT_DOUBLE_EQ(st.newest_stamp, t);
  EXPECT_EQ(st.frames_rejected, 0u) << "a frame of the second source was refused";
  EXPECT_EQ(stateAtPresent(c, truckPoint(scene)), client::State::kOccupied);

  server->signal(SIGINT);
  EXPECT_EQ(server->wait(20s), 0) << server->output();
}

TEST(ManySources, ABurstFromManySourcesIsFusedOrCountedNeverLostWithoutAWord) {
  // Issue 30 W4: 400 frames from 400 sources at once: 19 fused, 381 lost, the drop counter
  // unchanged (each source sent one frame, so no sequence number showed a gap).
  auto server = startServer(occ4d::testing::domains::kManySourcesBurst, {"--set", "forecaster=none"});
  HostilePeer peer(occ4d::testing::domains::kManySourcesBurst);
  ASSERT_TRUE(peer.waitForServer(20s));
  client::Client c(options(occ4d::testing::domains::kManySourcesBurst));
  constexpr int kSources = 400;
  for (int i = 0; i < kSources; ++i) {
    RawForecast f;
    f.source_id = "burst-" + std::to_string(i);
    f.seq = 0;
    f.stamp = 1.0;
    f.grid = {-2, -2, -1, 0.5f, 0.5f, 0.5f, 8, 8, 4};
    f.steps = {RawStep{0, 0.1f, {voxel(uint32_t(i % 256))}}};
    ASSERT_EQ(peer.send(f), DDS_RETCODE_OK);
  }
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  client::ServerStatus st;
  for (;;) {
    st = c.status();
    if (st.frames_fused + st.frames_rejected >= uint64_t(kSources) ||
        std::chrono::steady_clock::now() > deadline)
      break;
    std::this_thread::sleep_for(50ms);
  }
  std::printf("burst from %d sources: %llu fused, %llu counted as dropped\n", kSources,
              (unsigned long long)st.frames_fused, (unsigned long long)rejectedFor(st, "dropped"));
  EXPECT_EQ(st.frames_fused + st.frames_rejected, uint64_t(kSources));
  EXPECT_EQ(st.frames_rejected, rejectedFor(st, "dropped"));

  // One source's burst past the inbox: a frame dropped there is counted once, not a second time
  // as the gap it leaves in the source's sequence numbers.
  constexpr int kOneSource = 1000;
  const uint64_t handled_before = st.frames_fused + st.frames_rejected;
  for (int i = 1; i <= kOneSource; ++i) {
    RawForecast f;
    f.source_id = "burst-one";
    f.seq = uint64_t(i);
    f.stamp = 1.0;
    f.grid = {-2, -2, -1, 0.5f, 0.5f, 0.5f, 8, 8, 4};
    f.steps = {RawStep{0, 0.1f, {voxel(uint32_t(i % 256))}}};
    ASSERT_EQ(peer.send(f), DDS_RETCODE_OK);
  }
  const auto deadline_one = std::chrono::steady_clock::now() + 60s;
  for (;;) {
    st = c.status();
    if (st.frames_fused + st.frames_rejected >= handled_before + kOneSource ||
        std::chrono::steady_clock::now() > deadline_one)
      break;
    std::this_thread::sleep_for(50ms);
  }
  std::printf("then %d frames from one source: %llu fused, %llu counted as dropped in all\n", kOneSource,
              (unsigned long long)st.frames_fused, (unsigned long long)rejectedFor(st, "dropped"));
  EXPECT_EQ(st.frames_fused + st.frames_rejected, handled_before + kOneSource);
  std::string reasons;  // which reasons, when it is not "dropped" alone
  for (const auto& [reason, count] : st.rejected) reasons += reason + "=" + std::to_string(count) + " ";
  EXPECT_EQ(st.frames_rejected, rejectedFor(st, "dropped")) << "rejected by reason: " << reasons;
  server->signal(SIGINT);
  EXPECT_EQ(server->wait(20s), 0) << server->output();
  // Said once per burst, not once per frame.
  size_t lines = 0;
  for (size_t at = 0; (at = server->output().find("lost before", at)) != std::string::npos; ++at) ++lines;
  EXPECT_LE(lines, 10u) << server->output();
}
