// The real sequence end to end (issue 12): occ4d-import converts the nuScenes keyframes in
// ../shared/data, occ4d-replay publishes every sweep with its observed mask at recorded time
// into an occ4d-server with its default configuration; every frame must be fused, none
// rejected, each queryable before the next is due, and `occ4d query` at a voxel no sweep
// observed must answer unknown.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../integration/test_domains.hpp"
#include "process.hpp"

using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

constexpr int kDomainReal = occ4d::testing::domains::kReplayReal;

struct TempDir {
  fs::path path;
  explicit TempDir(fs::path p) : path(std::move(p)) { fs::remove_all(path); }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

}  // namespace

TEST(ReplayReal, EverySweepFusedInTimeAndUnobservedSpaceAnswersUnknown) {
  const fs::path data = OCC4D_REAL_DATA_DIR;
  if (!fs::exists(data / "sequence.json"))
    GTEST_SKIP() << "the real sequence is missing: expected " << data
                 << "/sequence.json (the nuScenes lidarseg sequence of issue 12; CI has it)";
  const TempDir work(fs::temp_directory_path() / ("occ4d-replay-real-" + std::to_string(getpid())));
  const std::string set = (work.path / "set").string();
  ChildProcess import({OCC4D_IMPORT_EXE, data.string(), "-o", set, "--observe-all", "-q"});
  ASSERT_EQ(import.wait(900s), 0) << import.output();

  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainReal), "--log-level", "warn"});
  ASSERT_TRUE(server.waitForOutput("ready", 20s)) << server.output();
  // At recorded time (x1): the tool itself checks that each frame was fused before the next was due.
  ChildProcess rp(
      {OCC4D_REPLAY_EXE, set, "--domain", std::to_string(kDomainReal), "--json", "--quiet", "--wait", "20"});
  const int rc = rp.wait(600s);
  nlohmann::json j;
  ASSERT_NO_THROW(j = nlohmann::json::parse(rp.output())) << rp.output();
  EXPECT_EQ(rc, 0) << rp.output() << "\nserver:\n" << server.output();
  EXPECT_EQ(j["frames"], 11) << "every keyframe of the sequence, once";
  EXPECT_EQ(j["masked"], j["frames"]) << "every sweep carries what it observed";
  EXPECT_EQ(j["fused"], j["frames"]);
  EXPECT_EQ(j["rejected"], 0);
  EXPECT_EQ(j["late"], 0) << "a frame was not fused before the next one was due (slowest "
                          << j["slowest_fused_ms"] << " ms)";
  // Item 6 of issue 12 from the server's side: its status says what each frame's fusion (and the
  // forecast before it) cost, and each must fit in the time to the next frame (at least 450 ms
  // here). The margin is the whole period: the map's fusion of a real sweep costs ~50-100 ms of
  // CPU (occ4d-bench fusion, real_sized_sweep_into_default), so only a machine slowed several
  // times over fails this.
  ASSERT_EQ(j["server_fuse_ms"].size(), 11u) << rp.output();
  const double gap_ms = j["shortest_gap_ms"].get<double>();
  EXPECT_GT(gap_ms, 400.0) << "the real keyframes are 0.45-0.55 s apart";
  for (size_t k = 0; k < 11; ++k) {
    ASSERT_FALSE(j["server_fuse_ms"][k].is_null()) << "frame " << k << ": never counted fused";
    const double server_ms = j["server_fuse_ms"][k].get<double>() + j["server_forecast_ms"][k].get<double>();
    EXPECT_LT(server_ms, gap_ms) << "frame " << k << ": the server took " << server_ms
                                 << " ms to forecast and fuse it, longer than the " << gap_ms
                                 << " ms before the next frame";
  }

  // A voxel no sweep observed, picked from the data.
  ChildProcess probes({OCC4D_REPLAY_EXE, set, "--probes", "--json"});
  probes.wait(300s);
  nlohmann::json p;
  ASSERT_NO_THROW(p = nlohmann::json::parse(probes.output())) << probes.output();
  ASSERT_FALSE(p["unobserved"].is_null()) << probes.output();
  std::vector<std::string> argv = {OCC4D_CLI_EXE,  "--json", "--domain", std::to_string(kDomainReal),
                                   "--timeout-ms", "20000",  "query"};
  for (int i = 0; i < 3; ++i)
    argv.push_back(std::to_string(p["unobserved"]["world"][size_t(i)].get<double>()));
  argv.insert(argv.end(), {"--t", "0"});
  ChildProcess cli(argv);
  ASSERT_EQ(cli.wait(60s), 0) << cli.output();
  const auto a = nlohmann::json::parse(cli.output());
  EXPECT_EQ(a[0]["state"], "unknown") << cli.output() << "\n" << p["unobserved"]["why"];
  // Not checked here yet: the parked-car probe of `occ4d-replay --probes`. On the real sequence
  // its point (picked from the ground truth's box fill) answered free p=0.12: the sweep's rays
  // passed through it. Whether the probe picks a point no sweep returned from, or fusion loses
  // the car, is open (README "What is not built").
}
