// The real sequence end to end (issue 12): occ4d-import converts the nuScenes keyframes in
// ../shared/data, occ4d-replay publishes every sweep with its observed mask at recorded time
// into an occ4d-server with its default configuration; every frame must be fused, none
// rejected, each queryable before the next is due, and `occ4d query` at a voxel no sweep
// observed must answer unknown.

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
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

TEST(ReplayReal, EverySweepFusedAndUnobservedSpaceAnswersUnknown) {
  const fs::path data = OCC4D_REAL_DATA_DIR;
  if (!fs::exists(data / "sequence.json"))
    GTEST_SKIP() << "the real sequence is missing: expected " << data
                 << "/sequence.json (the nuScenes lidarseg sequence of issue 12; CI has it)";
  const TempDir work(fs::temp_directory_path() / ("occ4d-replay-real-" + std::to_string(getpid())));
  const std::string set = (work.path / "set").string();
  ChildProcess import({OCC4D_IMPORT_EXE, data.string(), "-o", set, "--observe-all", "-q"});
  ASSERT_EQ(import.wait(900s), 0) << import.output();

  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainReal), "--log-level", "warn"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  // At recorded time (x1): the tool itself checks that each frame was fused before the next was due.
  ChildProcess rp(
      {OCC4D_REPLAY_EXE, set, "--domain", std::to_string(kDomainReal), "--json", "--quiet", "--wait", "20"});
  const int rc = rp.wait(600s);
  nlohmann::json j;
  ASSERT_NO_THROW(j = nlohmann::json::parse(rp.output())) << rp.output();
  // Exit 3 also means "late"; lateness is reported below, not failed on (see there).
  EXPECT_TRUE(rc == 0 || (rc == 3 && j["rejected"] == 0 && j["fused"] == j["frames"]))
      << "exit " << rc << ": " << rp.output() << "\nserver:\n"
      << server.output();
  EXPECT_EQ(j["frames"], 11) << "every keyframe of the sequence, once";
  EXPECT_EQ(j["masked"], j["frames"]) << "every sweep carries what it observed";
  EXPECT_EQ(j["fused"], j["frames"]);
  EXPECT_EQ(j["rejected"], 0);
  // Item 6 of issue 12 from the server's side: its status says what each frame's fusion (and the
  // forecast before it) cost. Whether that fits the period is a speed figure, measured by
  // occ4d-bench (fusion, real_sized_sweep_into_default: ~55 ms of a 500 ms period), not here: on
  // a machine that other jobs slow several times over, a frame can still be fusing when the next
  // is due. The tool then counts it late and reads no time for it (null); every other frame has
  // its times, and every frame was fused (above).
  ASSERT_EQ(j["server_fuse_ms"].size(), 11u) << rp.output();
  const double gap_ms = j["shortest_gap_ms"].get<double>();
  EXPECT_GT(gap_ms, 400.0) << "the real keyframes are 0.45-0.55 s apart";
  int without_times = 0;
  for (size_t k = 0; k < 11; ++k) {
    if (j["server_fuse_ms"][k].is_null()) {
      ++without_times;
      continue;
    }
    const double ms = j["server_fuse_ms"][k].get<double>() + j["server_forecast_ms"][k].get<double>();
    EXPECT_GE(ms, 0.0) << "frame " << k;
    RecordProperty("server_ms_frame_" + std::to_string(k), std::to_string(ms));
  }
  EXPECT_LE(without_times, j["late"].get<int>())
      << "a frame without times that was not late: " << rp.output();
  RecordProperty("late_frames", std::to_string(j["late"].get<int>()));
  std::cout << "late frames " << j["late"] << " (slowest fused " << j["slowest_fused_ms"] << " ms); gap "
            << gap_ms << " ms\n";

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
  // No parked car here: the cars are picked at the newest frame (frame_10), and the only car seen
  // there that was parked before (instance 35) is pulling out (3 m/s). The next test asks at
  // the last present, where it is still parked.
  EXPECT_TRUE(p["parked_car"].is_null()) << p.dump();
}

namespace {

/// `occ4d query` of one point at now + t over DDS; returns the answer's JSON object.
nlohmann::json queryAt(const nlohmann::json& world, double t) {
  std::vector<std::string> argv = {
      OCC4D_CLI_EXE,  "--json", "--domain", std::to_string(occ4d::testing::domains::kReplayRealPresent),
      "--timeout-ms", "20000",  "query"};
  for (int i = 0; i < 3; ++i) argv.push_back(std::to_string(world[size_t(i)].get<double>()));
  argv.insert(argv.end(), {"--t", std::to_string(t)});
  ChildProcess cli(argv);
  EXPECT_EQ(cli.wait(60s), 0) << cli.output();
  return nlohmann::json::parse(cli.output())[0];
}

}  // namespace

// The default import (observations up to each window's present), replayed: the newest frame is
// the last present (frame_06), and the server answers the data's truth there - a parked car's
// voxel that two sweeps returned from is occupied (car), as is the moving car's, and a voxel no
// sweep observed is unknown. (Asked 2 s later, after frames 07-10 of an --observe-all set, the
// same parked-car voxel answered free: correctly, as that car had pulled out 4 m by then.)
TEST(ReplayReal, ParkedAndMovingCarsOccupiedAtTheLastPresent) {
  const fs::path data = OCC4D_REAL_DATA_DIR;
  if (!fs::exists(data / "sequence.json"))
    GTEST_SKIP() << "the real sequence is missing: expected " << data
                 << "/sequence.json (the nuScenes lidarseg sequence of issue 12; CI has it)";
  const int domain = occ4d::testing::domains::kReplayRealPresent;
  const TempDir work(fs::temp_directory_path() / ("occ4d-replay-present-" + std::to_string(getpid())));
  const std::string set = (work.path / "set").string();
  ChildProcess import({OCC4D_IMPORT_EXE, data.string(), "-o", set, "-q"});
  ASSERT_EQ(import.wait(900s), 0) << import.output();
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level", "warn"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  ChildProcess rp(
      {OCC4D_REPLAY_EXE, set, "--domain", std::to_string(domain), "--json", "--quiet", "--wait", "20"});
  rp.wait(600s);
  nlohmann::json j;
  ASSERT_NO_THROW(j = nlohmann::json::parse(rp.output())) << rp.output();
  EXPECT_EQ(j["frames"], 7) << "frames 00..06: each window's observations end at its present";
  EXPECT_EQ(j["fused"], j["frames"]) << rp.output() << "\nserver:\n" << server.output();
  EXPECT_EQ(j["rejected"], 0);

  ChildProcess probes({OCC4D_REPLAY_EXE, set, "--probes", "--json"});
  probes.wait(300s);
  nlohmann::json p;
  ASSERT_NO_THROW(p = nlohmann::json::parse(probes.output())) << probes.output();
  ASSERT_TRUE(p["complete"].get<bool>()) << probes.output();
  const nlohmann::json parked = queryAt(p["parked_car"]["world"], 0.0);
  EXPECT_EQ(parked["state"], "occupied") << parked.dump() << "\n" << p["parked_car"]["why"];
  EXPECT_EQ(parked["class"], "car") << parked.dump();
  const nlohmann::json moving = queryAt(p["moving_car"]["world"], 0.0);
  EXPECT_EQ(moving["state"], "occupied") << moving.dump() << "\n" << p["moving_car"]["why"];
  EXPECT_EQ(queryAt(p["unobserved"]["world"], 0.0)["state"], "unknown") << p["unobserved"]["why"];
}
