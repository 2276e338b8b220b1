// client::setCostWeight: the one name table the CLI's --weights and Python's plan(weights=) use.

#include <gtest/gtest.h>

#include <limits>
#include <type_traits>

#include "occ4d/client/types.hpp"
#include "occ4d/planner/params.hpp"

namespace occ4d::client {
namespace {

// One definition of the weights: what the client sends is what the planner scores with, so a
// weight added to one is in the other (or this fails to compile).
static_assert(std::is_same_v<CostWeights, planner::CostWeights>);
static_assert(std::is_same_v<CostWeights, occ4d::CostWeights>);

TEST(CostWeights, ValidationNamesEveryBadWeight) {
  CostWeights w;
  EXPECT_TRUE(w.isValid().ok());
  w.road = -1.0;
  w.progress = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(w.isValid().message,
            "weight road must be finite and >= 0; weight progress must be finite and >= 0");
}

TEST(CostWeights, EveryNameSetsItsOwnWeightOnly) {
  const CostWeights reference;
  double CostWeights::*const fields[] = {&CostWeights::safety, &CostWeights::headway, &CostWeights::road,
                                         &CostWeights::volume, &CostWeights::comfort, &CostWeights::progress};
  const char* const names[] = {"safety", "headway", "road", "volume", "comfort", "progress"};
  for (size_t i = 0; i < 6; ++i) {
    CostWeights w;
    ASSERT_TRUE(setCostWeight(w, names[i], 42.5)) << names[i];
    for (size_t j = 0; j < 6; ++j)
      EXPECT_DOUBLE_EQ(w.*fields[j], i == j ? 42.5 : reference.*fields[j])
          << names[i] << " touched field " << j;
  }
}

TEST(CostWeights, UnknownNamesAreRefusedAndLeaveTheWeightsAlone) {
  CostWeights w;
  for (const char* bad : {"", "Safety", "safety ", "total", "collision"}) {
    EXPECT_FALSE(setCostWeight(w, bad, 1.0)) << "'" << bad << "'";
  }
  const CostWeights reference;
  EXPECT_DOUBLE_EQ(w.safety, reference.safety);
  EXPECT_DOUBLE_EQ(w.progress, reference.progress);
  EXPECT_EQ(costWeightNameList(), "safety, headway, road, volume, comfort, progress");
}

}  // namespace
}  // namespace occ4d::client
