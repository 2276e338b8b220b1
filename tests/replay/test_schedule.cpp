// Which frames occ4d-replay publishes: windows of one drive give each sweep once, at its own
// stamp; independent scenes are shifted to follow on, under a source id of their own.

#include <gtest/gtest.h>

#include <cmath>

#include "occ4d/replay/schedule.hpp"

using namespace occ4d;
using occ4d::replay::Mode;
using occ4d::replay::Schedule;

namespace {

/// Recorded time of frame `frame` of a drive: 0.45-0.55 s apart, as real keyframes are.
double recorded(int frame) { return 1000.0 + 0.5 * frame + ((frame % 2) ? 0.05 : -0.05); }

/// A window of a drive: h = 2, f = 2, present = frame `present` of the drive. Manifest stamps
/// are relative to the window's present (as the reader gives them); with `timestamps`, frames
/// carry their recorded time (imported sets), else not (simulated sets, each its own scene).
/// One observed voxel per observed frame, its index = the drive's frame number, so the test can
/// tell which sweep each published frame is.
sim::SequenceData window(int present, bool timestamps = true) {
  sim::SequenceData s;
  s.name = "seq_" + std::to_string(present);
  s.grid = GridSpec::coarse();
  s.history = 2;
  s.future = 2;
  s.dt = 0.5;
  for (int t = -2; t <= 2; ++t) {
    sim::FrameData f;
    f.t = t;
    f.stamp = timestamps ? recorded(present + t) - recorded(present) : 0.5 * t;
    if (timestamps) f.timestamp_us = std::llround(recorded(present + t) * 1e6);
    f.semantics.push_back({uint32_t(present + t), 11});
    s.frames.push_back(f);
  }
  for (int t = -2; t <= 0; ++t) {
    sim::ObservedData o;
    o.t = t;
    o.voxels.push_back({uint32_t(present + t), 11, 0.9f, Eigen::Vector3f::Zero()});
    s.observed.push_back(o);
  }
  return s;
}

}  // namespace

TEST(ReplaySchedule, WindowsOfOneDrivePublishEachSweepOnceAtItsStamp) {
  Schedule sched(Mode::kObserved, "car");
  for (int present = 2; present <= 6; ++present) sched.add(window(present));
  const auto& frames = sched.frames();
  ASSERT_EQ(frames.size(), 7u);  // drive frames 0..6
  for (size_t k = 0; k < frames.size(); ++k) {
    ASSERT_EQ(frames[k].observed.occupancy.voxels.size(), 1u);
    EXPECT_EQ(frames[k].observed.occupancy.voxels[0].index, k)
        << "sweep " << k << " out of order or repeated";
    EXPECT_NEAR(frames[k].stamp, recorded(int(k)) - recorded(2), 1e-6)
        << "the recorded time (relative to the first present), not t * dt";
    EXPECT_EQ(frames[k].source_id, "car");
    EXPECT_EQ(frames[k].seq, k);
  }
  EXPECT_EQ(sched.segments(), 1);
}

TEST(ReplaySchedule, OracleModeIssuesOneForecastPerPresent) {
  Schedule sched(Mode::kOracle, "oracle");
  for (int present = 2; present <= 4; ++present) sched.add(window(present));
  const auto& frames = sched.frames();
  ASSERT_EQ(frames.size(), 3u);
  for (size_t k = 0; k < frames.size(); ++k) {
    const ForecastFrame& f = frames[k].forecast;
    EXPECT_NEAR(f.stamp, recorded(2 + int(k)) - recorded(2), 1e-6);
    ASSERT_EQ(f.steps.size(), 3u);  // j = 0..f
    EXPECT_EQ(f.steps[0].occupancy.voxels[0].index, 2 + k);
    EXPECT_EQ(f.source_id, "oracle");
    EXPECT_EQ(f.sequence, k);
  }
}

TEST(ReplaySchedule, IndependentScenesFollowOnUnderSourcesOfTheirOwn) {
  Schedule sched(Mode::kObserved, "sim");
  sched.add(window(2, false));
  sched.add(window(2, false));  // a second scene whose clock starts again
  const auto& frames = sched.frames();
  ASSERT_EQ(frames.size(), 6u);
  for (size_t k = 1; k < frames.size(); ++k) EXPECT_GT(frames[k].stamp, frames[k - 1].stamp);
  EXPECT_EQ(frames[2].source_id, "sim");
  EXPECT_EQ(frames[3].source_id, "sim#1");
  EXPECT_EQ(frames[3].seq, 0u);
  EXPECT_NEAR(frames[3].stamp - frames[2].stamp, 0.5, 1e-9) << "one dt after the previous scene";
  EXPECT_EQ(sched.segments(), 2);
}
