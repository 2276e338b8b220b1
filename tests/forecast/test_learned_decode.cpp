// The learned forecaster's decoding steps on their own (model/forecast/src/learned_decode.hpp),
// on hand-made network outputs: which requests it refuses, the present's columns (nearest class,
// object layers), steps past the network's horizon, a step's columns with their class and layers,
// flow linking, and the union with the kinematic forecaster's movers.
#include <gtest/gtest.h>

#include <map>
#include <set>

#include "learned_decode.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::forecast::learned {
namespace {

const GridSpec kGrid = GridSpec::coarse();

int col(int x, int y) { return x * L::kNy + y; }

VoxelReport voxel(int x, int y, int z, int cls, float p = 1.0f) {
  VoxelReport v;
  v.index = kGrid.linearIndex({x, y, z});
  v.cls = uint8_t(cls);
  v.probability = p;
  return v;
}

// A network output that emits nothing (logit -20 everywhere), layers [7, 10) by its own heads.
std::vector<float> silentOutput() {
  std::vector<float> out(size_t(L::kOutChannels) * kCols, 0.0f);
  for (int j = 1; j <= L::kSteps; ++j) {
    float* step = out.data() + size_t(j - 1) * L::kPerStep * kCols;
    std::fill_n(step, kCols, -20.0f);
    std::fill_n(step + 3 * kCols, kCols, 10.0f / L::kNz);
    std::fill_n(step + 4 * kCols, kCols, 7.0f / L::kNz);
  }
  return out;
}

// Sets step j's column (x, y): logit and flow (m).
void emit(std::vector<float>& out, int j, int x, int y, float logit, float fx = 0.0f, float fy = 0.0f) {
  float* step = out.data() + size_t(j - 1) * L::kPerStep * kCols;
  step[col(x, y)] = logit;
  step[kCols + col(x, y)] = fx / L::kFlowScale;
  step[2 * kCols + col(x, y)] = fy / L::kFlowScale;
}

std::set<int> columnsOf(const std::vector<VoxelReport>& voxels, bool movable) {
  std::set<int> cols;
  for (const VoxelReport& v : voxels)
    if (isMovableClass(v.cls) == movable) {
      const Eigen::Vector3i c = kGrid.cellOfIndex(v.index);
      cols.insert(col(c.x(), c.y()));
    }
  return cols;
}

TEST(LearnedDecode, RequestsOutsideTheTrainingSayWhy) {
  EXPECT_TRUE(checkTrainedRequest({4, 0.5}, kGrid).ok());
  EXPECT_TRUE(checkTrainedRequest({uint32_t(kMaxSteps), 0.5}, kGrid).ok());
  EXPECT_NE(checkTrainedRequest({4, 0.5}, GridSpec::fine()).message.find("GridSpec::coarse()"),
            std::string::npos);
  EXPECT_NE(checkTrainedRequest({uint32_t(kMaxSteps) + 1, 0.5}, kGrid).message.find("at most 8 steps"),
            std::string::npos);
  EXPECT_NE(checkTrainedRequest({4, 0.25}, kGrid).message.find("dt = 0.5 s"), std::string::npos);
}

TEST(LearnedDecode, PresentColumnsNameTheNearestClassAndTheObjectsLayers) {
  // A car over two touching columns (layers 3..5 and 4..8) and a pedestrian far off.
  std::vector<VoxelReport> present = {voxel(50, 50, 3, 4), voxel(50, 50, 5, 4),  voxel(51, 51, 4, 4),
                                      voxel(51, 51, 8, 4), voxel(150, 50, 6, 2), voxel(10, 10, 0, 11)};
  PresentColumns pc;
  pc.build(present, kGrid, true);
  EXPECT_EQ(pc.nearest_cls[size_t(col(53, 50))], 4);
  EXPECT_EQ(pc.nearest_cls[size_t(col(148, 50))], 2);
  EXPECT_EQ(pc.nearest_d[size_t(col(53, 50))], 3) << "4-connected steps from (50, 50)";
  EXPECT_EQ(pc.nearest_src[size_t(col(53, 50))], col(50, 50));
  int z0 = -1, z1 = -1;
  ASSERT_TRUE(pc.layersAt(col(53, 50), 6, z0, z1));
  EXPECT_EQ(z0, 3) << "the object's layers span both its columns";
  EXPECT_EQ(z1, 9);
  EXPECT_FALSE(pc.layersAt(col(53, 50), 2, z0, z1)) << "beyond the radius";
  // Without object heights no object ranges are built.
  pc.build(present, kGrid, false);
  EXPECT_TRUE(pc.obj_range.empty());
  EXPECT_EQ(pc.nearest_cls[size_t(col(53, 50))], 4);
}

TEST(LearnedDecode, PastTheHorizonAnObjectMovesByMinusItsMeanFlow) {
  std::vector<float> out = silentOutput();
  // An object of two columns at the last step whose flow points 1.024 m (2 columns) back in x.
  emit(out, L::kSteps, 100, 100, 5.0f, -1.024f, 0.0f);
  emit(out, L::kSteps, 101, 100, 5.0f, -1.024f, 0.0f);
  const NetworkOutput net{out};
  LearnedParams params;
  PastHorizonMotion motion;
  motion.build(net, params, kGrid, uint32_t(L::kSteps));
  EXPECT_TRUE(motion.motion.empty()) << "not needed within the horizon";
  motion.build(net, params, kGrid, uint32_t(L::kSteps) + 2);
  ASSERT_EQ(motion.motion.size(), 1u);
  EXPECT_EQ(motion.group[size_t(col(100, 100))], motion.group[size_t(col(101, 100))]);
  EXPECT_NEAR(motion.motion[0].x(), 2.0f, 1e-4f);
  EXPECT_NEAR(motion.motion[0].y(), 0.0f, 1e-4f);
  // Step kSteps + 2 places the object 4 columns on.
  std::vector<uint8_t> static_cell(size_t(kGrid.numVoxels()), 0);
  PresentColumns pc;
  pc.build({}, kGrid, true);
  OccupancyGrid occ;
  emitNetworkStep(occ, uint32_t(L::kSteps) + 2, net, {}, pc, motion, static_cell, kGrid, params);
  EXPECT_EQ(columnsOf(occ.voxels, true), (std::set<int>{col(104, 100), col(105, 100)}));
}

TEST(LearnedDecode, AStepsColumnsTakeTheClassAndLayersOfThePresentObject) {
  std::vector<float> out = silentOutput();
  // Step 1: a calibrated column (logit 5 - ln 10 -> p 0.94) whose flow leads back to a truck.
  emit(out, 1, 60, 60, 5.0f, -1.024f, 0.0f);
  emit(out, 1, 80, 80, 0.0f);  // p = 0.09 after calibration: below emit_threshold
  const NetworkOutput net{out};
  const std::vector<VoxelReport> present = {voxel(58, 60, 2, 9), voxel(58, 60, 11, 9), voxel(10, 10, 0, 11)};
  LearnedParams params;
  PresentColumns pc;
  pc.build(present, kGrid, params.object_heights);
  PastHorizonMotion motion;
  motion.build(net, params, kGrid, 4);
  std::vector<uint8_t> static_cell(size_t(kGrid.numVoxels()), 0);
  static_cell[kGrid.linearIndex({60, 60, 5})] = 1;  // a static voxel holds this cell
  OccupancyGrid occ;
  emitNetworkStep(occ, 1, net, present, pc, motion, static_cell, kGrid, params);
  EXPECT_EQ(columnsOf(occ.voxels, false), (std::set<int>{col(10, 10)})) << "static voxels first";
  std::set<int> layers;
  for (const VoxelReport& v : occ.voxels) {
    if (!isMovableClass(v.cls)) continue;
    EXPECT_EQ(v.cls, 9) << "the truck's class";
    EXPECT_NEAR(v.probability, sigmoid(5.0f - params.logit_offset), 1e-6f);
    EXPECT_FLOAT_EQ(v.flow.x(), -1.024f);
    layers.insert(kGrid.cellOfIndex(v.index).z());
  }
  std::set<int> expected;
  for (int z = 2; z <= 11; ++z)
    if (z != 5) expected.insert(z);
  EXPECT_EQ(layers, expected) << "the truck's layers 2..11, without the static cell";
  // Without object heights: the network's own layers [7, 10); nothing seen: a car.
  params.object_heights = false;
  pc.build({}, kGrid, false);
  occ.voxels.clear();
  emitNetworkStep(occ, 1, net, {}, pc, motion, static_cell, kGrid, params);
  layers.clear();
  for (const VoxelReport& v : occ.voxels) {
    EXPECT_EQ(v.cls, uint8_t(SemanticClass::kCar));
    layers.insert(kGrid.cellOfIndex(v.index).z());
  }
  EXPECT_EQ(layers, (std::set<int>{7, 8, 9}));
}

TEST(LearnedDecode, FlowIsLinkedToTheNearestColumnOfTheStepBefore) {
  const std::vector<VoxelReport> prev = {voxel(50, 50, 4, 4), voxel(50, 50, 9, 4), voxel(70, 50, 4, 4)};
  // Flow pointing 2 columns short of (50, 50); a voxel whose target is far from everything.
  VoxelReport near = voxel(55, 50, 8, 4);
  near.flow = {-3.0f * 0.512f, 0.0f, 0.0f};
  VoxelReport far = voxel(120, 50, 4, 4);
  far.flow = {0.0f, 0.0f, 0.0f};
  std::vector<VoxelReport> cur = {near, far};
  linkFlow(kGrid, prev, cur, 3);
  const Eigen::Vector3f to =
      kGrid.centerOfIndex(kGrid.linearIndex({50, 50, 9})) - kGrid.centerOfIndex(near.index);
  EXPECT_EQ(cur[0].flow, to) << "the nearest listed layer (9) to its own (8)";
  EXPECT_EQ(cur[1].flow, far.flow) << "nothing within the radius: its own flow";
  cur = {near};
  linkFlow(kGrid, prev, cur, 1);
  EXPECT_EQ(cur[0].flow, near.flow) << "two columns off with radius 1";
}

TEST(LearnedDecode, TheUnionAddsEveryKinematicMoverAndRaisesProbabilities) {
  LearnedParams params;
  ForecastResult out, kin;
  out.frame.steps.resize(2);
  kin.frame.steps.resize(2);
  out.frame.steps[0].occupancy.voxels = {voxel(1, 1, 1, 11)};
  kin.frame.steps[0].occupancy.voxels = {voxel(2, 2, 2, 11)};
  out.frame.steps[1].occupancy.voxels = {voxel(100, 100, 8, 4, 0.4f)};
  // Kinematic: the same cell more probable, a cell beside it, and one far off.
  kin.frame.steps[1].occupancy.voxels = {voxel(100, 100, 8, 4, 0.8f), voxel(101, 100, 8, 4, 0.7f),
                                         voxel(150, 150, 8, 4, 0.6f), voxel(30, 30, 0, 11)};
  ForecastResult merged = out;
  mergeKinematic(merged, kin, {}, kGrid, 1, params);
  EXPECT_EQ(merged.frame.steps[0].occupancy.voxels[0].index, kin.frame.steps[0].occupancy.voxels[0].index)
      << "the kinematic present";
  std::map<uint32_t, float> p;
  for (const VoxelReport& v : merged.frame.steps[1].occupancy.voxels) p[v.index] = v.probability;
  EXPECT_EQ(p.size(), 3u) << "its static voxels are not added";
  EXPECT_FLOAT_EQ(p[kGrid.linearIndex({100, 100, 8})], 0.8f);
  EXPECT_FLOAT_EQ(p[kGrid.linearIndex({101, 100, 8})], 0.7f);
  // Without the union: only far from the network's columns, and no probability raised.
  params.union_kinematic = false;
  params.present_from_kinematic = false;
  merged = out;
  mergeKinematic(merged, kin, {}, kGrid, 1, params);
  EXPECT_EQ(merged.frame.steps[0].occupancy.voxels[0].index, out.frame.steps[0].occupancy.voxels[0].index);
  p.clear();
  for (const VoxelReport& v : merged.frame.steps[1].occupancy.voxels) p[v.index] = v.probability;
  EXPECT_EQ(p.size(), 2u);
  EXPECT_FLOAT_EQ(p[kGrid.linearIndex({100, 100, 8})], 0.4f);
  EXPECT_FLOAT_EQ(p[kGrid.linearIndex({150, 150, 8})], 0.6f);
  // ... except where the present observes movable (a parked object persists).
  merged = out;
  mergeKinematic(merged, kin, {voxel(101, 100, 8, 4)}, kGrid, 1, params);
  EXPECT_EQ(merged.frame.steps[1].occupancy.voxels.size(), 3u);
}

TEST(LearnedDecode, PresentOnAnotherGridKeepsTheMostProbableReportPerCell) {
  ObservedFrame present;
  present.grid = GridSpec::fine();
  const Eigen::Vector3f c = kGrid.centerOfIndex(kGrid.linearIndex({100, 100, 5}));
  for (const auto& [dx, prob] : {std::pair{0.0f, 0.5f}, std::pair{0.1f, 0.9f}}) {
    VoxelReport v;
    v.index = *present.grid.indexOf(c + Eigen::Vector3f(dx, dx, 0.0f));
    v.probability = prob;
    v.cls = 4;
    present.occupancy.voxels.push_back(v);
  }
  std::vector<VoxelReport> on_grid;
  presentOnGrid(present, kGrid, on_grid);
  ASSERT_EQ(on_grid.size(), 1u);
  EXPECT_EQ(on_grid[0].index, kGrid.linearIndex({100, 100, 5}));
  EXPECT_FLOAT_EQ(on_grid[0].probability, 0.9f);
}

}  // namespace
}  // namespace occ4d::forecast::learned
