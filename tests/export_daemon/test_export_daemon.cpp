// Export, render, dashboard and auto-export of a running occ4d-server (a separate process): the
// demo scene's oracle forecast goes in over DDS, the layers come out as files under the server's
// export directory, as streamed PCD bytes, as PNG/GIF renders and on the dashboard's /metrics.

#include <gtest/gtest.h>
#include <netinet/in.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>
#include <sys/socket.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "../integration/process.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/export.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/export/export.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/scene/box_scene.hpp"
// After Eigen: <resolv.h> (pulled in by httplib) defines a macro `_res` that Eigen uses as a name.
#include <httplib.h>

#include "../integration/test_domains.hpp"

using namespace occ4d;
using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

// Each test has its own DDS domain (tests/integration/test_domains.hpp) so that ctest -j cannot cross them.
constexpr int kDomainCli = occ4d::testing::domains::kExportCli;
constexpr int kDomainRefuseStream = occ4d::testing::domains::kRefuseStream;
constexpr int kDomainRender = occ4d::testing::domains::kRender;
constexpr int kDomainDashboard = occ4d::testing::domains::kDashboard;
constexpr int kDomainAuto = occ4d::testing::domains::kAutoExport;
constexpr int kDomainOctomapTools = occ4d::testing::domains::kOctomapToolsFreeSpace;
constexpr int kDomainRelativeStream = occ4d::testing::domains::kRelativeStreamedExport;

/// A port the OS says is free right now.
int freePort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  if (bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    close(s);
    return -1;
  }
  socklen_t len = sizeof(a);
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  const int port = ntohs(a.sin_port);
  close(s);
  return port;
}

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() /
            ("occ4d-export-daemon-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
    fs::create_directories(path_ / "exports");
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  fs::path root() const { return path_; }
  fs::path exports() const { return path_ / "exports"; }

 private:
  fs::path path_;
};

client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 10000ms;
  return o;
}

struct Running {
  std::unique_ptr<ChildProcess> server;
  int dashboard_port = -1;
};

/// Starts occ4d-server with its export directory under `dir` and the dashboard on a free port,
/// then publishes the demo scene's oracle forecast issued at t = 0 (layers 0..6, t = 0..3 s) and
/// waits until it is fused.
Running startAndFeed(int domain, const TempDir& dir, std::vector<std::string> extra = {}) {
  Running r;
  r.dashboard_port = freePort();
  std::vector<std::string> argv = {OCC4D_SERVER_EXE,
                                   "--domain",
                                   std::to_string(domain),
                                   "--log-level",
                                   "warn",
                                   "--set",
                                   "export_dir=" + dir.exports().string(),
                                   "--set",
                                   "dashboard.enabled=true",
                                   "--set",
                                   "dashboard.port=" + std::to_string(r.dashboard_port)};
  argv.insert(argv.end(), extra.begin(), extra.end());
  r.server = std::make_unique<ChildProcess>(argv);
  EXPECT_TRUE(r.server->waitForOutput("ready", 120s)) << r.server->output();

  client::FramePublisher pub(options(domain));
  EXPECT_TRUE(pub.waitForServer(10s));
  client::Client c(options(domain));
  pub.publish(scene::BoxScene::demo().forecast(0.0, 6, 0.5, GridSpec::coarse(), "oracle", 0));
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (c.status().frames_fused < 1) {
    if (std::chrono::steady_clock::now() > deadline) {
      ADD_FAILURE() << "frame never fused";
      break;
    }
    std::this_thread::sleep_for(20ms);
  }
  return r;
}

/// Runs the occ4d CLI; returns its exit code and output.
std::pair<int, std::string> runCli(int domain, std::vector<std::string> args) {
  std::vector<std::string> argv = {OCC4D_CLI_EXE, "--domain", std::to_string(domain), "--timeout-ms",
                                   "10000"};
  argv.insert(argv.end(), args.begin(), args.end());
  ChildProcess p(argv);
  const int rc = p.wait(420s);
  return {rc, p.output()};
}

/// Points of the lead car (class car, x = 20 + 8 t, y = 0) in a world-frame layer at time t.
size_t leadCarPoints(const LayerCloud& cloud, double t) {
  const double x = 20.0 + 8.0 * t;
  size_t n = 0;
  for (const auto& p : cloud.points)
    if (p.label == uint8_t(SemanticClass::kCar) && std::abs(p.x - x) < 2.5 && std::abs(p.y) < 1.2 &&
        p.probability > 0.5)
      ++n;
  return n;
}

LayerCloud readPcdBytes(const std::vector<uint8_t>& bytes, const fs::path& tmp) {
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
  }
  auto cloud = exporter::readPcd(tmp.string());
  EXPECT_TRUE(cloud.ok()) << cloud.status().message;
  return cloud.ok() ? *cloud : LayerCloud{};
}

/// Width and height from a PNG's IHDR; {0,0} if the signature is not PNG's.
std::pair<uint32_t, uint32_t> pngSize(const std::vector<uint8_t>& b) {
  static const uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (b.size() < 24 || !std::equal(sig, sig + 8, b.begin())) return {0, 0};
  auto be32 = [&](size_t i) {
    return uint32_t(b[i]) << 24 | uint32_t(b[i + 1]) << 16 | uint32_t(b[i + 2]) << 8 | b[i + 3];
  };
  return {be32(16), be32(20)};
}

}  // namespace

TEST(ExportDaemon, CliExportWritesLayersUnderTheExportDirThatLoadBack) {
  TempDir dir;
  Running run = startAndFeed(kDomainCli, dir);

  const auto [rc, out] = runCli(kDomainCli, {"--json", "export", "--layers", "all", "--format",
                                             "pcd_binary,ot,ply", "--prefix", "run1/"});
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  const auto written = j.at("written").get<std::vector<std::string>>();
  // Layers 0..6 (t = 0..3 s), three formats each.
  ASSERT_EQ(written.size(), 7u * 3u) << out;
  size_t pcds = 0;
  for (const auto& w : written) {
    EXPECT_EQ(w.rfind("run1/layer_", 0), 0u) << w;
    const fs::path p = dir.exports() / w;
    ASSERT_TRUE(fs::is_regular_file(p)) << p;
    if (p.extension() != ".pcd") continue;
    ++pcds;
    std::string error;
    const auto cloud = exporter::readPcd(p.string());
    ASSERT_TRUE(cloud.ok()) << cloud.status().message;
    ASSERT_FALSE(cloud->points.empty()) << p;
    const double t = cloud->points.front().t;
    EXPECT_GT(leadCarPoints(*cloud, t), 20u) << p << " has no lead car at x = " << 20 + 8 * t;
  }
  EXPECT_EQ(pcds, 7u);
  const auto ot = exporter::readOt((dir.exports() / "run1" / "layer_+2_t1.000s.ot").string());
  ASSERT_TRUE(ot.ok()) << ot.status().message;
  EXPECT_GT(leadCarPoints(*ot, 1.0), 20u);

  // Human output names the files; one layer in the ego frame (the ego is at x = 0 at t = 0).
  const auto [rc2, out2] = runCli(kDomainCli, {"export", "--layers", "2", "--ego", "--prefix", "ego_"});
  ASSERT_EQ(rc2, 0) << out2;
  EXPECT_NE(out2.find("wrote 1 file"), std::string::npos) << out2;
  EXPECT_NE(out2.find("ego_layer_+2_t1.000s.pcd"), std::string::npos) << out2;
  EXPECT_TRUE(fs::is_regular_file(dir.exports() / "ego_layer_+2_t1.000s.pcd"));

  // Mistakes are refused with what to fix, and the server lives on.
  const auto [rc3, out3] = runCli(kDomainCli, {"export", "--format", "xyz"});
  EXPECT_EQ(rc3, 1);
  EXPECT_NE(out3.find("unknown export format 'xyz'"), std::string::npos) << out3;
  const auto [rc4, out4] = runCli(kDomainCli, {"export", "--layers", "99"});
  EXPECT_EQ(rc4, 1);
  EXPECT_NE(out4.find("layer key 99 is not in the map"), std::string::npos) << out4;
  const auto [rc5, out5] = runCli(kDomainCli, {"export", "--layers", "1", "--relative", "--prefix", "rel/"});
  ASSERT_EQ(rc5, 0) << out5;
  EXPECT_TRUE(fs::is_regular_file(dir.exports() / "rel" / "layer_+1_t0.500s.pcd")) << out5;
  const auto [rc6, out6] = runCli(kDomainCli, {"status"});
  EXPECT_EQ(rc6, 0) << out6;
}

TEST(ExportDaemon, EscapingPrefixIsRefusedAndStreamModeReturnsPcdBytes) {
  TempDir dir;
  Running run = startAndFeed(kDomainRefuseStream, dir);
  client::ExportClient c(options(kDomainRefuseStream), 300s);

  for (const std::string bad : {"../escape", "/tmp/abs_", "a/../../b"}) {
    client::ExportOptions o;
    o.prefix = bad;
    try {
      c.exportLayers(o);
      ADD_FAILURE() << "prefix '" << bad << "' was accepted";
    } catch (const client::Error& e) {
      EXPECT_EQ(e.kind(), client::Error::Kind::kBadRequest);
      EXPECT_NE(std::string(e.what()).find("name_prefix '" + bad + "' is refused"), std::string::npos)
          << e.what();
    }
  }
  for (const auto& e : fs::directory_iterator(dir.root()))
    EXPECT_EQ(e.path().filename(), "exports") << "something was written outside the export dir: " << e.path();
  EXPECT_TRUE(fs::is_empty(dir.exports()));

  // Stream: relative keys 0 and 2 = layers at t = 0 and 1 s, binary and ascii.
  client::ExportOptions o;
  o.keys = {0, 2};
  o.relative = true;
  o.formats = {"pcd_binary", "pcd_ascii"};
  const auto layers = c.streamLayers(o);
  ASSERT_EQ(layers.size(), 4u);
  EXPECT_TRUE(fs::is_empty(dir.exports())) << "stream mode must not write on the server";
  for (const auto& l : layers) {
    EXPECT_TRUE(l.key == 0 || l.key == 2) << l.key;
    EXPECT_DOUBLE_EQ(l.t, 0.5 * double(l.key));
    const std::string head(l.bytes.begin(), l.bytes.begin() + std::min<size_t>(l.bytes.size(), 600));
    EXPECT_NE(head.find("FIELDS x y z label probability flow_x flow_y flow_z t"), std::string::npos) << head;
    EXPECT_NE(head.find(l.format == "pcd_ascii" ? "DATA ascii" : "DATA binary"), std::string::npos)
        << l.format;
    const auto cloud = readPcdBytes(l.bytes, dir.root() / "streamed.pcd");
    EXPECT_GT(leadCarPoints(cloud, l.t), 20u) << "layer " << l.key << " " << l.format;
  }

  // Stream mode sends the octrees too (issue 28 item 6); the CLI writes streamed files locally.
  o.formats = {"ot"};
  const auto octrees = c.streamLayers(o);
  ASSERT_FALSE(octrees.empty());
  const std::string head(octrees[0].bytes.begin(), octrees[0].bytes.begin() + 21);
  EXPECT_EQ(head, "# Octomap OcTree file") << octrees[0].format;
  const fs::path local = dir.root() / "local";
  const auto [rc, out] =
      runCli(kDomainRefuseStream, {"--json", "export", "--layers", "3", "--stream", "--out", local.string()});
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  ASSERT_EQ(j.at("files").size(), 1u) << out;
  const fs::path f = j["files"][0]["path"].get<std::string>();
  EXPECT_EQ(f, local / "layer_+3_t1.500s.pcd");
  const auto cloud = exporter::readPcd(f.string());
  ASSERT_TRUE(cloud.ok()) << cloud.status().message;
  EXPECT_GT(leadCarPoints(*cloud, 1.5), 20u);
  const auto [rc2, out2] = runCli(kDomainRefuseStream, {"export", "--prefix", "../escape"});
  EXPECT_EQ(rc2, 1);
  EXPECT_NE(out2.find("refused"), std::string::npos) << out2;
}

TEST(ExportDaemon, RenderReturnsPngAndGifBytes) {
  TempDir dir;
  Running run = startAndFeed(kDomainRender, dir);
  client::ExportClient c(options(kDomainRender), 300s);

  client::RenderOptions o;
  o.keys = {2};
  o.mode = "bev";
  o.range_m = 20;
  o.px_per_m = 4;
  const auto bev = c.renderImage(o);
  EXPECT_EQ(bev.mime, "image/png");
  EXPECT_EQ(pngSize(bev.bytes), std::make_pair(160u, 160u));

  o.keys = {0, 1, 2};
  o.relative = true;
  o.mode = "strip";
  const auto strip = c.render(o);
  EXPECT_EQ(pngSize(strip), std::make_pair(3u * 160u + 2u * 4u, 160u));  // 4 px separators

  o.mode = "gif";
  o.keys.clear();
  // Issue 30 S2: the GIF's temporary had a predictable name in the shared temp directory; links
  // planted at those names were written through.
  const fs::path victim = dir.root() / "victim";
  std::ofstream(victim) << "precious";
  std::vector<fs::path> planted;
  for (int n = 0; n < 8; ++n) {
    planted.push_back(fs::temp_directory_path() / ("occ4d-render-" + std::to_string(run.server->pid()) + "-" +
                                                   std::to_string(n) + ".gif"));
    fs::create_symlink(victim, planted.back());
  }
  const auto gif = c.renderImage(o);
  {
    std::ifstream in(victim);
    const std::string content((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(content.substr(0, 16), "precious") << "the GIF was written through a planted link";
  }
  for (const auto& p : planted) fs::remove(p);
  EXPECT_EQ(gif.mime, "image/gif");
  ASSERT_GT(gif.bytes.size(), 13u);
  EXPECT_EQ(std::string(gif.bytes.begin(), gif.bytes.begin() + 6), "GIF89a");
  EXPECT_EQ(gif.bytes[6] | gif.bytes[7] << 8, 160);  // logical screen width

  o.mode = "movie";
  EXPECT_THROW(c.render(o), client::Error);
  o.mode = "bev";
  o.keys = {42};
  o.relative = false;
  try {
    c.render(o);
    ADD_FAILURE() << "unknown layer rendered";
  } catch (const client::Error& e) {
    EXPECT_NE(std::string(e.what()).find("layer key 42 is not in the map"), std::string::npos) << e.what();
  }

  const fs::path png = dir.root() / "bev.png";
  const auto [rc, out] =
      runCli(kDomainRender, {"render", "--layers", "1", "--range", "30", "--out", png.string()});
  ASSERT_EQ(rc, 0) << out;
  std::ifstream in(png, std::ios::binary);
  const std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(pngSize(bytes), std::make_pair(300u, 300u));
  const auto [rc2, out2] =
      runCli(kDomainRender, {"render", "--mode", "gif", "--out", (dir.root() / "x.png").string()});
  EXPECT_EQ(rc2, 1);
  EXPECT_NE(out2.find("name the output .gif"), std::string::npos) << out2;
}

TEST(ExportDaemon, DashboardServesMetricsAndLayerImages) {
  TempDir dir;
  Running run = startAndFeed(kDomainDashboard, dir);
  httplib::Client http("127.0.0.1", run.dashboard_port);
  http.set_connection_timeout(2, 0);
  std::string metrics;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline) {
    if (auto res = http.Get("/metrics"); res && res->status == 200) {
      metrics = res->body;
      if (metrics.find("occ4d_frames_fused_total 1\n") != std::string::npos) break;
    }
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_NE(metrics.find("occ4d_frames_fused_total 1\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("occ4d_rejected_frames_total{reason=\"time_backwards\"} 0"), std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("occ4d_layers 7"), std::string::npos) << metrics;

  // Current and future layers (keys 0..6) have images; /layer/<key>.png is a PNG.
  nlohmann::json stats;
  const auto d2 = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < d2) {
    if (auto res = http.Get("/stats.json"); res && res->status == 200) {
      stats = nlohmann::json::parse(res->body);
      if (res->body.find("\"images\"") != std::string::npos && stats["images"].size() == 7) break;
    }
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_EQ(stats["images"].size(), 7u) << stats.dump();
  auto img = http.Get("/layer/2.png");
  ASSERT_TRUE(img);
  ASSERT_EQ(img->status, 200);
  const std::vector<uint8_t> png(img->body.begin(), img->body.end());
  EXPECT_EQ(pngSize(png), std::make_pair(512u, 512u));
}

TEST(ExportDaemon, AutoExportWritesRunDirectories) {
  TempDir dir;
  // The shortest period (0.5 s), so that the retention of 10 runs is reached within seconds.
  Running run = startAndFeed(kDomainAuto, dir, {"--set", "auto_export_period_s=0.5"});
  const fs::path autodir = dir.exports() / "auto";
  fs::path run_dir;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (run_dir.empty() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(200ms);
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(autodir, ec)) {
      size_t pcds = 0;
      for (const auto& f : fs::directory_iterator(e.path(), ec)) pcds += f.path().extension() == ".pcd";
      if (pcds == 7) run_dir = e.path();
    }
  }
  ASSERT_FALSE(run_dir.empty()) << "no complete run under " << autodir << "\n" << run.server->output();
  // Run directories are named by UTC stamp, e.g. 20261213T130000.123Z.
  const std::string name = run_dir.filename().string();
  EXPECT_EQ(name.size(), 20u) << name;
  EXPECT_EQ(name[8], 'T') << name;
  EXPECT_EQ(name.back(), 'Z') << name;
  const auto cloud = exporter::readPcd((run_dir / "layer_+2_t1.000s.pcd").string());
  ASSERT_TRUE(cloud.ok()) << cloud.status().message;
  EXPECT_GT(leadCarPoints(*cloud, 1.0), 20u);
  // Runs keep coming, and at most the newest 10 are kept: once the first run found is pruned, at
  // least ten newer ones were written. The server is then stopped, so that no run is half
  // written (a run's directory exists before the prune that follows it), and exactly 10 remain.
  for (const auto until = std::chrono::steady_clock::now() + 180s; fs::exists(run_dir);) {
    ASSERT_LT(std::chrono::steady_clock::now(), until) << "the first run was never pruned\n"
                                                       << run.server->output();
    std::this_thread::sleep_for(100ms);
  }
  run.server->signal(SIGTERM);
  ASSERT_EQ(run.server->wait(120s), 0) << run.server->output();
  size_t runs = 0;
  for (const auto& e : fs::directory_iterator(autodir)) runs += e.is_directory();
  EXPECT_EQ(runs, 10u);
}

// Issue 30 C1 (hostile corpus): an all-free forecast (legal: every covered cell free, none
// listed) makes layers with no occupied voxel; `export --format ot` of them crashed the server
// (SIGSEGV in ColorOcTree::updateInnerOccupancyRecurs on an empty tree).
TEST(ExportDaemon, AllFreeFrameExportsEmptyLayersInEveryFormat) {
  constexpr int kDomain = occ4d::testing::domains::kEmptyExport;
  TempDir dir;
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomain), "--log-level", "warn", "--set",
                       "export_dir=" + dir.exports().string()});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  {
    client::FramePublisher pub(options(kDomain));
    ASSERT_TRUE(pub.waitForServer(10s));
    ForecastFrame frame;
    frame.source_id = "all-free";
    frame.stamp = 0.0;
    frame.dt = 0.5;
    frame.grid = GridSpec::coarse();
    for (uint32_t j = 0; j < 3; ++j) frame.steps.push_back({j, {}});
    pub.publish(frame);
    client::Client c(options(kDomain));
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (c.status().frames_fused < 1) {
      ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused\n" << server.output();
      std::this_thread::sleep_for(20ms);
    }
  }
  const auto [rc, out] =
      runCli(kDomain, {"--json", "export", "--layers", "all", "--format", "ot,bt,pcd", "--prefix", "free/"});
  // wait(0): the server's exit status (-11 = SIGSEGV) if it died, -1000 while it runs.
  ASSERT_EQ(rc, 0) << out << "\nserver exit: " << server.wait(0ms) << "\n" << server.output();
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  const auto written = j.at("written").get<std::vector<std::string>>();
  ASSERT_EQ(written.size(), 3u * 3u) << out;
  // No voxel is occupied; the octrees hold the observed free space (issue 28 item 4), the PCD nothing.
  auto noneOccupied = [](const LayerCloud& c) {
    return std::none_of(c.points.begin(), c.points.end(),
                        [](const LayerPoint& p) { return p.probability >= 0.5f; });
  };
  const auto ot = exporter::readOt((dir.exports() / "free" / "layer_+1_t0.500s.ot").string());
  ASSERT_TRUE(ot.ok()) << ot.status().message;
  EXPECT_FALSE(ot->points.empty());
  EXPECT_TRUE(noneOccupied(*ot));
  const auto bt = exporter::readBt((dir.exports() / "free" / "layer_+1_t0.500s.bt").string());
  ASSERT_TRUE(bt.ok()) << bt.status().message;
  EXPECT_EQ(bt->points.size(), ot->points.size());
  EXPECT_TRUE(noneOccupied(*bt));
  const auto pcd = exporter::readPcd((dir.exports() / "free" / "layer_+1_t0.500s.pcd").string());
  ASSERT_TRUE(pcd.ok()) << pcd.status().message;
  EXPECT_TRUE(pcd->points.empty());
  // The server is still there to answer.
  const auto [rc2, out2] = runCli(kDomain, {"status"});
  EXPECT_EQ(rc2, 0) << out2 << "\nserver:\n" << server.outputSoFar();
}

namespace {

/// An octomap-tools program next to compare_octrees (one Debian package, tools/setup-debian.sh).
std::string octomapTool(const char* name) {
  const std::string compare = OCC4D_COMPARE_OCTREES;
  const fs::path p = fs::path(compare).parent_path() / name;
  if (compare.empty() || compare.find("NOTFOUND") != std::string::npos || !fs::exists(p))
    ADD_FAILURE() << name << " not found: install Debian's octomap-tools (tools/setup-debian.sh does)";
  return p.string();
}

/// Runs a program; its exit code and output.
std::pair<int, std::string> runTool(std::vector<std::string> argv) {
  ChildProcess p(std::move(argv));
  const int rc = p.wait(300s);
  return {rc, p.output()};
}

struct ThreeWay {
  size_t occupied = 0, free = 0, unknown = 0;
  bool operator==(const ThreeWay& o) const {
    return occupied == o.occupied && free == o.free && unknown == o.unknown;
  }
};
std::ostream& operator<<(std::ostream& os, const ThreeWay& n) {
  return os << n.occupied << " occupied / " << n.free << " free / " << n.unknown << " unknown";
}

/// A tree's state at each point as liboctomap reads it: no node = unknown.
template <class Tree>
ThreeWay countStates(const Tree& tree, const std::vector<Eigen::Vector3d>& points) {
  ThreeWay n;
  for (const auto& p : points) {
    const auto* node = tree.search(p.x(), p.y(), p.z());
    (!node ? n.unknown : tree.isNodeOccupied(node) ? n.occupied : n.free)++;
  }
  return n;
}

/// A text .ot (convert_octree's output) read back through octomap's tree factory.
template <class Tree>
std::unique_ptr<octomap::AbstractOcTree> readTextTree(const fs::path& p, const Tree** tree) {
  std::unique_ptr<octomap::AbstractOcTree> t(octomap::AbstractOcTree::read(p.string()));
  *tree = dynamic_cast<const Tree*>(t.get());
  EXPECT_NE(*tree, nullptr) << p << " holds " << (t ? t->getTreeType() : "nothing readable");
  return t;
}

/// bt2vrml's boxes (one per occupied leaf; a pruned leaf is a bigger box), as map voxels inside
/// the half-open box [lo, hi).
size_t vrmlVoxelsIn(const fs::path& wrl, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double res) {
  std::ifstream in(wrl);
  std::string word;
  size_t n = 0;
  while (in >> word) {
    if (word != "translation") continue;
    double x, y, z, sx, sy, sz;
    in >> x >> y >> z;
    while (in >> word && word != "size") {
    }
    in >> sx >> sy >> sz;
    const int k = int(std::lround(sx / res));
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j)
        for (int l = 0; l < k; ++l) {
          const Eigen::Vector3d c(x - sx / 2 + (i + 0.5) * res, y - sy / 2 + (j + 0.5) * res,
                                  z - sz / 2 + (l + 0.5) * res);
          if ((c.array() >= lo.array()).all() && (c.array() < hi.array()).all()) ++n;
        }
  }
  return n;
}

}  // namespace

// Issue 28 item 4: a running server's .bt / .ot carry its free space, and octomap-tools read them
// with the server's three states. Over a box of map voxels around the lead car that reaches above
// the grid (unknown there), the server's occupancy answers are counted and compared with the
// counts liboctomap reads from convert_octree's conversions of both files and with bt2vrml's
// occupied boxes. bt2vrml reads binary trees only (it builds an OcTree from the file name, which
// calls readBinary): on a .ot it writes 0 voxels whoever wrote the file, and compare_octrees casts
// whatever it reads to OcTree, so it crashes on a ColorOcTree .ot (docs/EXPORT.md): both checked
// here so that the page is corrected when Debian's tools change.
TEST(ExportDaemon, OctomapToolsReadTheServersOccupiedFreeAndUnknownVoxels) {
  const std::string convert = octomapTool("convert_octree"), bt2vrml = octomapTool("bt2vrml"),
                    compare = octomapTool("compare_octrees");
  ASSERT_FALSE(HasFailure());
  TempDir dir;
  Running run = startAndFeed(kDomainOctomapTools, dir);
  client::ExportClient exporter(options(kDomainOctomapTools), 300s);
  client::ExportOptions o;
  o.keys = {1};
  o.formats = {"bt", "ot"};
  const auto written = exporter.exportLayers(o);
  ASSERT_EQ(written, (std::vector<std::string>{"layer_+1_t0.500s.bt", "layer_+1_t0.500s.ot"}));
  const fs::path bt = dir.exports() / written[0], ot = dir.exports() / written[1];

  // The lead car at t = 0.5 s is at x = 24 m; the grid ends at z = 3 m.
  const double res = 0.2;
  const Eigen::Vector3d lo(21.0, -3.0, -2.0), hi(27.0, 3.0, 5.0);
  std::vector<Eigen::Vector3d> points;
  for (double x = lo.x() + res / 2; x < hi.x(); x += res)
    for (double y = lo.y() + res / 2; y < hi.y(); y += res)
      for (double z = lo.z() + res / 2; z < hi.z(); z += res) points.push_back({x, y, z});
  client::Client c(options(kDomainOctomapTools));
  ThreeWay server;
  for (const auto& a : c.occupancy(points, client::QueryTime{0.5, false, false}))
    (a.state == client::State::kOccupied ? server.occupied
     : a.state == client::State::kFree   ? server.free
                                         : server.unknown)++;
  EXPECT_GT(server.occupied, 100u);
  EXPECT_GT(server.free, 1000u);
  EXPECT_GT(server.unknown, 1000u);

  // convert_octree: our .bt into an OcTree .ot, our .ot into a ColorOcTree .ot.
  auto [rc, out] = runTool({convert, bt.string(), (dir.root() / "from_bt.ot").string()});
  ASSERT_EQ(rc, 0) << out;
  std::tie(rc, out) = runTool({convert, ot.string(), (dir.root() / "from_ot.ot").string()});
  ASSERT_EQ(rc, 0) << out;
  const octomap::OcTree* from_bt = nullptr;
  const octomap::ColorOcTree* from_ot = nullptr;
  const auto keep_bt = readTextTree(dir.root() / "from_bt.ot", &from_bt);
  const auto keep_ot = readTextTree(dir.root() / "from_ot.ot", &from_ot);
  ASSERT_TRUE(from_bt && from_ot);
  const ThreeWay via_bt = countStates(*from_bt, points), via_ot = countStates(*from_ot, points);
  EXPECT_EQ(via_bt, server) << "convert_octree of the .bt, read by liboctomap";
  EXPECT_EQ(via_ot, server) << "convert_octree of the .ot, read by liboctomap";
  // liboctomap on the files themselves.
  octomap::OcTree direct(0.1);
  ASSERT_TRUE(direct.readBinary(bt.string()));
  EXPECT_EQ(countStates(direct, points), server) << "the .bt read by liboctomap";

  // bt2vrml: every occupied voxel of the box is in one of its boxes.
  std::tie(rc, out) = runTool({bt2vrml, bt.string()});
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("Finished writing "), std::string::npos) << out;
  EXPECT_EQ(out.find("Finished writing 0 voxels"), std::string::npos) << out;
  EXPECT_EQ(vrmlVoxelsIn(fs::path(bt.string() + ".wrl"), lo, hi, res), server.occupied) << out;
  std::tie(rc, out) = runTool({bt2vrml, ot.string()});
  EXPECT_NE(out.find("Finished writing 0 voxels"), std::string::npos)
      << "bt2vrml now reads text .ot files: update docs/EXPORT.md\n"
      << out;

  // compare_octrees: the OcTree that convert_octree made from our .bt against itself.
  std::tie(rc, out) =
      runTool({compare, (dir.root() / "from_bt.ot").string(), (dir.root() / "from_bt.ot").string()});
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("KLD: 0\n"), std::string::npos) << out;
  std::tie(rc, out) = runTool({compare, ot.string(), ot.string()});
  EXPECT_TRUE(rc != 0 && out.find("KLD: ") == std::string::npos)
      << "compare_octrees now reads a ColorOcTree .ot: update docs/EXPORT.md\n"
      << out;
  std::cout << "server " << server << "; convert_octree(.bt) " << via_bt << "; convert_octree(.ot) " << via_ot
            << "\n";
}

// Issue 28 item 6, through the CLI: with the present at 4.5 s (layer 9), `--relative --layers 0`
// names the present's files layer_+0_t4.500s (on the server and streamed), and --stream sends PLY.
TEST(ExportDaemon, RelativeExportsAreNamedByOffsetAndPlyStreams) {
  TempDir dir;
  Running run = startAndFeed(kDomainRelativeStream, dir);
  {
    client::FramePublisher pub(options(kDomainRelativeStream));
    ASSERT_TRUE(pub.waitForServer(10s));
    client::Client c(options(kDomainRelativeStream));
    pub.publish(scene::BoxScene::demo().forecast(4.5, 6, 0.5, GridSpec::coarse(), "oracle", 1));
    const auto deadline = std::chrono::steady_clock::now() + 30s;
    while (c.status().frames_fused < 2) {
      ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "second frame never fused";
      std::this_thread::sleep_for(20ms);
    }
  }
  auto [rc, out] = runCli(kDomainRelativeStream, {"export", "--relative", "--layers", "0,1"});
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::is_regular_file(dir.exports() / "layer_+0_t4.500s.pcd")) << out;
  EXPECT_TRUE(fs::is_regular_file(dir.exports() / "layer_+1_t5.000s.pcd")) << out;
  EXPECT_FALSE(fs::exists(dir.exports() / "layer_+9_t4.500s.pcd")) << out;

  const fs::path local = dir.root() / "streamed";
  std::tie(rc, out) = runCli(kDomainRelativeStream, {"export", "--relative", "--layers", "0", "--format",
                                                     "ply", "--stream", "--out", local.string()});
  ASSERT_EQ(rc, 0) << out;
  const fs::path ply = local / "layer_+0_t4.500s.ply";
  ASSERT_TRUE(fs::is_regular_file(ply)) << out;
  const auto cloud = exporter::readPly(ply.string());
  ASSERT_TRUE(cloud.ok()) << cloud.status().message;
  EXPECT_GT(leadCarPoints(*cloud, 4.5), 20u);
  std::tie(rc, out) = runCli(kDomainRelativeStream, {"export", "--layers", "9", "--format", "ply,bt",
                                                     "--stream", "--out", local.string()});
  ASSERT_EQ(rc, 0) << out;
  EXPECT_TRUE(fs::is_regular_file(local / "layer_+9_t4.500s_ply_binary.ply")) << out;
  EXPECT_TRUE(fs::is_regular_file(local / "layer_+9_t4.500s_bt.bt")) << out;
}
