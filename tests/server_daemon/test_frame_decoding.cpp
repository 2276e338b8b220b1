// The ingest thread converts frame after frame into one ForecastFrame (transport::toModel into a
// frame whose vectors keep their capacity): what it leaves there must be exactly the fresh
// conversion of the new frame, whatever the previous frame was (more or fewer steps, voxels, a
// mask or none).

#include <gtest/gtest.h>

#include "occ4d/transport/convert.hpp"

using namespace occ4d;

namespace {

ForecastFrame frameOf(uint32_t steps, uint32_t voxels, bool masked, uint64_t seq) {
  ForecastFrame f;
  f.source_id = "src-" + std::to_string(seq);
  f.sequence = seq;
  f.stamp = 0.5 * double(seq);
  f.dt = 0.5;
  f.grid = GridSpec::coarse();
  f.T_world_ego.translation() = Eigen::Vector3d(double(seq), 2.0, 0.0);
  for (uint32_t j = 0; j < steps; ++j) {
    ForecastStep s;
    s.j = j;
    s.occupancy.free_probability = 0.1f + 0.01f * float(j);
    for (uint32_t i = 0; i < voxels; ++i)
      s.occupancy.voxels.push_back({i * 7 + j, uint8_t(1 + (i + seq) % 16), 0.5f + 0.001f * float(i % 400),
                                    Eigen::Vector3f(float(i), -float(j), float(seq))});
    if (masked) s.occupancy.observed_mask.assign((f.grid.numVoxels() + 7) / 8, uint8_t(0x5a + j));
    f.steps.push_back(std::move(s));
  }
  return f;
}

void expectSame(const ForecastFrame& a, const ForecastFrame& b) {
  EXPECT_EQ(a.source_id, b.source_id);
  EXPECT_EQ(a.sequence, b.sequence);
  EXPECT_EQ(a.stamp, b.stamp);
  EXPECT_EQ(a.dt, b.dt);
  EXPECT_TRUE(a.T_world_ego.isApprox(b.T_world_ego, 0.0));
  EXPECT_EQ(a.grid.dims, b.grid.dims);
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (size_t s = 0; s < a.steps.size(); ++s) {
    const OccupancyGrid &x = a.steps[s].occupancy, &y = b.steps[s].occupancy;
    EXPECT_EQ(a.steps[s].j, b.steps[s].j);
    EXPECT_EQ(x.free_probability, y.free_probability);
    EXPECT_EQ(x.observed_mask, y.observed_mask);
    ASSERT_EQ(x.voxels.size(), y.voxels.size());
    for (size_t i = 0; i < x.voxels.size(); ++i) {
      EXPECT_EQ(x.voxels[i].index, y.voxels[i].index);
      EXPECT_EQ(x.voxels[i].cls, y.voxels[i].cls);
      EXPECT_EQ(x.voxels[i].probability, y.voxels[i].probability);
      EXPECT_EQ(x.voxels[i].flow, y.voxels[i].flow);
    }
  }
}

}  // namespace

TEST(FrameDecoding, ConvertingIntoAReusedFrameEqualsAFreshConversion) {
  ForecastFrame reused;
  // Large, then fewer steps and voxels without a mask, then more steps than ever, then empty.
  const ForecastFrame frames[] = {frameOf(5, 3000, true, 1), frameOf(2, 40, false, 2),
                                  frameOf(7, 5000, true, 3), frameOf(3, 10, true, 4),
                                  frameOf(0, 0, false, 5),   frameOf(4, 100, false, 6)};
  for (const ForecastFrame& f : frames) {
    const transport::ForecastFrameSample sample(f);
    transport::toModel(*sample.sample(), &reused);
    expectSame(reused, transport::toModel(*sample.sample()));
    expectSame(reused, f);
  }
}
