// The README "Bad input" table of frame bounds is generated from FrameLimits' defaults: this
// keeps it true when a bound changes.

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "occ4d/model/validation.hpp"

TEST(LimitsReference, ReadmeTableMatchesTheCode) {
  std::ifstream in(OCC4D_README);
  ASSERT_TRUE(in) << "cannot read " << OCC4D_README;
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string readme = ss.str();
  const std::string begin = "<!-- frame-limits:begin -->\n", end = "<!-- frame-limits:end -->";
  const size_t b = readme.find(begin), e = readme.find(end);
  ASSERT_NE(b, std::string::npos);
  ASSERT_NE(e, std::string::npos);
  const std::string table = readme.substr(b + begin.size(), e - b - begin.size());
  EXPECT_EQ(table, occ4d::limitsReferenceMarkdown()) << "paste this into README.md:\n"
                                                     << occ4d::limitsReferenceMarkdown();
}
