// The hostile request corpus: requests no client library would send (absurd sizes, NaN/Inf,
// unknown enums, huge strings, absurd horizons, candidate counts and image sizes, path escapes,
// empty batches, bad client ids), written with the raw Cyclone C API against occ4d's IDL to a
// real occ4d-server process. Each must be refused with its reason in the reply (or, for a client
// id that names no reply partition, dropped and counted); the server keeps serving, the map is
// untouched, and its RSS stays bounded.

#include <gtest/gtest.h>

#include <filesystem>
#include <functional>
#include <limits>
#include <thread>

#include "../integration/process.hpp"
#include "../integration/raw_dds.hpp"
#include "../integration/test_domains.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"
#include "occ4d_plan.h"
#include "occ4d_query.h"

using namespace occ4d;
using namespace occ4d::testing;
using namespace std::chrono_literals;

namespace {

constexpr int kDomainCorpus = occ4d::testing::domains::kHostileRequests;
constexpr int kDomainClientIds = occ4d::testing::domains::kClientIds;

const RawEndpoint kOccupancy{&occ4d_msgs_OccupancyRequest_desc, transport::kOccupancyRequestTopic,
                             &occ4d_msgs_OccupancyReply_desc, transport::kOccupancyReplyTopic};
const RawEndpoint kBox{&occ4d_msgs_BoxRequest_desc, transport::kBoxRequestTopic, &occ4d_msgs_BoxReply_desc,
                       transport::kBoxReplyTopic};
const RawEndpoint kFlow{&occ4d_msgs_FlowRequest_desc, transport::kFlowRequestTopic,
                        &occ4d_msgs_FlowReply_desc, transport::kFlowReplyTopic};
const RawEndpoint kStatus{&occ4d_msgs_StatusRequest_desc, transport::kStatusRequestTopic,
                          &occ4d_msgs_StatusReply_desc, transport::kStatusReplyTopic};
const RawEndpoint kPlan{&occ4d_msgs_PlanRequest_desc, transport::kPlanRequestTopic,
                        &occ4d_msgs_PlanReply_desc, transport::kPlanReplyTopic};
const RawEndpoint kCheck{&occ4d_msgs_CheckRequest_desc, transport::kCheckRequestTopic,
                         &occ4d_msgs_CheckReply_desc, transport::kCheckReplyTopic};
const RawEndpoint kRollout{&occ4d_msgs_RolloutRequest_desc, transport::kRolloutRequestTopic,
                           &occ4d_msgs_RolloutReply_desc, transport::kRolloutReplyTopic};
const RawEndpoint kCancel{&occ4d_msgs_CancelRequest_desc, transport::kCancelRequestTopic,
                          &occ4d_msgs_CancelReply_desc, transport::kCancelReplyTopic};
const RawEndpoint kExport{&occ4d_msgs_ExportRequest_desc, transport::kExportRequestTopic,
                          &occ4d_msgs_ExportReply_desc, transport::kExportReplyTopic};
const RawEndpoint kRender{&occ4d_msgs_RenderRequest_desc, transport::kRenderRequestTopic,
                          &occ4d_msgs_RenderReply_desc, transport::kRenderReplyTopic};

const std::string kId = "hostile-corpus";
constexpr uint64_t kSession = 0xC0FFEE;

std::unique_ptr<ChildProcess> startServer(int domain, const std::string& export_dir) {
  auto p = std::make_unique<ChildProcess>(std::vector<std::string>{
      OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level", "warn", "--set",
      "export_dir=" + export_dir, "--set", "requests.export_max_disk_mb=1"});
  EXPECT_TRUE(p->waitForOutput("ready", 120s)) << p->output();
  return p;
}

client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 20000ms;
  return o;
}

/// One corpus entry: sends its request with header seq `seq` and names the endpoint it used.
struct HostileCase {
  std::string name;
  std::string expected;  ///< a piece of the reason the reply must carry
  std::function<const RawEndpoint*(RawPeer&, uint64_t seq)> send;
};

template <typename Req>
const RawEndpoint* sendWith(RawPeer& peer, const RawEndpoint& ep, Req& req, uint64_t seq) {
  setHeader(req.header, kId, kSession, seq);
  EXPECT_TRUE(peer.send(ep, &req)) << "no server matched " << ep.request_topic;
  return &ep;
}

std::vector<HostileCase> corpus() {
  std::vector<HostileCase> c;
  auto points = [](size_t n, double v) {
    return std::vector<occ4d_msgs_Vec3>(n, occ4d_msgs_Vec3{v, v, 0.0});
  };
  // Occupancy requests carry PackedPoints (occ4d_query.idl): n points of (v, v, 0) as float32.
  auto occupancy = [](std::string name, std::string expected, size_t n, double v, double t) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         std::vector<float> xyz;
                         for (size_t i = 0; i < n; ++i) xyz.insert(xyz.end(), {float(v), float(v), 0.0f});
                         occ4d_msgs_OccupancyRequest r{};
                         r.time = {t, true, false};
                         r.points.xyz._buffer = xyz.data();
                         r.points.xyz._length = r.points.xyz._maximum = uint32_t(xyz.size());
                         return sendWith(p, kOccupancy, r, seq);
                       }};
  };
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  c.push_back(occupancy("occupancy point NaN", "NaN/Inf", 3, nan, 0.0));
  c.push_back(occupancy("occupancy point Inf", "NaN/Inf", 3, inf, 0.0));
  c.push_back(occupancy("occupancy 100001 points", "at most 100000", 100001, 1.0, 0.0));
  c.push_back(occupancy("occupancy time NaN", "NaN/Inf", 1, 1.0, nan));
  c.push_back(occupancy("occupancy time 1e300", "out of range", 1, 1.0, 1e300));
  c.push_back(HostileCase{"occupancy 4 coordinates", "3 per point", [](RawPeer& p, uint64_t seq) {
                            float xyz[4] = {1, 2, 3, 4};
                            occ4d_msgs_OccupancyRequest r{};
                            r.points.xyz._buffer = xyz;
                            r.points.xyz._length = r.points.xyz._maximum = 4;
                            return sendWith(p, kOccupancy, r, seq);
                          }});
  c.push_back(HostileCase{"occupancy origin NaN", "origin has a NaN/Inf", [nan](RawPeer& p, uint64_t seq) {
                            float xyz[3] = {1, 2, 3};
                            occ4d_msgs_OccupancyRequest r{};
                            r.points.origin = {nan, 0.0, 0.0};
                            r.points.xyz._buffer = xyz;
                            r.points.xyz._length = r.points.xyz._maximum = 3;
                            return sendWith(p, kOccupancy, r, seq);
                          }});

  auto box = [](std::string name, std::string expected, occ4d_msgs_Vec3 lo, occ4d_msgs_Vec3 hi,
                uint32_t max_voxels) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         occ4d_msgs_BoxRequest r{};
                         r.time = {0.0, true, false};
                         r.min_corner = lo;
                         r.max_corner = hi;
                         r.max_voxels = max_voxels;
                         return sendWith(p, kBox, r, seq);
                       }};
  };
  c.push_back(box("box min above max", "must not exceed", {5, 5, 5}, {0, 0, 0}, 100));
  c.push_back(box("box max_voxels 0", "max_voxels must be in", {0, 0, 0}, {1, 1, 1}, 0));
  c.push_back(box("box max_voxels 4e9", "max_voxels must be in", {0, 0, 0}, {1, 1, 1}, 4000000000u));
  c.push_back(box("box corner Inf", "NaN/Inf", {0, 0, 0}, {inf, 1, 1}, 100));
  c.push_back(box("box 1e9 m wide", "larger than 100 km", {-1e9, 0, 0}, {1e9, 1, 1}, 100));

  auto flow = [points](std::string name, std::string expected, size_t n, double follow) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         auto pts = points(n, 1.0);
                         occ4d_msgs_FlowRequest r{};
                         r.time = {0.0, true, false};
                         r.follow_dt = follow;
                         r.points._buffer = pts.data();
                         r.points._length = r.points._maximum = uint32_t(pts.size());
                         return sendWith(p, kFlow, r, seq);
                       }};
  };
  c.push_back(flow("flow follow_dt NaN", "follow_dt must be in", 2, nan));
  c.push_back(flow("flow follow_dt -1", "follow_dt must be in", 2, -1.0));
  c.push_back(flow("flow 100k points x 10 s", "point-seconds", 100000, 10.0));

  auto plan = [](std::string name, std::string expected, std::function<void(occ4d_msgs_PlanRequest&)> edit) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         occ4d_msgs_PlanRequest r{};
                         r.ego = {-1.0, 0.0, 0.0, 0.0};
                         r.command = -1;
                         r.top_k = 3;
                         edit(r);
                         return sendWith(p, kPlan, r, seq);
                       }};
  };
  c.push_back(plan("plan unknown command 7", "command 7 is unknown", [](auto& r) { r.command = 7; }));
  c.push_back(
      plan("plan horizon 1e9 steps", "horizon_steps", [](auto& r) { r.horizon_steps = 1000000000u; }));
  c.push_back(plan("plan top_k 1e9", "top_k", [](auto& r) { r.top_k = 1000000000u; }));
  c.push_back(plan("plan weights NaN", "cost weights", [nan](auto& r) {
    r.has_weights = true;
    r.weights = {nan, 1, 1, 1, 1, 1};
  }));
  c.push_back(plan("plan ego speed Inf", "finite", [inf](auto& r) { r.ego.speed = inf; }));
  c.push_back(plan("plan ego length -3", "ego length", [](auto& r) { r.ego.length = -3.0; }));

  auto check = [](std::string name, std::string expected, size_t trajectories, size_t waypoints, double t) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         std::vector<occ4d_msgs_PlanWaypoint> wps(
                             waypoints, occ4d_msgs_PlanWaypoint{t, 1, 0, 0, 1, false, 0});
                         for (size_t i = 0; i < wps.size(); ++i) wps[i].t = t + 0.001 * double(i);
                         std::vector<occ4d_msgs_TrajectoryInput> in(trajectories);
                         for (auto& tr : in) {
                           tr.waypoints._buffer = wps.data();
                           tr.waypoints._length = tr.waypoints._maximum = uint32_t(wps.size());
                         }
                         occ4d_msgs_CheckRequest r{};
                         r.ego = {-1.0, 0.0, 0.0, 0.0};
                         r.trajectories._buffer = in.data();
                         r.trajectories._length = r.trajectories._maximum = uint32_t(in.size());
                         return sendWith(p, kCheck, r, seq);
                       }};
  };
  c.push_back(check("check empty batch", "no trajectories", 0, 0, 0.5));
  c.push_back(check("check 200k waypoints", "waypoints; at most", 1, 200000, 0.5));
  c.push_back(check("check 10000 trajectories", "trajectories; at most", 10000, 0, 0.5));
  c.push_back(check("check waypoint t 1e300", "waypoint times must be in", 1, 3, 1e300));
  c.push_back(check("check trajectory without waypoints", "has no waypoints", 2, 0, 0.5));

  auto rollout = [](std::string name, std::string expected, uint32_t steps, uint32_t horizon,
                    int8_t command) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         occ4d_msgs_RolloutRequest r{};
                         r.ego = {-1.0, 0.0, 0.0, 0.0};
                         r.command = command;
                         r.steps = steps;
                         r.horizon_steps = horizon;
                         return sendWith(p, kRollout, r, seq);
                       }};
  };
  c.push_back(rollout("rollout 0 steps", "steps must be in", 0, 4, 1));
  c.push_back(rollout("rollout 1e6 steps", "steps must be in", 1000000, 4, 1));
  c.push_back(rollout("rollout horizon 4e9", "horizon_steps", 3, 4000000000u, 1));
  c.push_back(rollout("rollout unknown command -100", "is unknown", 3, 4, -100));

  c.push_back({"cancel of seq 0", "target_seq 0", [](RawPeer& p, uint64_t seq) {
                 occ4d_msgs_CancelRequest r{};
                 r.target_seq = 0;
                 return sendWith(p, kCancel, r, seq);
               }});

  auto exportCase = [](std::string name, std::string expected, std::string prefix,
                       std::vector<std::string> formats, size_t keys, bool stream) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         std::vector<char*> fmts;
                         for (const auto& f : formats) fmts.push_back(const_cast<char*>(f.c_str()));
                         std::vector<int64_t> ks(keys, 0);
                         occ4d_msgs_ExportRequest r{};
                         r.layer_keys._buffer = ks.data();
                         r.layer_keys._length = r.layer_keys._maximum = uint32_t(ks.size());
                         r.relative_keys = true;
                         r.formats._buffer = fmts.data();
                         r.formats._length = r.formats._maximum = uint32_t(fmts.size());
                         r.name_prefix = const_cast<char*>(prefix.c_str());
                         r.stream = stream;
                         return sendWith(p, kExport, r, seq);
                       }};
  };
  c.push_back(
      exportCase("export prefix ../ escape", "contains '..'", "../../tmp/escape/", {"pcd"}, 0, false));
  c.push_back(exportCase("export absolute prefix", "is absolute", "/tmp/escape/", {"pcd"}, 0, false));
  c.push_back(exportCase("export unknown format", "unknown export format", "run/", {"exe"}, 0, false));
  c.push_back(
      exportCase("export 10 kB prefix", "longer than 256", std::string(10000, 'a'), {"pcd"}, 0, false));
  c.push_back(exportCase("export 5000 layer keys", "layer keys; at most", "run/", {"pcd"}, 5000, false));
  c.push_back(exportCase("export 40 formats", "formats per request", "run/",
                         std::vector<std::string>(40, "pcd"), 0, false));
  c.push_back(exportCase("export past the disk bound", "requests.export_max_disk_mb", "big/",
                         {"pcd_ascii", "ply_ascii"}, 0, false));

  auto render = [](std::string name, std::string expected, std::string mode, double range, double ppm) {
    return HostileCase{name, expected, [=](RawPeer& p, uint64_t seq) {
                         occ4d_msgs_RenderRequest r{};
                         r.mode = const_cast<char*>(mode.c_str());
                         r.range_m = range;
                         r.px_per_m = ppm;
                         return sendWith(p, kRender, r, seq);
                       }};
  };
  c.push_back(render("render unknown mode", "unknown render mode", "movie", 0, 0));
  c.push_back(render("render px_per_m 1e9", "px wide", "bev", 0, 1e9));
  c.push_back(render("render range NaN", "finite", "bev", nan, 0));
  // 8192 px per layer: before the bound OpenCV failed on the strip and no reply was sent at all.
  c.push_back(render("render 8192 px strip", "requests.max_render_pixels", "strip", 51.2, 80.0));
  c.push_back(render("render 8192 px gif", "requests.max_render_pixels", "gif", 51.2, 80.0));
  return c;
}

}  // namespace

TEST(HostileRequests, EachIsRefusedWithItsReasonAndTheServerKeepsServing) {
  const std::string export_dir = ::testing::TempDir() + "occ4d-hostile-export-" + std::to_string(::getpid());
  auto server = startServer(kDomainCorpus, export_dir);
  client::FramePublisher pub(options(kDomainCorpus));
  ASSERT_TRUE(pub.waitForServer(20s));
  client::Client c(options(kDomainCorpus));
  const ForecastFrame frame =
      scene::BoxScene::demo().forecast(1.0, 4, 0.5, GridSpec::coarse(), "world-model", 1);
  pub.publish(frame);
  for (auto deadline = std::chrono::steady_clock::now() + 30s; c.status().frames_fused < 1;) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused";
    std::this_thread::sleep_for(20ms);
  }
  const client::ServerStatus before = c.status();
  const long rss_before = rssKb(server->pid());

  RawPeer peer(kDomainCorpus, transport::replyPartition(kId, kSession));
  for (const RawEndpoint* ep :
       {&kOccupancy, &kBox, &kFlow, &kPlan, &kCheck, &kRollout, &kCancel, &kExport, &kRender})
    peer.listen(*ep);
  const auto cases = corpus();
  ASSERT_GE(cases.size(), 20u);
  uint64_t seq = 1;
  for (const auto& hc : cases) {
    SCOPED_TRACE(hc.name);
    const RawEndpoint* ep = hc.send(peer, seq);
    const RawReply r = peer.await(*ep, seq, 30s);
    ASSERT_TRUE(r.received) << hc.name << ": no reply within 30 s\n" << server->output();
    EXPECT_EQ(r.status, 1) << hc.name << ": " << r.error;
    EXPECT_NE(r.error.find(hc.expected), std::string::npos)
        << hc.name << ": reason '" << r.error << "' lacks '" << hc.expected << "'";
    EXPECT_EQ(r.session, kSession);
    ++seq;
  }
  // Still serving, map untouched, nothing escaped a worker.
  const client::ServerStatus after = c.status();
  EXPECT_EQ(after.frames_fused, before.frames_fused);
  ASSERT_EQ(after.layers.size(), before.layers.size());
  for (size_t i = 0; i < after.layers.size(); ++i) EXPECT_EQ(after.layers[i].voxels, before.layers[i].voxels);
  EXPECT_EQ(after.worker_failures, 0u);
  EXPECT_GE(after.requests_refused, before.requests_refused + cases.size());
  const auto answers = c.occupancy({Eigen::Vector3d(1, 1, 0)}, {});
  EXPECT_EQ(answers.size(), 1u);
  // Memory: the refused requests (several MB each on the wire) leave nothing behind.
  const long rss_after = rssKb(server->pid());
  EXPECT_LT(rss_after, rss_before + 200 * 1024)
      << "RSS grew from " << rss_before << " kB to " << rss_after << " kB";
  std::error_code ec;
  std::filesystem::remove_all(export_dir, ec);
  EXPECT_FALSE(std::filesystem::exists(export_dir + "/../../tmp/escape"));
}

// A client id is part of a partition name: ids the server cannot answer in (too long, wildcards,
// path pieces) are dropped and counted, never crash the server (a 100 kB id used to SIGSEGV
// inside dds_create_writer), and the client library refuses them in its constructor.
TEST(HostileRequests, BadClientIdsAreDroppedAndCountedAndTheServerSurvives) {
  const std::string export_dir = ::testing::TempDir() + "occ4d-hostile-ids-" + std::to_string(::getpid());
  auto server = startServer(kDomainClientIds, export_dir);
  client::Client c(options(kDomainClientIds));
  const uint64_t before = c.status().bad_client_ids;
  const std::vector<std::string> bad = {
      std::string(100000, 'x'), "*", "occ4d?", "a[bc]", "../../etc", "x/y", "", ".hidden",
      std::string("tab\there")};
  // A snooper on the wildcard partition: a server that published into partition "*" would reach it.
  RawPeer snooper(kDomainClientIds, "occ4d.client.*");
  snooper.listen(kStatus);
  uint64_t seq = 1;
  std::vector<std::unique_ptr<RawPeer>> peers;  // alive until the server has counted every request
  for (const auto& id : bad) {
    peers.push_back(std::make_unique<RawPeer>(kDomainClientIds, "occ4d.client.hostile"));
    occ4d_msgs_StatusRequest r{};
    setHeader(r.header, id, 1, seq++);
    ASSERT_TRUE(peers.back()->send(kStatus, &r));
  }
  for (auto deadline = std::chrono::steady_clock::now() + 30s;
       c.status().bad_client_ids < before + bad.size();) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline)
        << "server counted " << c.status().bad_client_ids - before << " of " << bad.size() << " bad ids\n"
        << server->output();
    std::this_thread::sleep_for(50ms);
  }
  EXPECT_EQ(c.status().bad_client_ids, before + bad.size());
  std::this_thread::sleep_for(500ms);
  // (The snooper also reads the honest client's live status replies: without DDS Security any
  // peer may; those carry its random session, the bad ids' requests session 1.)
  for (const auto& r : snooper.takeAll(kStatus))
    if (r.session == 1) ADD_FAILURE() << "a reply to a bad client id was published: seq " << r.seq;
  EXPECT_EQ(c.occupancy({Eigen::Vector3d(1, 1, 0)}, {}).size(), 1u) << "server stopped serving";

  for (const auto& id : {std::string(100000, 'x'), std::string("*"), std::string("../up")}) {
    client::Options o = options(kDomainClientIds);
    o.client_id = id;
    try {
      client::Client bad_client(o);
      ADD_FAILURE() << "client library accepted client id '" << id.substr(0, 20) << "'";
    } catch (const client::Error& e) {
      EXPECT_EQ(e.kind(), client::Error::Kind::kBadRequest);
      EXPECT_NE(std::string(e.what()).find("client id"), std::string::npos) << e.what();
    }
  }
  std::error_code ec;
  std::filesystem::remove_all(export_dir, ec);
}
