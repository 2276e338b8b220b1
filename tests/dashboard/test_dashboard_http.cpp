// The dashboard over real HTTP (cpp-httplib client): page, stats, images, Prometheus /metrics.

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

#include "occ4d/dashboard/dashboard.hpp"
#include "prometheus_check.hpp"

namespace occ4d::dashboard {
namespace {

DashboardOptions testOptions() {
  DashboardOptions o;
  o.enabled = true;
  o.port = 0;  // the OS picks: tests run in parallel
  o.title = "occ4d <test>";
  return o;
}

DashboardStats someStats() {
  DashboardStats s;
  s.frames_fused_total = 42;
  s.rejected_frames_total = {{"bad_grid", 3}, {"stale", 1}, {"odd \"reason\"\\x", 2}};
  s.queries_total = 1000;
  s.queries_per_second = 250.5;
  s.query_latency_p50_s = 0.0012;
  s.query_latency_p99_s = 0.0081;
  s.query_latency_sum_s = 1.9;
  s.cancelled_queued_total = 4;
  s.cancelled_running_total = 1;
  // Absolute keys 199..203 with the present at 200: /metrics labels them by offset -1, +0, +3.
  s.layers = {{199, 99.5, 10, -1}, {200, 100.0, 1200, 0}, {203, 101.5, 900, 3}};
  s.uptime_s = 12;
  s.fusion_latency = {0.004, 0.02, 0.5, 60};
  s.plan_latency["plan"] = {0.03, 0.2, 4.5, 100};
  s.plan_latency["check"] = {0.01, 0.05, 0.25, 20};
  s.plan_latency["rollout"] = {0.5, 1.5, 6.0, 8};
  s.refused_requests_total = {
      {"bad_request", 7}, {"not_ready", 3}, {"server_error", 0}, {"bad_client_id", 2}};
  s.failover_heartbeats_ignored_total = {{"not_member", 250}, {"wrong_priority", 0}};
  return s;
}

std::vector<unsigned char> fakePng(unsigned char tag) {
  // Content does not matter to the server; PNG signature + a tag byte to tell versions apart.
  return {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', tag, tag, tag};
}

TEST(DashboardHttp, ServesPageStatsImagesAndMetrics) {
  Dashboard d(testOptions());
  std::string err;
  err = d.start().message;
  ASSERT_TRUE(err.empty()) << err;
  ASSERT_GT(d.port(), 0);
  d.setStats(someStats());
  httplib::Client cli("127.0.0.1", d.port());

  auto page = cli.Get("/");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->get_header_value("Content-Type").find("text/html"), std::string::npos);
  EXPECT_NE(page->body.find("occ4d &lt;test&gt;"), std::string::npos);  // title escaped
  EXPECT_NE(page->body.find("/stats.json"), std::string::npos);

  auto metrics = cli.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_EQ(metrics->status, 200);
  EXPECT_NE(metrics->get_header_value("Content-Type").find("text/plain; version=0.0.4"), std::string::npos);
  const auto prom = testing::parsePrometheus(metrics->body);
  ASSERT_TRUE(prom.error.empty()) << prom.error << "\n" << metrics->body;
  EXPECT_EQ(prom.types.at("occ4d_frames_fused_total"), "counter");
  EXPECT_EQ(prom.types.at("occ4d_rejected_frames_total"), "counter");
  EXPECT_EQ(prom.types.at("occ4d_query_latency_seconds"), "summary");
  EXPECT_EQ(prom.samples.at("occ4d_frames_fused_total"), 42);
  EXPECT_EQ(prom.samples.at("occ4d_rejected_frames_total{reason=\"bad_grid\"}"), 3);
  EXPECT_EQ(prom.samples.at("occ4d_rejected_frames_total{reason=\"odd \"reason\"\\x\"}"), 2);
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_query_latency_seconds{quantile=\"0.99\"}"), 0.0081);
  EXPECT_EQ(prom.samples.at("occ4d_query_latency_seconds_count"), 1000);
  // Queries are a counter (Prometheus takes the rate): the server's own rate gauge is gone.
  EXPECT_EQ(prom.types.at("occ4d_queries_total"), "counter");
  EXPECT_EQ(prom.samples.at("occ4d_queries_total"), 1000);
  EXPECT_EQ(prom.types.count("occ4d_queries_per_second"), 0u);
  EXPECT_EQ(prom.types.at("occ4d_cancelled_requests_total"), "counter");
  EXPECT_EQ(prom.samples.at("occ4d_cancelled_requests_total{when=\"queued\"}"), 4);
  EXPECT_EQ(prom.samples.at("occ4d_cancelled_requests_total{when=\"running\"}"), 1);
  EXPECT_EQ(prom.samples.at("occ4d_layers"), 3);
  EXPECT_EQ(prom.samples.at("occ4d_layer_occupied_voxels{offset=\"-1\",key=\"199\"}"), 10);
  EXPECT_EQ(prom.samples.at("occ4d_layer_occupied_voxels{offset=\"+0\",key=\"200\"}"), 1200);
  EXPECT_EQ(prom.samples.at("occ4d_layer_occupied_voxels{offset=\"+3\",key=\"203\"}"), 900);

  auto missing = cli.Get("/layer/3.png");
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  d.setLayerImage(3, 101.5, fakePng(1));
  auto img = cli.Get("/layer/3.png?v=1");
  ASSERT_TRUE(img);
  EXPECT_EQ(img->status, 200);
  EXPECT_EQ(img->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(img->body, std::string(reinterpret_cast<const char*>(fakePng(1).data()), fakePng(1).size()));

  auto stats = cli.Get("/stats.json");
  ASSERT_TRUE(stats);
  const auto j = nlohmann::json::parse(stats->body);
  EXPECT_EQ(j["frames_fused_total"], 42);
  EXPECT_EQ(j["rejected_frames_total"]["stale"], 1);
  EXPECT_DOUBLE_EQ(j["query_latency_p50_ms"].get<double>(), 1.2);
  ASSERT_EQ(j["images"].size(), 1u);
  EXPECT_EQ(j["images"][0]["key"], 3);
  const uint64_t v1 = j["images"][0]["version"];

  d.setLayerImage(3, 101.5, fakePng(2));  // a new frame arrives: new version, new bytes
  const auto j2 = nlohmann::json::parse(cli.Get("/stats.json")->body);
  EXPECT_GT(j2["images"][0]["version"].get<uint64_t>(), v1);
  EXPECT_EQ(cli.Get("/layer/3.png")->body[8], char(2));
  const auto prom2 = testing::parsePrometheus(cli.Get("/metrics")->body);
  EXPECT_EQ(prom2.samples.at("occ4d_dashboard_image_updates_total"), 2);

  d.removeLayer(3);
  EXPECT_EQ(cli.Get("/layer/3.png")->status, 404);
  EXPECT_EQ(cli.Get("/nope")->status, 404);
  EXPECT_EQ(cli.Get("/layer/abc.png")->status, 404);
  d.stop();
  EXPECT_FALSE(d.running());
  EXPECT_FALSE(cli.Get("/"));  // nothing listens any more
}

// issue 28: fusion and plan latency, refusals by reason, data age, offsets as layer labels.
TEST(DashboardMetrics, LatenciesRefusalsDataAgeAndLayerOffsets) {
  DashboardStats s = someStats();
  const auto now = std::chrono::steady_clock::now();
  s.newest_fused_at = now - std::chrono::milliseconds(2500);
  const std::string text = prometheusText(s, 0, now);
  const auto prom = testing::parsePrometheus(text);
  ASSERT_TRUE(prom.error.empty()) << prom.error << "\n" << text;

  EXPECT_EQ(prom.types.at("occ4d_fusion_latency_seconds"), "summary");
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_fusion_latency_seconds{quantile=\"0.5\"}"), 0.004);
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_fusion_latency_seconds{quantile=\"0.99\"}"), 0.02);
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_fusion_latency_seconds_sum"), 0.5);
  EXPECT_EQ(prom.samples.at("occ4d_fusion_latency_seconds_count"), 60);

  EXPECT_EQ(prom.types.at("occ4d_plan_latency_seconds"), "summary");
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_plan_latency_seconds{request=\"plan\",quantile=\"0.99\"}"), 0.2);
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_plan_latency_seconds_sum{request=\"plan\"}"), 4.5);
  EXPECT_EQ(prom.samples.at("occ4d_plan_latency_seconds_count{request=\"plan\"}"), 100);
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_plan_latency_seconds{request=\"check\",quantile=\"0.5\"}"), 0.01);
  EXPECT_EQ(prom.samples.at("occ4d_plan_latency_seconds_count{request=\"check\"}"), 20);
  EXPECT_DOUBLE_EQ(prom.samples.at("occ4d_plan_latency_seconds_sum{request=\"rollout\"}"), 6.0);
  EXPECT_EQ(prom.samples.at("occ4d_plan_latency_seconds_count{request=\"rollout\"}"), 8);

  EXPECT_EQ(prom.types.at("occ4d_refused_requests_total"), "counter");
  EXPECT_EQ(prom.samples.at("occ4d_refused_requests_total{reason=\"bad_request\"}"), 7);
  EXPECT_EQ(prom.samples.at("occ4d_refused_requests_total{reason=\"not_ready\"}"), 3);
  EXPECT_EQ(prom.samples.at("occ4d_refused_requests_total{reason=\"server_error\"}"), 0);
  EXPECT_EQ(prom.samples.at("occ4d_refused_requests_total{reason=\"bad_client_id\"}"), 2);

  EXPECT_EQ(prom.types.at("occ4d_failover_heartbeats_ignored_total"), "counter");
  EXPECT_EQ(prom.samples.at("occ4d_failover_heartbeats_ignored_total{reason=\"not_member\"}"), 250);
  EXPECT_EQ(prom.samples.at("occ4d_failover_heartbeats_ignored_total{reason=\"wrong_priority\"}"), 0);

  EXPECT_EQ(prom.types.at("occ4d_data_age_seconds"), "gauge");
  EXPECT_NEAR(prom.samples.at("occ4d_data_age_seconds"), 2.5, 1e-6);
  // Measured at the scrape, not when the snapshot was taken.
  const auto later = testing::parsePrometheus(prometheusText(s, 0, now + std::chrono::seconds(10)));
  EXPECT_NEAR(later.samples.at("occ4d_data_age_seconds"), 12.5, 1e-6);
  // Before the first frame there is no age to give: the family is declared, without a sample.
  s.newest_fused_at.reset();
  const auto none = testing::parsePrometheus(prometheusText(s, 0, now));
  ASSERT_TRUE(none.error.empty()) << none.error;
  EXPECT_EQ(none.types.at("occ4d_data_age_seconds"), "gauge");
  EXPECT_EQ(none.samples.count("occ4d_data_age_seconds"), 0u);
}

// The series of "three layers ahead" keeps its name while time advances; only its key label moves.
TEST(DashboardMetrics, LayerSeriesKeepTheirOffsetAsThePresentAdvances) {
  DashboardStats s;
  s.layers = {{10, 5.0, 1, 0}, {13, 6.5, 2, 3}};
  const auto before = testing::parsePrometheus(prometheusText(s, 0));
  s.layers = {{11, 5.5, 4, 0}, {14, 7.0, 5, 3}};
  const auto after = testing::parsePrometheus(prometheusText(s, 0));
  ASSERT_TRUE(before.error.empty() && after.error.empty()) << before.error << after.error;
  EXPECT_EQ(before.samples.at("occ4d_layer_occupied_voxels{offset=\"+3\",key=\"13\"}"), 2);
  EXPECT_EQ(after.samples.at("occ4d_layer_occupied_voxels{offset=\"+3\",key=\"14\"}"), 5);
  EXPECT_EQ(after.samples.at("occ4d_layer_occupied_voxels{offset=\"+0\",key=\"11\"}"), 4);
}

TEST(DashboardHttp, OffByDefaultAndLoopbackByDefault) {
  DashboardOptions defaults;
  EXPECT_FALSE(defaults.enabled);
  EXPECT_EQ(defaults.bind, "127.0.0.1");
  EXPECT_TRUE(isLoopbackAddress(defaults.bind));
  EXPECT_FALSE(isLoopbackAddress("0.0.0.0"));
  Dashboard d(defaults);
  std::string err;
  err = d.start().message;
  EXPECT_TRUE(err.empty());
  EXPECT_FALSE(d.running());
  EXPECT_EQ(d.port(), -1);
}

TEST(DashboardHttp, BadOptionsAndBusyPortsAreErrors) {
  std::string err;
  DashboardOptions o = testOptions();
  o.port = 70000;
  err = Dashboard(o).start().message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("port"), std::string::npos) << err;
  o = testOptions();
  o.refresh_ms = 1;
  err = Dashboard(o).start().message;
  EXPECT_FALSE(err.empty());
  Dashboard first(testOptions());
  err = first.start().message;
  ASSERT_TRUE(err.empty()) << err;
  o = testOptions();
  o.port = first.port();
  Dashboard second(o);
  err = second.start().message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("cannot bind"), std::string::npos) << err;
  o = testOptions();
  o.bind = "192.0.2.1";  // TEST-NET-1: not an address of this host
  err = Dashboard(o).start().message;
  EXPECT_FALSE(err.empty());
}

TEST(DashboardHttp, UpdatesWhileServingAreSafe) {
  Dashboard d(testOptions());
  std::string err;
  err = d.start().message;
  ASSERT_TRUE(err.empty()) << err;
  std::atomic<bool> stop{false};
  std::thread ingest([&] {
    for (unsigned char k = 0; !stop; ++k) {
      DashboardStats s = someStats();
      s.frames_fused_total = k;
      d.setStats(s);
      d.setLayerImage(k % 4, k, fakePng(k));
      if (k % 7 == 0) d.removeLayer((k + 1) % 4);
    }
  });
  httplib::Client cli("127.0.0.1", d.port());
  for (int i = 0; i < 100; ++i) {
    auto r = cli.Get(i % 3 == 0 ? "/metrics" : i % 3 == 1 ? "/stats.json" : "/layer/1.png");
    ASSERT_TRUE(r);
    if (i % 3 == 0) {
      const auto p = testing::parsePrometheus(r->body);
      ASSERT_TRUE(p.error.empty()) << p.error;
    }
    if (i % 3 == 1) {
      ASSERT_TRUE(nlohmann::json::accept(r->body)) << r->body;
    }
    if (i % 3 == 2) {
      ASSERT_TRUE(r->status == 200 || r->status == 404);
    }
  }
  stop = true;
  ingest.join();
}

// Half-open connections (connected, nothing sent) and slow ones (a request line, then silence)
// hold a server thread each until a read times out. With httplib's defaults (8 threads, 5 s) 40
// of them made /metrics unreachable; now others are still answered while they hang on.
TEST(DashboardHttp, SlowAndHalfOpenConnectionsDoNotStarveOthers) {
  Dashboard d(testOptions());
  std::string err;
  err = d.start().message;
  ASSERT_TRUE(err.empty()) << err;
  d.setStats(someStats());
  std::vector<int> hogs;
  for (int i = 0; i < 80; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(d.port()));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    if (i % 4 == 0) {
      const char partial[] = "GET /metrics HTTP/1.1\r\nHost: x\r\n";  // never finished
      ASSERT_GT(::send(fd, partial, sizeof partial - 1, 0), 0);
    }
    hogs.push_back(fd);
  }
  httplib::Client cli("127.0.0.1", d.port());
  cli.set_connection_timeout(20, 0);
  cli.set_read_timeout(20, 0);
  for (int k = 0; k < 5; ++k) {
    auto metrics = cli.Get("/metrics");
    ASSERT_TRUE(metrics) << "request " << k << " not answered while 80 idle connections are open";
    EXPECT_EQ(metrics->status, 200);
  }
  for (int fd : hogs) ::close(fd);
}

TEST(PrometheusCheck, RejectsMalformedText) {
  // The checker must be able to fail, or the /metrics tests prove nothing.
  EXPECT_TRUE(testing::parsePrometheus("# TYPE a counter\na 1\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("# TYPE a counter\na -1\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("a 1\n# TYPE a counter\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("1a 1\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("a{b=c} 1\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("a{b=\"c} 1\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("a one\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("a 1").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("# TYPE s summary\ns 1\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("# TYPE a gauge\n# TYPE a gauge\n").error.empty());
  EXPECT_FALSE(testing::parsePrometheus("a 1\na 2\n").error.empty());
  EXPECT_TRUE(testing::parsePrometheus("a{b=\"x\\\"y\"} +Inf 1700000000000\n").error.empty());
}

}  // namespace
}  // namespace occ4d::dashboard
