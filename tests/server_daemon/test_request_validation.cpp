// Request decoding and validation (server/daemon/request_validation.hpp) without DDS: the bounds
// are checked before anything is copied, and each refusal says what to change.

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>

#include "occ4d/transport/convert.hpp"
#include "request_validation.hpp"
#include "server.hpp"

using namespace occ4d::server;

namespace {

const RequestLimits kLimits{};
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

bool refusedWith(const RequestVerdict& v, const std::string& piece) {
  return !v.ok() && v.message.find(piece) != std::string::npos;
}

}  // namespace

TEST(RequestValidation, ClientIdsThatCannotNameAPartitionAreRefused) {
  EXPECT_TRUE(validateClientId("host-123-abcdef").ok());
  EXPECT_TRUE(validateClientId("a.b_c-D9").ok());
  for (const std::string bad : {"", "*", "occ4d?", "a[b]", "../x", "x/y", "a\\b", ".hidden", "a..b", "tab\t",
                                "sp ace", "caf\xc3\xa9"})
    EXPECT_FALSE(validateClientId(bad).ok()) << "accepted '" << bad << "'";
  EXPECT_TRUE(refusedWith(validateClientId(std::string(129, 'a')), "at most 128"));
  EXPECT_TRUE(validateClientId(std::string(128, 'a')).ok());
  EXPECT_TRUE(refusedWith(validateClientId("a*"), "wildcards"));
}

// The 100 kB client id that crashed dds_create_writer: refused, and not copied whole.
TEST(RequestValidation, HugeClientIdIsRefusedWithoutCopyingIt) {
  std::string huge(100000, 'x');
  occ4d_msgs_RequestHeader h{};
  h.client_id = huge.data();
  h.session = 7;
  h.seq = 3;
  RequestIdentity who;
  const RequestVerdict v = decodeIdentity(h, &who);
  EXPECT_TRUE(refusedWith(v, "longer than 128"));
  EXPECT_TRUE(who.client_id.empty());
  h.client_id = nullptr;
  EXPECT_FALSE(decodeIdentity(h, &who).ok()) << "a null id must be refused";
  std::string ok = "client-1";
  h.client_id = ok.data();
  h.nonce = 99;
  ASSERT_TRUE(decodeIdentity(h, &who).ok());
  EXPECT_EQ(who.client_id, "client-1");
  EXPECT_EQ(who.session, 7u);
  EXPECT_EQ(who.seq, 3u);
  EXPECT_EQ(who.nonce, 99u);
}

TEST(RequestValidation, FlowBoundsPointsTimesFollowTimeBeforeCopying) {
  std::vector<occ4d_msgs_Vec3> pts(100000, occ4d_msgs_Vec3{1, 2, 3});
  occ4d_msgs_FlowRequest r{};
  r.points._buffer = pts.data();
  r.points._length = uint32_t(pts.size());
  r.follow_dt = 10.0;
  FlowQuery q;
  EXPECT_TRUE(refusedWith(decodeFlow(r, kLimits, &q), "point-seconds"));
  EXPECT_TRUE(q.points.empty()) << "points were copied before the bound was checked";
  r.follow_dt = 0.0;  // not followed: only the point count bounds it
  EXPECT_TRUE(decodeFlow(r, kLimits, &q).ok());
  EXPECT_EQ(q.points.size(), pts.size());
  r.points._length = 2000;
  r.follow_dt = 10.0;  // 20000 point-seconds: at the bound
  EXPECT_TRUE(decodeFlow(r, kLimits, &q).ok());
  r.follow_dt = kNan;
  EXPECT_TRUE(refusedWith(decodeFlow(r, kLimits, &q), "follow_dt"));
}

TEST(RequestValidation, OccupancyRefusesTooManyOrNonFinitePoints) {
  std::vector<float> xyz(3 * (kLimits.max_points + 1), 0.0f);
  occ4d_msgs_OccupancyRequest r{};
  r.points.xyz._buffer = xyz.data();
  r.points.xyz._length = uint32_t(xyz.size());
  OccupancyQuery q;
  EXPECT_TRUE(refusedWith(decodeOccupancy(r, kLimits, &q), "requests.max_points"));
  r.points.xyz._length = 9;
  xyz[4] = std::numeric_limits<float>::quiet_NaN();  // point 1's y
  EXPECT_TRUE(refusedWith(decodeOccupancy(r, kLimits, &q), "point 1"));
  xyz[4] = std::numeric_limits<float>::infinity();
  EXPECT_TRUE(refusedWith(decodeOccupancy(r, kLimits, &q), "point 1 has a NaN/Inf"));
  xyz[4] = 0;
  r.points.xyz._length = 8;  // not 3 values a point
  EXPECT_TRUE(refusedWith(decodeOccupancy(r, kLimits, &q), "3 per point"));
  r.points.xyz._length = 9;
  r.points.origin.z = kNan;
  EXPECT_TRUE(refusedWith(decodeOccupancy(r, kLimits, &q), "origin has a NaN/Inf"));
  r.points.origin.z = 0;
  r.time.t = std::numeric_limits<double>::infinity();
  EXPECT_TRUE(refusedWith(decodeOccupancy(r, kLimits, &q), "NaN/Inf"));
  r.time.t = 1.5;
  ASSERT_TRUE(decodeOccupancy(r, kLimits, &q).ok());
  EXPECT_EQ(q.points.size(), 3u);
  r.points.xyz._buffer = nullptr;  // a length with no data (hand-made sample)
  EXPECT_FALSE(decodeOccupancy(r, kLimits, &q).ok());
}

TEST(RequestValidation, OccupancyPointsAreTheOriginPlusTheirOffsets) {
  std::vector<float> xyz = {0.5f, -1.25f, 2.0f, 28.0f, 0.0f, -1.0f};
  occ4d_msgs_OccupancyRequest r{};
  r.points.origin = {1024.0, -2048.0, 0.0};
  r.points.xyz._buffer = xyz.data();
  r.points.xyz._length = uint32_t(xyz.size());
  OccupancyQuery q;
  ASSERT_TRUE(decodeOccupancy(r, kLimits, &q).ok());
  ASSERT_EQ(q.points.size(), 2u);
  EXPECT_EQ(q.points[0], Eigen::Vector3d(1024.5, -2049.25, 2.0));
  EXPECT_EQ(q.points[1], Eigen::Vector3d(1052.0, -2048.0, -1.0));
}

TEST(RequestValidation, CheckCountsWaypointsBeforeCopyingAny) {
  std::vector<occ4d_msgs_PlanWaypoint> wps(1000000, occ4d_msgs_PlanWaypoint{0.5, 1, 0, 0, 1, false, 0});
  occ4d_msgs_TrajectoryInput tr{};
  tr.waypoints._buffer = wps.data();
  tr.waypoints._length = uint32_t(wps.size());
  occ4d_msgs_CheckRequest r{};
  r.ego = {-1, 0, 0, 0};
  r.trajectories._buffer = &tr;
  r.trajectories._length = 1;
  CheckQuery q;
  EXPECT_TRUE(refusedWith(decodeCheck(r, kLimits, &q), "requests.max_check_waypoints"));
  EXPECT_TRUE(q.trajectories.empty());
  tr.waypoints._length = 3;
  wps[2].t = 1e300;
  EXPECT_TRUE(refusedWith(decodeCheck(r, kLimits, &q), "waypoint times"));
  wps[2].t = 1.5;
  ASSERT_TRUE(decodeCheck(r, kLimits, &q).ok());
  EXPECT_DOUBLE_EQ(q.t_max, 1.5);
  r.trajectories._length = 0;
  EXPECT_TRUE(refusedWith(decodeCheck(r, kLimits, &q), "no trajectories"));
}

TEST(RequestValidation, PlanAndRolloutBoundHorizonsCandidatesAndEnums) {
  occ4d_msgs_PlanRequest p{};
  p.ego = {-1, 0, 0, 0};
  p.command = 1;
  PlanQuery pq;
  EXPECT_TRUE(decodePlan(p, kLimits, &pq).ok());
  p.command = 9;
  EXPECT_TRUE(refusedWith(decodePlan(p, kLimits, &pq), "unknown"));
  p.command = -1;
  p.horizon_steps = 4000000000u;
  EXPECT_TRUE(refusedWith(decodePlan(p, kLimits, &pq), "horizon_steps"));
  p.horizon_steps = 0;
  p.top_k = 1000000;
  EXPECT_TRUE(refusedWith(decodePlan(p, kLimits, &pq), "top_k"));
  p.top_k = 3;
  p.has_weights = true;
  p.weights = {1, 1, -5, 1, 1, 1};
  EXPECT_TRUE(refusedWith(decodePlan(p, kLimits, &pq), "cost weights"));

  occ4d_msgs_RolloutRequest r{};
  r.ego = {-1, 0, 0, 0};
  r.command = 1;
  r.steps = 3;
  RolloutQuery rq;
  EXPECT_TRUE(decodeRollout(r, kLimits, &rq).ok());
  r.steps = 1000000;
  EXPECT_TRUE(refusedWith(decodeRollout(r, kLimits, &rq), "steps must be in"));
  r.steps = 3;
  r.horizon_steps = 4000000000u;
  EXPECT_TRUE(refusedWith(decodeRollout(r, kLimits, &rq), "horizon_steps"));
}

TEST(RequestValidation, RenderSizeCountsEveryFrame) {
  RenderQuery q;
  q.mode = "strip";
  q.range_m = 51.2;
  q.px_per_m = 80;  // 8192 px a layer: one fits, a strip of five does not
  EXPECT_TRUE(validateRenderSize(q, 1, kLimits).ok());
  EXPECT_TRUE(refusedWith(validateRenderSize(q, 5, kLimits), "requests.max_render_pixels"));
  q.px_per_m = 1e9;
  EXPECT_TRUE(refusedWith(validateRenderSize(q, 1, kLimits), "px wide"));
  occ4d_msgs_RenderRequest r{};
  std::string mode = "movie";
  r.mode = mode.data();
  RenderQuery out;
  EXPECT_TRUE(refusedWith(decodeRender(r, kLimits, &out), "unknown render mode"));
}

TEST(RequestValidation, ExportPrefixesMustStayInsideTheExportDirectory) {
  occ4d_msgs_ExportRequest r{};
  ExportQuery q;
  for (const std::string bad : {"../x/", "a/../../b", "/abs/", "..", "a\\b"}) {
    std::string p = bad;
    r.name_prefix = p.data();
    EXPECT_FALSE(decodeExport(r, kLimits, &q).ok()) << "accepted prefix '" << bad << "'";
  }
  std::string fine = "run1/a..b/";  // ".." inside a name is not a parent reference
  r.name_prefix = fine.data();
  EXPECT_TRUE(decodeExport(r, kLimits, &q).ok());
  std::string huge(10000, 'a');
  r.name_prefix = huge.data();
  EXPECT_TRUE(refusedWith(decodeExport(r, kLimits, &q), "longer than 256"));
}

// docs/PROTOCOL.md's table of request bounds names every bound's config key (so the table cannot
// silently fall behind the code's keys).
TEST(RequestValidation, ProtocolDocTableNamesEveryRequestBound) {
  std::ifstream in(std::string(OCC4D_SOURCE_DIR) + "/docs/PROTOCOL.md");
  ASSERT_TRUE(in) << "docs/PROTOCOL.md not found";
  std::stringstream readme;
  readme << in.rdbuf();
  for (const auto& key : configKeys()) {
    if (key.name.rfind("requests.", 0) == 0) {
      EXPECT_NE(readme.str().find("`" + key.name + "`"), std::string::npos)
          << "docs/PROTOCOL.md lacks " << key.name;
    }
  }
  for (const char* request :
       {"occupancy", "box", "flow", "plan", "check", "rollout", "cancel", "export", "render", "client id"})
    EXPECT_NE(readme.str().find("| " + std::string(request) + " |"), std::string::npos)
        << "docs/PROTOCOL.md's request bounds table lacks a row for " << request;
}

// Issue 30 D4: Cyclone's MaxSampleSize, set from the limits, must let every legal frame and
// reply through and nothing much larger.
TEST(MaxSampleBytes, CoversTheLargestLegalFrameAndReplyTwiceAndFollowsTheLimits) {
  ServerConfig c;
  const uint64_t frame = occ4d::transport::largestFrameSampleBytes(c.limits);
  const uint64_t bound = maxSampleBytes(c);
  // 16 steps of 2 MiB masks and 4 M voxels of 24 bytes.
  EXPECT_GE(frame, 16ull * (2u << 20) + 4'000'000ull * 24);
  EXPECT_EQ(bound, 2 * frame) << "the default frame is larger than any default reply";
  EXPECT_GE(bound, 2ull * c.requests.max_box_voxels * 32);
  EXPECT_GE(bound, 2ull * uint64_t(c.requests.max_stream_mb * 1024 * 1024));
  std::printf("default MaxSampleSize: %.1f MB (largest frame %.1f MB)\n", double(bound) / 1e6,
              double(frame) / 1e6);
  c.requests.max_stream_mb = 200;  // a larger reply raises it
  EXPECT_EQ(maxSampleBytes(c), 2 * (200ull * 1024 * 1024 + 1024 * 1024));
  c.requests.max_stream_mb = 1024;
  EXPECT_EQ(maxSampleBytes(c), 2147483647ull) << "Cyclone's largest";
  ServerConfig small;
  small.limits.max_steps = 1;
  small.limits.max_grid_cells = 1000;
  small.limits.max_total_voxels = small.limits.max_voxels_per_step = 10;
  small.requests.max_box_voxels = 10;
  small.requests.max_stream_mb = 0.01;
  small.requests.max_points = 10;
  EXPECT_EQ(maxSampleBytes(small), 4u << 20) << "the floor, for every other request";
}
