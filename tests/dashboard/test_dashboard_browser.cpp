// The dashboard in a real browser: headless Chromium loads the page, sees the layer image change
// as frames arrive, renders what the server holds, and reads /metrics as Prometheus text.
// A machine without Chromium fails this test (it does not skip): run tools/setup-debian.sh.
//
// With OCC4D_DASHBOARD_SCREENSHOT=<path> the DocsScreenshot case also writes its screenshot there
// (that is how docs/dashboard.png is made).

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <thread>

#include "../export/synthetic_layer.hpp"
#include "occ4d/dashboard/dashboard.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/render/render.hpp"
#include "prometheus_check.hpp"

#ifndef OCC4D_CHROMIUM
#error "CMake passes the path of chromium"
#endif

namespace occ4d::dashboard {
namespace {
namespace fs = std::filesystem;
using namespace std::chrono_literals;

// Installed after cmake ran? Look on PATH as well, so the fix is just tools/setup-debian.sh.
std::string findOnPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::string dirs = path ? path : "/usr/bin:/bin";
  for (size_t start = 0; start <= dirs.size();) {
    const size_t end = std::min(dirs.find(':', start), dirs.size());
    const fs::path candidate = fs::path(dirs.substr(start, end - start)) / name;
    if (!candidate.parent_path().empty() && ::access(candidate.c_str(), X_OK) == 0) return candidate.string();
    start = end + 1;
  }
  return "";
}

class Browser : public ::testing::Test {
 protected:
  void SetUp() override {
    chromium_ = OCC4D_CHROMIUM;
    if (chromium_.find("NOTFOUND") != std::string::npos || !fs::exists(chromium_))
      chromium_ = findOnPath("chromium");
    if (chromium_.empty())
      FAIL() << "chromium not found (not at configure time, not on PATH now): run tools/setup-debian.sh";
    dir_ = fs::temp_directory_path() / ("occ4d_test_browser_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    DashboardOptions o;
    o.enabled = true;
    o.port = 0;
    o.refresh_ms = 200;
    o.title = "occ4d";
    dashboard_ = std::make_unique<Dashboard>(o);
    std::string err;
    err = dashboard_->start().message;
    ASSERT_TRUE(err.empty()) << err;
    url_ = "http://127.0.0.1:" + std::to_string(dashboard_->port());
  }
  void TearDown() override {
    if (dashboard_) dashboard_->stop();
    fs::remove_all(dir_);
  }

  // One Chromium run with the flags a root, sandbox-less CI box needs, a fresh profile each time,
  // and `timeout` so a wedged browser fails the test instead of hanging it. Returns stdout.
  std::string chromium(const std::string& args, int* rc) {
    const fs::path profile = dir_ / ("profile" + std::to_string(runs_++));
    fs::create_directories(profile);
    const std::string cmd = "timeout 120 '" + chromium_ +
                            "' --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
                            "--disable-background-networking --disable-component-update --disable-sync "
                            "--disable-dev-shm-usage --hide-scrollbars --user-data-dir='" +
                            profile.string() + "' " + args + " 2>'" + (dir_ / "chromium.log").string() + "'";
    std::string out;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) {
      *rc = -1;
      return out;
    }
    std::array<char, 4096> buf{};
    size_t n;
    while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
    const int status = ::pclose(p);
    *rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return out;
  }

  cv::Mat screenshot(const std::string& name, const std::string& size = "900,700") {
    const fs::path png = dir_ / name;
    int rc = 0;
    // virtual-time-budget: let the page poll a few times before the picture is taken.
    chromium(
        "--window-size=" + size + " --virtual-time-budget=3000 --screenshot='" + png.string() + "' " + url_,
        &rc);
    EXPECT_EQ(rc, 0) << "chromium failed; see " << (dir_ / "chromium.log");
    return cv::imread(png.string(), cv::IMREAD_COLOR);
  }

  std::string chromium_;
  fs::path dir_;
  std::unique_ptr<Dashboard> dashboard_;
  std::string url_;
  int runs_ = 0;
};

std::vector<unsigned char> solid(cv::Scalar bgr) {
  return render::encodePng(cv::Mat(240, 240, CV_8UC3, bgr));
}

int countNear(const cv::Mat& img, cv::Vec3b bgr, int tol = 12) {
  int n = 0;
  for (int r = 0; r < img.rows; ++r)
    for (int c = 0; c < img.cols; ++c) {
      const cv::Vec3b p = img.at<cv::Vec3b>(r, c);
      if (std::abs(p[0] - bgr[0]) <= tol && std::abs(p[1] - bgr[1]) <= tol && std::abs(p[2] - bgr[2]) <= tol)
        ++n;
    }
  return n;
}

std::string attribute(const std::string& dom, const std::string& pattern) {
  std::smatch m;
  return std::regex_search(dom, m, std::regex(pattern)) ? m[1].str() : "";
}

TEST_F(Browser, PageSeesTheImageChangeAsFramesArrive) {
  // The ingest side publishes a new frame every 40 ms while one page session runs; the page must
  // load several successive versions of the same layer's image.
  dashboard_->setLayerImage(7, 3.5, solid({0, 0, 255}));
  std::atomic<bool> stop{false};
  std::thread ingest([&] {
    for (int k = 1; !stop; ++k) {
      DashboardStats s;
      s.frames_fused_total = uint64_t(k);
      s.layers = {{7, 3.5, 100, 0}};
      dashboard_->setStats(s);
      dashboard_->setLayerImage(7, 3.5, solid(k % 2 ? cv::Scalar(255, 0, 0) : cv::Scalar(0, 0, 255)));
      std::this_thread::sleep_for(40ms);
    }
  });
  int rc = 0;
  const std::string dom = chromium("--virtual-time-budget=6000 --dump-dom " + url_, &rc);
  stop = true;
  ingest.join();
  ASSERT_EQ(rc, 0) << "chromium failed; see " << (dir_ / "chromium.log");
  const std::string updates = attribute(dom, R"re(data-image-updates="(\d+)")re");
  const std::string polls = attribute(dom, R"re(data-polls="(\d+)")re");
  const std::string version = attribute(dom, R"re(id="layer-7"[^>]*data-version="(\d+)")re");
  ASSERT_FALSE(updates.empty()) << dom.substr(0, 2000);
  EXPECT_GE(std::stoi(polls), 2) << "the page did not poll /stats.json";
  EXPECT_GE(std::stoi(updates), 2) << "the image never changed in the browser";
  ASSERT_FALSE(version.empty()) << dom.substr(0, 2000);
  EXPECT_GT(std::stoi(version), 1) << "the page still shows the first version";
  EXPECT_NE(dom.find("frames fused"), std::string::npos);
  // The caption names the layer by its offset from the present, as /metrics does.
  EXPECT_NE(dom.find("layer +0 (key 7)"), std::string::npos) << dom.substr(0, 2000);
}

TEST_F(Browser, ScreenshotShowsTheCurrentImage) {
  dashboard_->setLayerImage(1, 0.5, solid({0, 0, 255}));  // red
  const cv::Mat first = screenshot("first.png");
  ASSERT_FALSE(first.empty());
  dashboard_->setLayerImage(1, 0.5, solid({255, 0, 0}));  // blue
  const cv::Mat second = screenshot("second.png");
  ASSERT_FALSE(second.empty());
  // The 240 px image is shown at 320 × 320 CSS px: tens of thousands of pixels of its colour.
  EXPECT_GT(countNear(first, {0, 0, 255}), 50000);
  EXPECT_LT(countNear(first, {255, 0, 0}), 100);
  EXPECT_GT(countNear(second, {255, 0, 0}), 50000);
  EXPECT_LT(countNear(second, {0, 0, 255}), 100);
}

TEST_F(Browser, MetricsParseAsPrometheusText) {
  DashboardStats s;
  s.frames_fused_total = 17;
  s.rejected_frames_total = {{"bad_grid", 2}};
  s.queries_total = 5;
  dashboard_->setStats(s);
  int rc = 0;
  const std::string dom = chromium("--dump-dom " + url_ + "/metrics", &rc);
  ASSERT_EQ(rc, 0);
  // Chromium shows text/plain inside <pre>; take it back out and undo the HTML escaping.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(dom, m, std::regex("<pre[^>]*>([\\s\\S]*?)</pre>"))) << dom.substr(0, 1000);
  std::string text = m[1].str();
  for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{
           {"&lt;", "<"}, {"&gt;", ">"}, {"&quot;", "\""}, {"&amp;", "&"}})
    for (size_t p = text.find(from); p != std::string::npos; p = text.find(from, p + to.size()))
      text.replace(p, from.size(), to);
  if (!text.empty() && text.back() != '\n') text += '\n';  // the DOM drops the final line feed
  const auto prom = testing::parsePrometheus(text);
  ASSERT_TRUE(prom.error.empty()) << prom.error << "\n" << text;
  EXPECT_EQ(prom.samples.at("occ4d_frames_fused_total"), 17);
  EXPECT_EQ(prom.samples.at("occ4d_rejected_frames_total{reason=\"bad_grid\"}"), 2);
}

// Future layers of a scene where the cars drive on: what the server would show.
LayerCloud movingScene(int step) {
  LayerCloud c = testing::syntheticLayer(0.5 * step, 7);
  for (auto& p : c.points)
    if (isMovableClass(p.label)) {
      // Backward flow points to the previous position, so motion per step is -flow.
      p.x -= float(step) * p.flow_x;
      p.y -= float(step) * p.flow_y;
    }
  return c;
}

TEST_F(Browser, DocsScreenshot) {
  DashboardStats s;
  s.frames_fused_total = 1284;
  s.rejected_frames_total = {{"bad_grid", 3}, {"stale", 12}};
  s.queries_total = 48210;
  s.queries_per_second = 412.3;
  s.query_latency_p50_s = 0.00061;
  s.query_latency_p99_s = 0.0042;
  s.uptime_s = 117;
  for (int k = 0; k < 4; ++k) {
    const auto layer = movingScene(k);
    render::RenderOptions o;
    o.range_m = 16;
    o.px_per_m = 10;
    o.flow_scale = 1.5;
    s.layers.push_back({k, 0.5 * k, layer.points.size(), k});  // layer 0 is the present
    dashboard_->setLayerImage(k, 0.5 * k, render::encodePng(render::renderBev(layer, o).value()));
  }
  dashboard_->setStats(s);
  const cv::Mat shot = screenshot("dashboard.png", "1400,640");
  ASSERT_FALSE(shot.empty());
  // The layer images are on screen: driveable-surface magenta and car blue are visible.
  const auto drive = classColor(11), car = classColor(4);
  EXPECT_GT(countNear(shot, {drive[2], drive[1], drive[0]}, 30), 5000);
  EXPECT_GT(countNear(shot, {car[2], car[1], car[0]}, 30), 500);
  if (const char* out = std::getenv("OCC4D_DASHBOARD_SCREENSHOT")) {
    fs::copy_file(dir_ / "dashboard.png", out, fs::copy_options::overwrite_existing);
  }
}

}  // namespace
}  // namespace occ4d::dashboard
