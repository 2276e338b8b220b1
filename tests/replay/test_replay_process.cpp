// occ4d-replay as a user runs it: a simulated set written by occ4d-sim, replayed into an
// occ4d-server process with its default configuration, as observations and as oracle forecasts.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "../integration/test_domains.hpp"
#include "process.hpp"

using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

constexpr int kDomainObserved = occ4d::testing::domains::kReplayObserved;
constexpr int kDomainOracle = occ4d::testing::domains::kReplayOracle;

/// Two simulated sequences (h = 2: three observations each), written once per test binary.
/// Removed when the test binary exits.
struct TempDir {
  fs::path path;
  explicit TempDir(fs::path p) : path(std::move(p)) { fs::remove_all(path); }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

const std::string& simulatedSet() {
  static const TempDir dir(fs::temp_directory_path() / ("occ4d-replay-test-" + std::to_string(getpid())));
  static const std::string made = [] {
    ChildProcess sim({OCC4D_SIM_EXE, "-o", dir.path.string(), "-n", "2", "--seed", "5", "-q"});
    EXPECT_EQ(sim.wait(300s), 0) << sim.output();
    return dir.path.string();
  }();
  return made;
}

nlohmann::json replay(int domain, const std::vector<std::string>& extra) {
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level", "warn"});
  EXPECT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  std::vector<std::string> argv = {OCC4D_REPLAY_EXE, simulatedSet(), "--domain", std::to_string(domain),
                                   "--json",         "--quiet",      "--wait",   "20",
                                   "--fuse-timeout", "120"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  ChildProcess rp(argv);
  const int rc = rp.wait(600s);
  EXPECT_EQ(rc, 0) << rp.output() << "\nserver:\n" << server.output();
  try {
    return nlohmann::json::parse(rp.output());
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not JSON: " << rp.output();
    return {};
  }
}

}  // namespace

TEST(ReplayProcess, ObservationsOfASimulatedSetAreAllFused) {
  const nlohmann::json j = replay(kDomainObserved, {"--as-fast-as-fused"});
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["frames"], 6);  // two scenes of three observations
  EXPECT_EQ(j["segments"], 2);
  EXPECT_EQ(j["fused"], 6);  // one forecast by the server's forecaster per observation
  EXPECT_EQ(j["rejected"], 0);
  EXPECT_EQ(j["ok"], true);
}

TEST(ReplayProcess, OracleForecastsOfASimulatedSetAreAllFused) {
  const nlohmann::json j = replay(kDomainOracle, {"--mode", "oracle", "--as-fast-as-fused"});
  ASSERT_FALSE(j.is_null());
  EXPECT_EQ(j["frames"], 2);
  EXPECT_EQ(j["fused"], 2);
  EXPECT_EQ(j["rejected"], 0);
  EXPECT_EQ(j["ok"], true);
}

TEST(ReplayProcess, AnswersHelpAndRefusesADirectoryWithoutSequences) {
  ChildProcess help({OCC4D_REPLAY_EXE, "--help"});
  EXPECT_EQ(help.wait(30s), 0);
  EXPECT_NE(help.output().find("--as-fast-as-fused"), std::string::npos) << help.output();
  const fs::path empty = fs::temp_directory_path() / ("occ4d-replay-empty-" + std::to_string(getpid()));
  fs::create_directories(empty);
  ChildProcess rp({OCC4D_REPLAY_EXE, empty.string(), "--wait", "1"});
  EXPECT_EQ(rp.wait(30s), 2) << rp.output();
  EXPECT_NE(rp.output().find("holds no sequence"), std::string::npos) << rp.output();
  fs::remove_all(empty);
}
