// occ4d-scene as a user runs it, against a real occ4d-server: it waits for the server's verdict
// on every frame it published and says what the server did. Run twice on one server, the second
// run's frames go back in time for their source: the server refuses them as time_backwards, and
// occ4d-scene must say so and exit non-zero (issue 28: it printed "published" and exited 0).

#include <gtest/gtest.h>

#include <string>

#include "process.hpp"
#include "test_domains.hpp"

using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {

constexpr int kDomain = occ4d::testing::domains::kSceneVerdicts;

/// Runs occ4d-scene to its end; returns its exit code, its output in `out`.
int runScene(const std::vector<std::string>& extra, std::string* out) {
  std::vector<std::string> argv = {
      OCC4D_SCENE_EXE, "--domain", std::to_string(kDomain), "--frames", "3", "--rate", "0", "--horizon", "2"};
  argv.insert(argv.end(), extra.begin(), extra.end());
  ChildProcess scene(argv);
  const int rc = scene.wait(300s);
  *out = scene.output();
  return rc;
}

TEST(SceneTool, ReportsTheServersVerdictsAndFailsOnRefusal) {
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomain), "--log-level", "info", "--set",
                       "forecaster=none"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();

  std::string first;
  EXPECT_EQ(runScene({}, &first), 0) << first;
  EXPECT_NE(first.find("the server accepted 3 of 3 frames, refused 0"), std::string::npos) << first;
  EXPECT_EQ(first.find("refused oracle frame"), std::string::npos) << first;

  // The same source, the same stamps again: back in time for the server.
  std::string second;
  EXPECT_EQ(runScene({}, &second), 2) << second;
  EXPECT_NE(second.find("the server refused oracle frame 1 (sequence 0, t = 0.00 s): time_backwards: "),
            std::string::npos)
      << second;
  // t = 1.00 equals the source's last accepted stamp, not older: the server takes it again.
  EXPECT_NE(second.find("the server refused oracle frame 2 (sequence 1, t = 0.50 s): time_backwards: "),
            std::string::npos)
      << second;
  EXPECT_NE(second.find("the server accepted 1 of 3 frames, refused 2"), std::string::npos) << second;

  // A new source id is a new clock: accepted again (the refusal was about time, not the tool).
  std::string third;
  EXPECT_EQ(runScene({"--source", "another-scene", "--start", "1.5"}, &third), 0) << third;
  EXPECT_NE(third.find("the server accepted 3 of 3 frames"), std::string::npos) << third;
}

TEST(SceneTool, RefusesANonPositiveVerdictTimeout) {
  std::string out;
  EXPECT_NE(runScene({"--verdict-timeout", "0"}, &out), 0) << out;
  EXPECT_NE(out.find("verdict-timeout"), std::string::npos) << out;
}

}  // namespace
