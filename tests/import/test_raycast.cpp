// Ray casting for the visibility mask on hand-checked cases.
#include <gtest/gtest.h>

#include "occ4d/import/raycast.hpp"

using namespace occ4d;
using namespace occ4d::import;

namespace {

GridSpec small() {
  GridSpec g;
  g.origin = {0, 0, 0};
  g.voxel_size = {1, 1, 1};
  g.dims = {10, 6, 4};
  return g;
}

std::vector<uint32_t> marked(const GridSpec& g, const std::vector<uint8_t>& seen) {
  std::vector<uint32_t> out;
  for (size_t i = 0; i < seen.size(); ++i)
    if (seen[i]) out.push_back(uint32_t(i));
  (void)g;
  return out;
}

}  // namespace

TEST(Raycast, AxisRayMarksEveryCellUpToAndWithTheReturn) {
  const GridSpec g = small();
  std::vector<uint8_t> seen(size_t(g.numVoxels()), 0);
  castRay(g, {0.5, 2.5, 1.5}, {6.5, 2.5, 1.5}, seen);
  std::vector<uint32_t> want;
  for (int x = 0; x <= 6; ++x) want.push_back(g.linearIndex({x, 2, 1}));
  EXPECT_EQ(marked(g, seen), want);  // cells 7..9 behind the return stay unobserved
}

TEST(Raycast, DiagonalRayCrossesOnlyTheCellsItPassesThrough) {
  const GridSpec g = small();
  std::vector<uint8_t> seen(size_t(g.numVoxels()), 0);
  castRay(g, {0.5, 0.2, 0.5}, {3.5, 1.7, 0.5}, seen);
  // y = 0.2 + 0.5 (x - 0.5): crosses y = 1 at x = 2.1.
  const std::vector<uint32_t> want = {g.linearIndex({0, 0, 0}), g.linearIndex({1, 0, 0}),
                                      g.linearIndex({2, 0, 0}), g.linearIndex({2, 1, 0}),
                                      g.linearIndex({3, 1, 0})};
  std::vector<uint32_t> sorted = want;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(marked(g, seen), sorted);
}

TEST(Raycast, SegmentsOutsideTheGridAreClipped) {
  const GridSpec g = small();
  std::vector<uint8_t> seen(size_t(g.numVoxels()), 0);
  // From outside (x < 0) to beyond the far side: the whole row, no wrap-around.
  castRay(g, {-5.0, 3.5, 2.5}, {25.0, 3.5, 2.5}, seen);
  std::vector<uint32_t> want;
  for (int x = 0; x < 10; ++x) want.push_back(g.linearIndex({x, 3, 2}));
  EXPECT_EQ(marked(g, seen), want);
  // Entirely outside: nothing.
  std::vector<uint8_t> none(size_t(g.numVoxels()), 0);
  castRay(g, {-5.0, 3.5, 7.5}, {25.0, 3.5, 7.5}, none);
  EXPECT_TRUE(marked(g, none).empty());
}

TEST(Raycast, PackedMaskIsLsbFirstByLinearIndex) {
  std::vector<uint8_t> seen(20, 0);
  seen[0] = seen[9] = seen[19] = 1;
  const std::vector<uint8_t> m = packMask(seen);
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0], 0x01);
  EXPECT_EQ(m[1], 0x02);
  EXPECT_EQ(m[2], 0x08);
}
