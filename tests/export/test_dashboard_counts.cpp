// /metrics occ4d_layer_occupied_voxels and /stats.json of a running occ4d-server count occupied
// voxels (what the layer's PCD holds), for past layers too (issue 14, defect 4: layers older
// than the newest reported their stored voxels, which include voxels a later forecast freed).

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "process.hpp"
// After Eigen: <resolv.h> (pulled in by httplib) defines a macro `_res` that Eigen uses as a name.
#include <httplib.h>

#include "../dashboard/prometheus_check.hpp"
#include "../integration/test_domains.hpp"

namespace occ4d {
namespace {
using namespace std::chrono_literals;
constexpr int kDomainDashboardCounts = occ4d::testing::domains::kDashboardCounts;

int freePort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    close(s);
    return -1;
  }
  socklen_t len = sizeof(a);
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  close(s);
  return ntohs(a.sin_port);
}

ForecastFrame frame(double stamp, uint32_t steps, bool with_car, const std::string& source = "counts") {
  ForecastFrame f;
  f.source_id = source;
  f.sequence = uint64_t(stamp * 2);
  f.stamp = stamp;
  f.grid.origin = {-4.f, -4.f, -2.f};
  f.grid.voxel_size = {0.2f, 0.2f, 0.2f};
  f.grid.dims = {40, 40, 20};
  for (uint32_t j = 0; j < steps; ++j) {
    ForecastStep s;
    s.j = j;
    if (with_car)
      for (int x = 0; x < 5; ++x)
        for (int y = 0; y < 4; ++y) {
          VoxelReport v;
          v.index = f.grid.linearIndex({20 + x, 20 + y, 10});
          v.cls = 4;
          v.probability = 0.9f;
          s.occupancy.voxels.push_back(v);
        }
    f.steps.push_back(s);
  }
  return f;
}

long metricOf(const std::string& metrics, int64_t key) {
  std::smatch m;
  const std::regex re("occ4d_layer_occupied_voxels\\{offset=\"[-+][0-9]+\",key=\"" + std::to_string(key) +
                      "\"\\} ([0-9]+)");
  return std::regex_search(metrics, m, re) ? std::stol(m[1]) : -1;
}

TEST(DashboardCounts, PastLayersCountOccupiedNotStoredVoxels) {
  const int port = freePort();
  ASSERT_GT(port, 0);
  testing::ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainDashboardCounts),
                                "--log-level", "info", "--set", "forecaster=none", "--set",
                                "dashboard.enabled=true", "--set", "dashboard.port=" + std::to_string(port)});
  ASSERT_TRUE(server.waitForOutput("dashboard on", 60s)) << server.output();
  client::Options o;
  o.domain_id = kDomainDashboardCounts;
  o.timeout = 20s;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(20s));
  // t = 0: the car (20 voxels) in layers 0, 1, 2. t = 0.5: layers 1 and 2 forecast empty, which
  // pulls the car's stored voxels of layer 1 below 0.5 (they stay stored). t = 1.0: layer 2 is
  // now the newest, so layer 1 is a past layer with 20 stored voxels and none occupied.
  pub.publish(frame(0.0, 3, true));
  pub.publish(frame(0.5, 2, false));
  pub.publish(frame(1.0, 1, true));
  client::Client c(o);
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while (c.status().frames_fused < 3) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << server.output();
    std::this_thread::sleep_for(50ms);
  }
  const auto st = c.status();
  uint64_t stored1 = 0;
  for (const auto& l : st.layers)
    if (l.key == 1) stored1 = l.voxels;
  ASSERT_EQ(stored1, 20u) << "the scenario needs stored but freed voxels in layer 1";
  const auto p = c.occupancy({{0.1, 0.1, 0.1}}, {0.5, false, false});  // a car voxel, layer 1
  ASSERT_NE(p[0].state, client::State::kOccupied);

  httplib::Client http("127.0.0.1", port);
  std::string metrics, stats;
  // The dashboard refreshes twice a second: wait until it shows the state after frame 3.
  while (std::chrono::steady_clock::now() < deadline) {
    auto m = http.Get("/metrics");
    auto s = http.Get("/stats.json");
    if (m && m->status == 200 && s && s->status == 200) {
      metrics = m->body;
      stats = s->body;
      if (metrics.find("occ4d_frames_fused_total 3\n") != std::string::npos && metricOf(metrics, 1) == 0)
        break;
    }
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(metricOf(metrics, 0), 20) << metrics;
  EXPECT_EQ(metricOf(metrics, 1), 0) << metrics;
  EXPECT_EQ(metricOf(metrics, 2), 20) << metrics;
  EXPECT_NE(stats.find("{\"key\":1,\"occupied_voxels\":0,"), std::string::npos) << stats;
}

/// A server with its dashboard on a free port, and that port.
struct DashboardServer {
  int port = freePort();
  std::unique_ptr<testing::ChildProcess> process;
  explicit DashboardServer(int domain) {
    process = std::make_unique<testing::ChildProcess>(
        std::vector<std::string>{OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level", "info",
                                 "--set", "forecaster=none", "--set", "dashboard.enabled=true", "--set",
                                 "dashboard.port=" + std::to_string(port)});
  }
};

client::Options clientOptions(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 60s;
  return o;
}

/// Fetches /metrics until `ready(parsed)` holds (the dashboard refreshes twice a second) or the
/// deadline passes; returns the last parse.
template <typename Ready>
testing::PromParse scrapeUntil(httplib::Client& http, Ready ready, std::chrono::seconds within,
                               std::string* body) {
  const auto deadline = std::chrono::steady_clock::now() + within;
  testing::PromParse p;
  while (std::chrono::steady_clock::now() < deadline) {
    if (auto m = http.Get("/metrics"); m && m->status == 200) {
      *body = m->body;
      p = testing::parsePrometheus(m->body);
      if (p.error.empty() && ready(p)) break;
    }
    std::this_thread::sleep_for(100ms);
  }
  return p;
}

/// What prometheus_client (the Prometheus project's Python parser) reads from `body`: its JSON
/// (prometheus_client_check.py), or a JSON string with its error.
nlohmann::json prometheusClientRead(const std::string& body) {
  const std::string file = ::testing::TempDir() + "occ4d_metrics_" + std::to_string(::getpid()) + ".txt";
  {
    std::ofstream out(file);
    out << body;
  }
  const std::string cmd =
      std::string("'") + OCC4D_PYTHON + "' '" + OCC4D_PROMETHEUS_CLIENT_CHECK + "' '" + file + "' 2>&1";
  std::string output;
  std::unique_ptr<FILE, int (*)(FILE*)> p(popen(cmd.c_str(), "r"), pclose);
  if (!p) return "cannot run " + cmd;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p.get())) output.append(buf, n);
  const int rc = pclose(p.release());
  std::filesystem::remove(file);
  if (rc != 0) return "exit " + std::to_string(rc) + ": " + output;
  return nlohmann::json::parse(output, nullptr, false);
}

double sample(const testing::PromParse& p, const std::string& key) {
  const auto it = p.samples.find(key);
  return it == p.samples.end() ? -1.0 : it->second;
}

// issue 28: a running server's /metrics carries fusion latency, planning latency by request,
// refused requests by reason, the age of its data, queries as a counter and layers by offset.
TEST(ServerMetrics, LatenciesRefusalsDataAgeAndOffsetsOfARunningServer) {
  constexpr int kDomain = occ4d::testing::domains::kServerMetrics;
  const auto launched = std::chrono::steady_clock::now();
  DashboardServer server(kDomain);
  ASSERT_GT(server.port, 0);
  ASSERT_TRUE(server.process->waitForOutput("dashboard on", 120s)) << server.process->output();
  client::Client c(clientOptions(kDomain));
  // Before any frame: plan and check are refused as not ready; rollout, which needs the server's
  // own forecaster (none here), as a bad request.
  auto refusedAs = [](client::Error::Kind kind, auto&& call) {
    try {
      call();
      ADD_FAILURE() << "answered on an empty map";
    } catch (const client::Error& e) {
      EXPECT_EQ(e.kind(), kind) << e.what();
    }
  };
  refusedAs(client::Error::Kind::kNotReady, [&] { c.plan({}); });
  refusedAs(client::Error::Kind::kNotReady, [&] {
    c.check({{client::PlanWaypoint{0.5, 1.0, 0.0, 0.0, 2.0, false, 0.0}}});
  });
  refusedAs(client::Error::Kind::kBadRequest, [&] { c.rollout({}, client::PlanCommand::kForward, 1); });

  client::FramePublisher pub(clientOptions(kDomain));
  ASSERT_TRUE(pub.waitForServer(60s));
  for (int i = 0; i < 3; ++i) {
    pub.publish(frame(0.5 * i, 3, true, "metrics"));
    const auto v = pub.verdict("metrics", uint64_t(i), 60s);
    ASSERT_TRUE(v && v->accepted) << (v ? v->reason + ": " + v->message : "no verdict");
  }
  c.plan({});  // now answered
  c.occupancy({{0.1, 0.1, 0.1}}, {0.0, false, false});

  httplib::Client http("127.0.0.1", server.port);
  std::string body;
  const auto p = scrapeUntil(
      http,
      [](const testing::PromParse& q) {
        return sample(q, "occ4d_fusion_latency_seconds_count") == 3 &&
               sample(q, "occ4d_plan_latency_seconds_count{request=\"plan\"}") == 2 &&
               sample(q, "occ4d_queries_total") >= 1;
      },
      120s, &body);
  ASSERT_TRUE(p.error.empty()) << p.error << "\n" << body;
  EXPECT_EQ(sample(p, "occ4d_fusion_latency_seconds_count"), 3) << body;
  EXPECT_GT(sample(p, "occ4d_fusion_latency_seconds_sum"), 0) << body;
  EXPECT_GT(sample(p, "occ4d_fusion_latency_seconds{quantile=\"0.5\"}"), 0) << body;
  EXPECT_EQ(sample(p, "occ4d_plan_latency_seconds_count{request=\"plan\"}"), 2) << body;
  EXPECT_EQ(sample(p, "occ4d_plan_latency_seconds_count{request=\"check\"}"), 1) << body;
  EXPECT_EQ(sample(p, "occ4d_plan_latency_seconds_count{request=\"rollout\"}"), 1) << body;
  EXPECT_GT(sample(p, "occ4d_plan_latency_seconds_sum{request=\"plan\"}"), 0) << body;
  EXPECT_EQ(sample(p, "occ4d_refused_requests_total{reason=\"not_ready\"}"), 2) << body;
  EXPECT_EQ(sample(p, "occ4d_refused_requests_total{reason=\"bad_request\"}"), 1) << body;
  EXPECT_EQ(sample(p, "occ4d_refused_requests_total{reason=\"bad_client_id\"}"), 0) << body;
  EXPECT_EQ(sample(p, "occ4d_refused_requests_total{reason=\"server_error\"}"), 0) << body;
  EXPECT_EQ(p.types.at("occ4d_queries_total"), "counter");
  EXPECT_GE(sample(p, "occ4d_queries_total"), 1) << body;
  // Data age: present once a frame is fused, and measured at each scrape (it grows).
  const double age = sample(p, "occ4d_data_age_seconds");
  ASSERT_GE(age, 0) << body;
  // No older than the server (the same monotonic clock on one host).
  EXPECT_LE(age, std::chrono::duration<double>(std::chrono::steady_clock::now() - launched).count()) << body;
  const auto older = scrapeUntil(
      http, [age](const testing::PromParse& q) { return sample(q, "occ4d_data_age_seconds") > age; }, 60s,
      &body);
  EXPECT_GT(sample(older, "occ4d_data_age_seconds"), age) << body;
  // The same text as prometheus_client reads it (labels sorted by name there).
  const nlohmann::json py = prometheusClientRead(body);
  ASSERT_TRUE(py.is_object()) << py.dump() << "\n" << body;
  EXPECT_EQ(py["types"]["occ4d_fusion_latency_seconds"], "summary") << py.dump();
  EXPECT_EQ(py["types"]["occ4d_plan_latency_seconds"], "summary") << py.dump();
  EXPECT_EQ(py["types"]["occ4d_refused_requests"], "counter") << py.dump();  // it drops _total
  EXPECT_EQ(py["types"]["occ4d_queries"], "counter") << py.dump();
  EXPECT_EQ(py["types"]["occ4d_data_age_seconds"], "gauge") << py.dump();
  EXPECT_EQ(py["samples"]["occ4d_fusion_latency_seconds_count"], 3) << py.dump();
  EXPECT_GE(py["samples"]["occ4d_plan_latency_seconds_count{request=\"plan\"}"].get<double>(), 2)
      << py.dump();
  EXPECT_EQ(py["samples"]["occ4d_refused_requests_total{reason=\"bad_request\"}"], 1) << py.dump();
  EXPECT_TRUE(py["samples"].contains("occ4d_layer_occupied_voxels{key=\"2\",offset=\"+0\"}")) << py.dump();
  EXPECT_TRUE(py["samples"].contains("occ4d_data_age_seconds")) << py.dump();
  EXPECT_EQ(py["samples"].size(), older.samples.size()) << py.dump() << "\n" << body;

  // Layers by offset from the present (t = 1.0: key 2 at the default 0.5 s layers), key beside it.
  EXPECT_EQ(sample(p, "occ4d_layer_occupied_voxels{offset=\"+0\",key=\"2\"}"), 20) << body;
  EXPECT_EQ(sample(p, "occ4d_layer_occupied_voxels{offset=\"+2\",key=\"4\"}"), 20) << body;
  EXPECT_EQ(sample(p, "occ4d_layer_occupied_voxels{offset=\"-2\",key=\"0\"}"), 20) << body;
}

// issue 28: the dashboard said 11 layers and drew 7 (no past layers). Every layer /stats.json
// counts has an image, past ones included, and each is served.
TEST(DashboardCounts, DrawsEveryLayerItCounts) {
  constexpr int kDomain = occ4d::testing::domains::kDashboardAllLayers;
  DashboardServer server(kDomain);
  ASSERT_GT(server.port, 0);
  ASSERT_TRUE(server.process->waitForOutput("dashboard on", 120s)) << server.process->output();
  client::FramePublisher pub(clientOptions(kDomain));
  ASSERT_TRUE(pub.waitForServer(60s));
  for (int i = 0; i < 4; ++i) {
    pub.publish(frame(0.5 * i, 3, true, "drawn"));
    const auto v = pub.verdict("drawn", uint64_t(i), 60s);
    ASSERT_TRUE(v && v->accepted) << (v ? v->reason + ": " + v->message : "no verdict");
  }
  httplib::Client http("127.0.0.1", server.port);
  nlohmann::json j;
  std::set<int64_t> counted, drawn;
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (auto s = http.Get("/stats.json"); s && s->status == 200) {
      j = nlohmann::json::parse(s->body);
      counted.clear();
      drawn.clear();
      for (const auto& l : j["layers"]) counted.insert(l["key"].get<int64_t>());
      for (const auto& i : j["images"]) drawn.insert(i["key"].get<int64_t>());
      if (j["frames_fused_total"] == 4 && counted == drawn) break;
    }
    std::this_thread::sleep_for(100ms);
  }
  // Frames at t = 0 .. 1.5 with 3 steps each: layers 0..5, the present is 3, so 0..2 are past.
  EXPECT_EQ(counted, (std::set<int64_t>{0, 1, 2, 3, 4, 5})) << j.dump();
  EXPECT_EQ(drawn, counted) << j.dump();
  for (const auto& l : j["layers"])
    EXPECT_EQ(l["offset"].get<int64_t>(), l["key"].get<int64_t>() - 3) << j.dump();
  for (const int64_t key : drawn) {
    auto img = http.Get("/layer/" + std::to_string(key) + ".png");
    ASSERT_TRUE(img);
    EXPECT_EQ(img->status, 200) << "layer " << key;
    EXPECT_EQ(img->body.substr(1, 3), "PNG") << "layer " << key;
  }
}

}  // namespace
}  // namespace occ4d
