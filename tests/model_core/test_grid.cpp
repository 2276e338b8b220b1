#include <gtest/gtest.h>

#include "occ4d/model/classes.hpp"
#include "occ4d/model/grid.hpp"

using namespace occ4d;

class GridTest : public ::testing::TestWithParam<GridSpec> {};

TEST_P(GridTest, IndexRoundTripsThroughCellAndCenter) {
  const GridSpec g = GetParam();
  for (uint32_t idx :
       {0u, 1u, uint32_t(g.dims.z()), uint32_t(g.numVoxels() / 2), uint32_t(g.numVoxels() - 1)}) {
    const Eigen::Vector3i c = g.cellOfIndex(idx);
    EXPECT_TRUE(g.containsCell(c));
    EXPECT_EQ(g.linearIndex(c), idx);
    ASSERT_TRUE(g.indexOf(g.centerOfIndex(idx)).has_value());
    EXPECT_EQ(*g.indexOf(g.centerOfIndex(idx)), idx);
  }
}

TEST_P(GridTest, ExtentIsCam4DOccs) {
  const GridSpec g = GetParam();
  EXPECT_NEAR(g.maxCorner().x(), 51.2f, 1e-3f);
  EXPECT_NEAR(g.maxCorner().y(), 51.2f, 1e-3f);
  EXPECT_NEAR(g.maxCorner().z(), 3.0f, 1e-3f);
  EXPECT_FALSE(g.indexOf({51.2f, 0.f, 0.f}).has_value());  // half-open upper bound
  EXPECT_TRUE(g.indexOf({-51.2f, 0.f, -5.f}).has_value());
  EXPECT_TRUE(g.isValid().ok());
}

INSTANTIATE_TEST_SUITE_P(BothGrids, GridTest, ::testing::Values(GridSpec::coarse(), GridSpec::fine()));

TEST(Grid, IndexIsNumpyCOrderOverXYZ) {
  const GridSpec g = GridSpec::coarse();
  // np.ravel_multi_index((3, 5, 7), (200, 200, 16)) == (3*200 + 5)*16 + 7 == 9687
  EXPECT_EQ(g.linearIndex({3, 5, 7}), 9687u);
}

TEST(Grid, RejectsBadSpecsWithReason) {
  GridSpec g;
  g.voxel_size.x() = 0;
  std::string why;
  why = g.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("voxel_size"), std::string::npos);
  g = GridSpec{};
  g.dims = {100000, 100000, 100};
  why = g.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("uint32"), std::string::npos);
}

TEST(Classes, GroupsAreThePapers) {
  int gmo = 0, gso = 0;
  for (int c = 0; c < kNumClasses; ++c) {
    gmo += isMovableClass(c);
    gso += isStaticClass(c);
  }
  EXPECT_EQ(gmo, 8);
  EXPECT_EQ(gso, 8);
  EXPECT_FALSE(isStaticClass(0));
  EXPECT_EQ(className(11), "driveable_surface");
  EXPECT_EQ(classFromName("pedestrian"), 7);
}
