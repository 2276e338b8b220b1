// QueryService without DDS: what occupancy, box, flow and status answer on a map, and how a
// request its decoder refused is answered.

#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "cancel_book.hpp"
#include "query_service.hpp"
#include "request_validation.hpp"
#include "service_fixture.hpp"
#include "stats.hpp"

namespace occ4d::server {
namespace {

struct Fixture : ServiceFixture {
  ServerStats stats;
  CancelBook cancels;
  const QueryService service{map, config, stats, cancels};
};

const Eigen::Vector3d kLeadCar{20.0, 0.0, -1.1};  // the demo's lead car at t = 0 (moves +8 m/s in x)
const Eigen::Vector3d kTruck{-15.0, -5.0, -0.5};  // the parked truck

OccupancyQuery at(std::vector<Eigen::Vector3d> points, double t = 0.0) {
  OccupancyQuery q;
  q.when.t = t;
  q.points = std::move(points);
  return q;
}

TEST(QueryService, AnEmptyMapAnswersUnknownNotAnError) {
  Fixture f;
  const OccupancyOutcome a = f.service.occupancy(at({kLeadCar}, 1.0));
  ASSERT_TRUE(a.ok()) << a.error;
  ASSERT_EQ(a.results.size(), 1u);
  EXPECT_EQ(a.results[0].state, VoxelState::kUnknown);
  EXPECT_DOUBLE_EQ(a.t_abs, f.map.newestStamp() + 1.0);
  BoxQuery b;
  b.lo = kLeadCar.array() - 3.0;
  b.hi = kLeadCar.array() + 3.0;
  b.max_voxels = 10;
  const BoxOutcome box = f.service.box(b);
  ASSERT_TRUE(box.ok()) << box.error;
  EXPECT_TRUE(box.voxels.empty());
  EXPECT_DOUBLE_EQ(box.voxel_size, f.config.map.resolution);
  const StatusOutcome s = f.service.status(2.5);
  EXPECT_TRUE(s.ok());
  EXPECT_TRUE(s.layers.empty());
  EXPECT_DOUBLE_EQ(s.uptime_s, 2.5);
}

TEST(QueryService, AnswersOccupancyBoxAndFlowOnAFusedFrame) {
  Fixture f;
  f.fuseDemo();
  const OccupancyOutcome a = f.service.occupancy(at({kLeadCar, kTruck, {0.0, 300.0, 0.0}}));
  ASSERT_TRUE(a.ok()) << a.error;
  ASSERT_EQ(a.results.size(), 3u);
  EXPECT_EQ(a.results[0].state, VoxelState::kOccupied);
  EXPECT_EQ(a.results[0].cls, 4);
  EXPECT_EQ(a.results[1].state, VoxelState::kOccupied);
  EXPECT_EQ(a.results[1].cls, 10);
  EXPECT_EQ(a.results[2].state, VoxelState::kUnknown) << "300 m away: outside every layer";
  // 1 s later the lead car has moved 8 m on: its old place is no longer occupied, its new one is.
  const OccupancyOutcome later =
      f.service.occupancy(at({kLeadCar, kLeadCar + Eigen::Vector3d(8, 0, 0)}, 1.0));
  ASSERT_TRUE(later.ok()) << later.error;
  EXPECT_NE(later.results[0].state, VoxelState::kOccupied);
  EXPECT_EQ(later.results[1].state, VoxelState::kOccupied);
  // The demo's ego frame is the world: points in the ego frame answer the same.
  OccupancyQuery ego = at({kLeadCar});
  ego.when.points_in_ego = true;
  EXPECT_EQ(f.service.occupancy(ego).results.at(0).state, VoxelState::kOccupied);

  BoxQuery b;
  b.lo = kLeadCar - Eigen::Vector3d(3, 2, 0.5);  // above the ground (class 11)
  b.hi = kLeadCar + Eigen::Vector3d(3, 2, 0.5);
  b.max_voxels = 100000;
  const BoxOutcome box = f.service.box(b);
  ASSERT_TRUE(box.ok()) << box.error;
  ASSERT_FALSE(box.voxels.empty());
  EXPECT_FALSE(box.truncated);
  for (const auto& v : box.voxels) EXPECT_EQ(v.cls, 4);
  b.max_voxels = 1;
  const BoxOutcome cut = f.service.box(b);
  EXPECT_EQ(cut.voxels.size(), 1u);
  EXPECT_TRUE(cut.truncated);

  FlowQuery fq;
  fq.points = {kLeadCar};
  fq.follow_dt = 1.0;
  const FlowOutcome flow = f.service.flow(fq);
  ASSERT_TRUE(flow.ok()) << flow.error;
  ASSERT_EQ(flow.results.size(), 1u);
  EXPECT_EQ(flow.results[0].at.state, VoxelState::kOccupied);
  EXPECT_NEAR(flow.results[0].velocity_world.x(), 8.0, 2.0);
  ASSERT_TRUE(flow.results[0].future_valid);
  EXPECT_NEAR(flow.results[0].future_position.x(), kLeadCar.x() + 8.0, 2.0);
}

TEST(QueryService, StatusSaysWhatTheMapAndCountersHold) {
  Fixture f;
  f.fuseDemo();
  f.stats.frames_fused = 1;
  f.stats.rejected[size_t(RejectReason::kStale)] = 2;
  auto control = f.cancels.track("alice.1", 5);
  const StatusOutcome s = f.service.status(0.0);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.version.rfind("occ4d ", 0), 0u) << s.version;
  EXPECT_EQ(s.layers.size(), f.map.layers().size());
  EXPECT_EQ(s.layers.size(), 7u) << "now and 6 future steps";
  EXPECT_EQ(s.frames_fused, 1u);
  EXPECT_EQ(s.frames_rejected, 2u);
  ASSERT_EQ(s.rejected.size(), size_t(RejectReason::kCount) - 1);
  EXPECT_EQ(s.rejected[size_t(RejectReason::kStale) - 1].count, 2u);
  EXPECT_EQ(s.rejected[size_t(RejectReason::kStale) - 1].reason, reasonName(RejectReason::kStale));
  EXPECT_EQ(s.planning_queued, 1u);
  EXPECT_DOUBLE_EQ(s.resolution, f.config.map.resolution);
}

TEST(QueryService, StatusTotalIsTheSumOfItsReasonsWhileIngestCounts) {
  // Ingest counts a burst of inbox drops in one step while status is being answered: the total
  // must be the sum of the per-reason counts in the same answer (it once was a second read, and
  // a loaded machine saw 806 refused of which 75 had a reason).
  Fixture f;
  std::atomic<bool> stop{false};
  std::thread ingest([&] {
    while (!stop) {
      f.stats.rejected[size_t(RejectReason::kDropped)] += 700;
      f.stats.rejected[size_t(RejectReason::kStale)] += 1;
    }
  });
  size_t torn = 0;
  for (int i = 0; i < 20000; ++i) {
    const StatusOutcome s = f.service.status(0.0);
    uint64_t sum = 0;
    for (const auto& r : s.rejected) sum += r.count;
    torn += sum != s.frames_rejected;
  }
  stop = true;
  ingest.join();
  EXPECT_EQ(torn, 0u) << "status answers whose total was not the sum of their reasons";
}

// The endpoints answer a request their decoder refused with refused(): kBadRequest, the decoder's
// reason, and the asked time (and a box's voxel size) as before.
TEST(QueryService, RefusedRequestsAreBadRequestsWithTheDecodersReason) {
  Fixture f;
  f.fuseDemo();
  RequestLimits limits;
  limits.max_points = 2;
  std::vector<float> xyz = {20, 0, -1.1f, 20, 0, -1.1f, 20, 0, -1.1f};
  occ4d_msgs_OccupancyRequest req{};
  req.time.t = 0.5;
  req.time.t_relative = true;
  req.points.xyz._buffer = xyz.data();
  req.points.xyz._length = req.points.xyz._maximum = uint32_t(xyz.size());
  OccupancyQuery q;
  const RequestVerdict too_many = decodeOccupancy(req, limits, &q);
  ASSERT_FALSE(too_many.ok());
  const OccupancyOutcome a = f.service.refused(q, too_many.message);
  EXPECT_EQ(a.status, ReplyStatus::kBadRequest);
  EXPECT_NE(a.error.find("at most 2 per request"), std::string::npos) << a.error;
  EXPECT_TRUE(a.results.empty());
  EXPECT_DOUBLE_EQ(a.t_abs, f.map.newestStamp() + 0.5);

  occ4d_msgs_BoxRequest box{};
  box.min_corner = {1, 1, 1};
  box.max_corner = {0, 2, 2};
  box.max_voxels = 10;
  BoxQuery bq;
  const RequestVerdict bad_bounds = decodeBox(box, limits, &bq);
  ASSERT_FALSE(bad_bounds.ok());
  const BoxOutcome b = f.service.refused(bq, bad_bounds.message);
  EXPECT_EQ(b.status, ReplyStatus::kBadRequest);
  EXPECT_NE(b.error.find("must not exceed max_corner"), std::string::npos) << b.error;
  EXPECT_DOUBLE_EQ(b.voxel_size, f.config.map.resolution);

  occ4d_msgs_FlowRequest flow{};
  flow.follow_dt = 11.0;
  FlowQuery fq;
  const RequestVerdict long_follow = decodeFlow(flow, limits, &fq);
  ASSERT_FALSE(long_follow.ok());
  const FlowOutcome fa = f.service.refused(fq, long_follow.message);
  EXPECT_EQ(fa.status, ReplyStatus::kBadRequest);
  EXPECT_NE(fa.error.find("follow_dt must be in [0, 10] s"), std::string::npos) << fa.error;
}

}  // namespace
}  // namespace occ4d::server
