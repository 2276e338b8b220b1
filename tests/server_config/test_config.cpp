#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "occ4d/planner/params.hpp"
#include "occ4d/server/config.hpp"

using namespace occ4d::server;

namespace {
std::string writeTemp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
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
  EXPECT_NE(why.find("forecaster must be kinematic, static, learned, learned-net or none (got 'learnt')"),
            std::string::npos)
      << why;
}

// The README's config reference must be the table the code generates (occ4d-server --config-reference).
TEST(Config, ReadmeTableMatchesTheCode) {
  std::ifstream in(std::string(OCC4D_SOURCE_DIR) + "/README.md");
  ASSERT_TRUE(in) << "README.md not found";
  std::stringstream readme;
  readme << in.rdbuf();
  std::istringstream table(configReferenceMarkdown());
  std::string line;
  while (std::getline(table, line))
    EXPECT_NE(readme.str().find(line), std::string::npos) << "README lacks config row: " << line;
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
