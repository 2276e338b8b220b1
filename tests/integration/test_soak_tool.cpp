// occ4d-soak as a user runs it: a short load run and a short fault run against a real server,
// checked through the report it writes. The tool is how docs/ROBUSTNESS.md's load and fault figures are
// measured, so it must count what it claims to.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "process.hpp"
#include "test_domains.hpp"

using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {

/// Runs occ4d-soak with `args` (plus its own server and a report) and returns the report.
nlohmann::json runSoak(int domain, std::vector<std::string> args, const std::string& name) {
  // Per process: gtest's TempDir() is /tmp/ for every user, and another user's stale report there
  // cannot be removed (found running the suite as a non-root user).
  const std::string report = ::testing::TempDir() + name + "_" + std::to_string(::getpid()) + ".json";
  std::filesystem::remove(report);
  std::vector<std::string> argv = {
      OCC4D_SOAK_EXE, "--server", OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--report", report};
  argv.insert(argv.end(), args.begin(), args.end());
  ChildProcess soak(argv);
  const int rc = soak.wait(300s);
  EXPECT_EQ(rc, 0) << soak.output();
  std::ifstream in(report);
  EXPECT_TRUE(in) << "no report written\n" << soak.output();
  auto j = nlohmann::json::parse(in, nullptr, false);
  EXPECT_FALSE(j.is_discarded()) << soak.output();
  in.close();
  std::filesystem::remove(report);
  std::cout << soak.output();
  return j;
}

uint64_t n(const nlohmann::json& j, const char* key) { return j.value(key, uint64_t(0)); }

}  // namespace

TEST(SoakTool, AShortRunAnswersEveryRequestAndSaysSoInItsReport) {
  const auto j =
      runSoak(occ4d::testing::domains::kSoakTool,
              {"--clients", "2", "--rate", "5", "--duration", "6", "--timeout-ms", "30000"}, "soak_short");
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(n(j, "clients"), 2u);
  // 2 clients x 5/s x 6 s is 60 at most; a loaded machine answers fewer (each client waits for its
  // answer), so only "each client called" is required: the counts below are what is checked.
  EXPECT_GE(n(j, "requests"), 2u);
  EXPECT_GT(n(j, "ok"), 0u);
  // Plans and checks before the first frame are "not ready": refused, not lost or failed.
  EXPECT_EQ(n(j, "ok") + n(j, "not_ready"), n(j, "requests"));
  EXPECT_EQ(n(j, "lost"), 0u);
  EXPECT_EQ(n(j, "crossed"), 0u);
  EXPECT_EQ(n(j, "failed"), 0u);
  EXPECT_FALSE(j["rss_kb"].empty());
}

// The server SIGKILLed and restarted twice while the clients call: every call is answered (by the
// restarted server, if it was in flight: requests live as long as their caller waits), none is
// crossed.
TEST(SoakTool, ServerRestartsLoseNoCallAndCrossNone) {
  const auto j = runSoak(occ4d::testing::domains::kSoakFaults,
                         {"--clients", "2", "--rate", "5", "--duration", "12", "--restart-server-every", "4",
                          "--timeout-ms", "30000"},
                         "soak_faults");
  ASSERT_TRUE(j.is_object());
  EXPECT_GE(n(j, "server_restarts"), 2u);
  // How many calls fit in 12 s depends on how fast the restarted server comes up (6 on a loaded
  // CI machine, ~60 on a quiet one): each client called, and none was lost, crossed or failed.
  EXPECT_GE(n(j, "requests"), 2u);
  EXPECT_GT(n(j, "ok"), 0u);
  EXPECT_EQ(n(j, "lost"), 0u);
  EXPECT_EQ(n(j, "crossed"), 0u);
  EXPECT_EQ(n(j, "failed"), 0u);
  EXPECT_EQ(n(j, "ok") + n(j, "not_ready") + n(j, "no_server"), n(j, "requests"));
}
