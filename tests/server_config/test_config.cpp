#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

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

TEST(Config, PlanSamplerIsAProfileName) {
  ServerConfig c;
  std::string why;
  why = applyOverride("plan_sampler=ego-speed", &c).message;
  ASSERT_TRUE(why.empty()) << why;
  why = c.isValid().message;
  EXPECT_TRUE(why.empty()) << why;
  why = applyOverride("plan_sampler=fast", &c).message;
  ASSERT_TRUE(why.empty()) << why;
  why = c.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("plan_sampler must be reference or ego-speed (got 'fast')"), std::string::npos) << why;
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
