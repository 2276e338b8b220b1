// The docs/PROTOCOL.md "Bad input" table of frame bounds is generated from FrameLimits' defaults: this
// keeps it true when a bound changes.

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "occ4d/model/validation.hpp"

TEST(LimitsReference, ProtocolDocTableMatchesTheCode) {
  std::ifstream in(OCC4D_PROTOCOL_DOC);
  ASSERT_TRUE(in) << "cannot read " << OCC4D_PROTOCOL_DOC;
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string doc = ss.str();
  const std::string begin = "<!-- frame-limits:begin -->\n", end = "<!-- frame-limits:end -->";
  const size_t b = doc.find(begin), e = doc.find(end);
  ASSERT_NE(b, std::string::npos);
  ASSERT_NE(e, std::string::npos);
  const std::string table = doc.substr(b + begin.size(), e - b - begin.size());
  EXPECT_EQ(table, occ4d::limitsReferenceMarkdown()) << "paste this into docs/PROTOCOL.md:\n"
                                                     << occ4d::limitsReferenceMarkdown();
}
