#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <sstream>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/forecast/kinematic.hpp"
#include "occ4d/planner/params.hpp"
#include "occ4d/server/config.hpp"

using namespace occ4d::server;

namespace {
std::string writeTemp(const std::string& name, const std::string& text) {
  // Per process: /tmp/ is every user's, and another user's file of the same name stays unwritable.
  const std::string path = ::testing::TempDir() + "occ4d_" + std::to_string(::getpid()) + "_" + name;
  std::ofstream(path) << text;
  return path;
}
}  // namespace

TEST(Config, DefaultsAreValid) {
  ServerConfig c;
  std::string why;
  why = c.isValid().message;
  EXPECT_TRUE(why.empty()) << why;
}

TEST(Config, YamlNestedAndDottedKeysOverrideDefaults) {
  ServerConfig c;
  std::string why;
  why = loadConfigFile(writeTemp("a.yaml", "map:\n  resolution: 0.5\nfusion.forgetting: 0.9\ndomain_id: 7\n"),
                       &c)
            .message;
  ASSERT_TRUE(why.empty()) << why;
  EXPECT_DOUBLE_EQ(c.map.resolution, 0.5);
  EXPECT_DOUBLE_EQ(c.map.fusion.forgetting, 0.9);
  EXPECT_EQ(c.domain_id, 7);
  why = applyOverride("map.layer_dt=0.25", &c).message;
  EXPECT_TRUE(why.empty()) << why;
  EXPECT_DOUBLE_EQ(c.map.layer_dt, 0.25);
}

TEST(Config, UnknownKeysAndBadValuesSayWhat) {
  ServerConfig c;
  std::string why;
  why = loadConfigFile(writeTemp("b.yaml", "map:\n  resolutoin: 0.5\n"), &c).message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("map.resolutoin"), std::string::npos) << why;
  why = applyOverride("map.resolution=fast", &c).message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("number"), std::string::npos) << why;
  why = applyOverride("no_equals_sign", &c).message;
  EXPECT_FALSE(why.empty());
  c.map.fusion.forgetting = 2.0;
  why = c.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("forgetting"), std::string::npos);
}

TEST(Config, PlanSamplerIsAProfileNameOrEmpty) {
  ServerConfig c;
  EXPECT_EQ(c.plan_sampler, "") << "by default the planner's own sampler";
  std::string why;
  for (const char* name : {"ego-speed", "reference", ""}) {
    why = applyOverride(std::string("plan_sampler=") + name, &c).message;
    ASSERT_TRUE(why.empty()) << why;
    why = c.isValid().message;
    EXPECT_TRUE(why.empty()) << name << ": " << why;
  }
  why = applyOverride("plan_sampler=fast", &c).message;
  ASSERT_TRUE(why.empty()) << why;
  why = c.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("plan_sampler must be reference, ego-speed or empty for the planner's own (got 'fast')"),
            std::string::npos)
      << why;
}

TEST(Config, PlannerIsAProfileNameDefaultingToThePlannerLibrarys) {
  EXPECT_EQ(ServerConfig{}.planner,
            std::string(occ4d::planner::plannerProfileName(occ4d::planner::kDefaultPlannerProfile)));
  for (const char* name : {"learned", "ego-speed", "reference"}) {
    ServerConfig c;
    std::string why = applyOverride(std::string("planner=") + name, &c).message;
    ASSERT_TRUE(why.empty()) << why;
    why = c.isValid().message;
    EXPECT_TRUE(why.empty()) << name << ": " << why;
    EXPECT_EQ(plannerDescription(c), name);
  }
  ServerConfig c;
  std::string why = applyOverride("planner=learnt", &c).message;
  ASSERT_TRUE(why.empty()) << why;
  why = c.isValid().message;
  EXPECT_NE(why.find("planner must be learned, ego-speed or reference (got 'learnt')"), std::string::npos)
      << why;
  // The sampler override is named only when it changes the planner's sampler.
  c.planner = "learned";
  c.plan_sampler = "ego-speed";
  EXPECT_EQ(plannerDescription(c), "learned");
  c.plan_sampler = "reference";
  EXPECT_EQ(plannerDescription(c), "learned, reference sampler");
  c.planner = "reference";
  EXPECT_EQ(plannerDescription(c), "reference");
}

TEST(Config, PlanUnknownRoadCostIsAFraction) {
  ServerConfig c;
  EXPECT_DOUBLE_EQ(c.plan_unknown_road_cost, occ4d::planner::PlannerParams{}.unknown_road_cost);
  std::string why = applyOverride("plan_unknown_road_cost=1", &c).message;
  ASSERT_TRUE(why.empty()) << why;
  EXPECT_TRUE(c.isValid().ok());
  why = applyOverride("plan_unknown_road_cost=1.5", &c).message;
  ASSERT_TRUE(why.empty()) << why;
  why = c.isValid().message;
  EXPECT_NE(why.find("plan_unknown_road_cost must be in [0, 1] (got 1.5)"), std::string::npos) << why;
}

TEST(Config, ForecasterIsANameTheServerKnows) {
  for (const char* name : {"kinematic", "static", "learned", "learned-net", "none"}) {
    ServerConfig c;
    std::string why;
    why = applyOverride(std::string("forecaster=") + name, &c).message;
    ASSERT_TRUE(why.empty()) << why;
    why = c.isValid().message;
    EXPECT_TRUE(why.empty()) << name << ": " << why;
  }
  ServerConfig c;
  std::string why;
  why = applyOverride("forecaster=learnt", &c).message;
  ASSERT_TRUE(why.empty()) << why;
  why = c.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("forecaster must be kinematic, learned, learned-net, static or none (got 'learnt')"),
            std::string::npos)
      << why;
}

// The config takes any forecaster registered with forecast::registerForecaster, not a fixed list
// (issue 27 item 4: a registered forecaster was refused as "forecaster must be kinematic, ...").
TEST(Config, AnyRegisteredForecasterIsAccepted) {
  ServerConfig c;
  c.forecaster = "my-world-model";
  EXPECT_NE(c.isValid().message.find("forecaster must be"), std::string::npos);
  occ4d::forecast::registerForecaster("my-world-model",
                                      []() -> occ4d::StatusOr<std::unique_ptr<occ4d::forecast::Forecaster>> {
                                        return std::unique_ptr<occ4d::forecast::Forecaster>(
                                            std::make_unique<occ4d::forecast::KinematicForecaster>());
                                      });
  EXPECT_TRUE(c.isValid().ok()) << c.isValid().message;
}

// docs/CONFIGURATION.md must hold the table the code generates (occ4d-server --config-reference).
TEST(Config, ConfigurationDocTableMatchesTheCode) {
  std::ifstream in(std::string(OCC4D_SOURCE_DIR) + "/docs/CONFIGURATION.md");
  ASSERT_TRUE(in) << "docs/CONFIGURATION.md not found";
  std::stringstream readme;
  readme << in.rdbuf();
  std::istringstream table(configReferenceMarkdown());
  std::string line;
  while (std::getline(table, line))
    EXPECT_NE(readme.str().find(line), std::string::npos)
        << "docs/CONFIGURATION.md lacks config row: " << line;
}

// Issue 30 C3 (hostile corpus): a YAML alias that refers to the map holding it made the key
// walk recurse without end (a stack overflow in `--config y.yaml --print-config`). Aliases,
// nesting and the number of values a file expands to are bounded, with the key path named.
TEST(Config, SelfReferencingAliasesAndDeepNestingAreRefused) {
  ServerConfig c;
  std::string why = loadConfigFile(writeTemp("alias.yaml", "a: &x\n  b: *x\n"), &c).message;
  EXPECT_NE(why.find("nested deeper than"), std::string::npos) << why;
  EXPECT_NE(why.find("a.b.b"), std::string::npos) << why;
  // A self-referencing sequence is a value no key takes (each key takes one scalar).
  why = loadConfigFile(writeTemp("alias_seq.yaml", "domain_id: &y [1, *y]\n"), &c).message;
  EXPECT_NE(why.find("domain_id: expected one value, got a sequence"), std::string::npos) << why;
  // Exponential expansion ("billion laughs"): five levels of ten aliases, 11 111 values.
  std::string laughs = "l0: &l0 {v: 1}\n";
  for (int i = 1; i <= 4; ++i) {
    laughs += "l" + std::to_string(i) + ": &l" + std::to_string(i) + " {";
    for (int k = 0; k < 10; ++k)
      laughs += (k ? ", " : "") + std::string("k") + std::to_string(k) + ": *l" + std::to_string(i - 1);
    laughs += "}\n";
  }
  why = loadConfigFile(writeTemp("laughs.yaml", laughs), &c).message;
  EXPECT_NE(why.find("more than 4096 values"), std::string::npos) << why;
  // A key that is not a plain name.
  why = loadConfigFile(writeTemp("mapkey.yaml", "? {a: 1}\n: 2\n"), &c).message;
  EXPECT_NE(why.find("not a plain name"), std::string::npos) << why;
  // An alias to a plain value is fine.
  why = loadConfigFile(writeTemp("alias_ok.yaml", "query_threads: &n 3\nplan_threads: *n\n"), &c).message;
  EXPECT_TRUE(why.empty()) << why;
  EXPECT_EQ(c.query_threads, 3);
  EXPECT_EQ(c.plan_threads, 3);
}

// Issue 30 H2 (hostile corpus): values accepted at startup that then hung or spun the server:
// a lease of INT_MAX with a heartbeat of 2e9 (2 * heartbeat overflowed int, so the lease check
// passed; SIGTERM hung), persist.interval_s=1e300 (a core busy forever: the wait overflowed),
// auto_export_period_s=1e300 (exports without pause). Every duration, period and size key is
// checked against its range at startup; the message names the key, the range and the value.
TEST(Config, DurationsPeriodsAndSizesOutsideTheirRangeAreRefusedWithTheRange) {
  struct Case {
    std::vector<std::string> set;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {{"failover.heartbeat_ms=2000000000", "failover.lease_ms=2147483647"},
       "failover.heartbeat_ms must be in [10, 60000] ms (got 2000000000)"},
      {{"failover.lease_ms=2147483647"},
       "failover.lease_ms must be in [200, 600000] ms (at least 2 * failover.heartbeat_ms) (got 2147483647)"},
      {{"failover.lease_ms=150"},
       "failover.lease_ms must be in [200, 600000] ms (at least 2 * failover.heartbeat_ms) (got 150)"},
      {{"persist.interval_s=1e300"}, "persist.interval_s must be in [0.1, 86400] s (got 1e+300)"},
      {{"persist.interval_s=0"}, "persist.interval_s must be in [0.1, 86400] s (got 0)"},
      {{"auto_export_period_s=1e300"},
       "auto_export_period_s must be 0 (off) or in [0.5, 86400] s (got 1e+300)"},
      {{"auto_export_period_s=0.001"},
       "auto_export_period_s must be 0 (off) or in [0.5, 86400] s (got 0.001)"},
      {{"status_log_period_s=1e300"},
       "status_log_period_s must be 0 (never) or in [0.1, 86400] s (got 1e+300)"},
      {{"status_log_period_s=-1"}, "status_log_period_s must be 0 (never) or in [0.1, 86400] s (got -1)"},
      {{"persist.max_snapshot_mb=0"}, "persist.max_snapshot_mb must be in [1, 1048576] MB (got 0)"},
      {{"map.layer_dt=1e-300"}, "map.layer_dt must be in [0.001, 3600] s (got 1e-300)"},
      {{"map.history_s=1e300"}, "map.history_s must be in [0, 86400] s (got 1e+300)"},
      {{"map.max_coverages_per_layer=100000000"},
       "map.max_coverages_per_layer must be in [1, 4096] (got 100000000)"},
      {{"map.fusion_threads=1000"}, "map.fusion_threads must be in [1, 64] (got 1000)"},
      {{"limits.max_steps=1000000"}, "limits.max_steps must be in [2, 64] (got 1000000)"},
      {{"limits.max_voxels_per_step=0"}, "limits.max_voxels_per_step must be in [1, 16777216] (got 0)"},
      {{"limits.max_total_voxels=99999999999"},
       "limits.max_total_voxels must be in [1, 268435456] (got 99999999999)"},
      {{"requests.max_points=0"}, "requests.max_points must be in [1, 10000000] (got 0)"},
      {{"requests.max_flow_point_seconds=1e300"},
       "requests.max_flow_point_seconds must be in [0, 1000000000] s (got 1e+300)"},
      {{"requests.max_box_voxels=4000000000"},
       "requests.max_box_voxels must be in [1, 100000000] (got 4000000000)"},
      {{"requests.max_trajectories=100000"}, "requests.max_trajectories must be in [1, 4096] (got 100000)"},
      {{"requests.max_check_waypoints=1"}, "requests.max_check_waypoints must be in [2, 1000000] (got 1)"},
      {{"requests.max_horizon_steps=0"}, "requests.max_horizon_steps must be in [1, 64] (got 0)"},
      {{"requests.max_rollout_steps=100000"}, "requests.max_rollout_steps must be in [1, 1000] (got 100000)"},
      {{"requests.max_top_k=0"}, "requests.max_top_k must be in [1, 1024] (got 0)"},
      {{"requests.max_render_pixels=1e300"},
       "requests.max_render_pixels must be in [256, 268435456] (got 1e+300)"},
      {{"requests.export_max_disk_mb=1e300"},
       "requests.export_max_disk_mb must be in [0, 16777216] MB (0 = no bound) (got 1e+300)"},
  };
  for (const Case& k : cases) {
    ServerConfig c;
    for (const std::string& s : k.set) {
      const std::string why = applyOverride(s, &c).message;
      ASSERT_TRUE(why.empty()) << s << ": " << why;
    }
    const std::string why = c.isValid().message;
    EXPECT_NE(why.find(k.expected), std::string::npos) << k.set[0] << "\n  got: " << why;
  }
  // The bounds themselves are accepted.
  ServerConfig c;
  for (const char* s : {"failover.heartbeat_ms=60000", "failover.lease_ms=600000", "persist.interval_s=86400",
                        "auto_export_period_s=0.5", "status_log_period_s=0", "map.history_s=0",
                        "limits.max_steps=64", "requests.export_max_disk_mb=0"})
    ASSERT_TRUE(applyOverride(s, &c).ok()) << s;
  const std::string why = c.isValid().message;
  EXPECT_TRUE(why.empty()) << why;
}

// Issue 30 F1-F3: the failover group's members are fixed by configuration (failover.members,
// alike on every member); this member is failover.id. A list that does not parse, an id outside
// the list, and ids that could carry control characters into logs are config errors.
TEST(Config, FailoverMembersAreAFixedListThatNamesThisMember) {
  const auto members = parseFailoverMembers("primary=2, standby-1.b_x=1");
  ASSERT_TRUE(members.ok()) << members.status().message;
  EXPECT_EQ(*members, (std::map<std::string, int>{{"primary", 2}, {"standby-1.b_x", 1}}));
  for (const char* bad : {"", "a", "a=", "a=0", "a=-1", "a=1000001", "a=1,a=2", "=1", "a b=1", "a=1,,b=2",
                          "a=1x", "a=2147483648", "a\x1b[31m=1", "a\n=1"})
    EXPECT_FALSE(parseFailoverMembers(bad).ok()) << bad;
  EXPECT_FALSE(parseFailoverMembers(std::string(kMaxFailoverIdLength + 1, 'a') + "=1").ok());
  EXPECT_TRUE(parseFailoverMembers(std::string(kMaxFailoverIdLength, 'a') + "=1").ok());

  ServerConfig c;
  EXPECT_TRUE(c.isValid().ok()) << "no group by default";
  ASSERT_TRUE(applyOverride("failover.members=a=2,b=1", &c).ok());
  EXPECT_NE(c.isValid().message.find("failover.id must name one of failover.members (got '')"),
            std::string::npos)
      << c.isValid().message;
  ASSERT_TRUE(applyOverride("failover.id=c", &c).ok());
  EXPECT_NE(c.isValid().message.find("failover.id must name one of failover.members (got 'c')"),
            std::string::npos)
      << c.isValid().message;
  ASSERT_TRUE(applyOverride("failover.id=b", &c).ok());
  EXPECT_TRUE(c.isValid().ok()) << c.isValid().message;
  ServerConfig no_list;
  ASSERT_TRUE(applyOverride("failover.id=a", &no_list).ok());
  EXPECT_NE(no_list.isValid().message.find("failover.members must be id=priority"), std::string::npos)
      << no_list.isValid().message;
  // The old key is gone (a group needs its list now): refused, not silently ignored.
  EXPECT_FALSE(applyOverride("failover.priority=2", &c).ok());

  // What goes into a log line: printable, escaped, bounded.
  EXPECT_EQ(printableFailoverId("a\nb\x1b[31m'\\"), "a\\x0ab\\x1b[31m\\x27\\x5c");
  const std::string shown = printableFailoverId(std::string(4096, 'x'));
  EXPECT_EQ(shown, std::string(kMaxFailoverIdLength, 'x') + "...");
}
