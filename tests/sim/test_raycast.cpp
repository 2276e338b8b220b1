// The ray-cast observation model (sensors nuscenes32-rays, pandar64-rays) on hand-made scenes:
// returns from the near face only, unobserved cells behind objects, free cells along rays, the
// visibility mask, noise and dropout, points per object falling with range, the presets.
#include <gtest/gtest.h>

#include <map>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/observation.hpp"
#include "occ4d/sim/sequence.hpp"

using namespace occ4d;
using namespace occ4d::sim;

namespace {

constexpr float kGround = -1.84f;  // the road surface below the sensor (grid frame)

/// The coarse grid's road layer: every column's cell holding the road surface.
std::vector<SemanticVoxel> road(const GridSpec& g) {
  std::vector<SemanticVoxel> v;
  for (int ix = 0; ix < g.dims.x(); ++ix)
    for (int iy = 0; iy < g.dims.y(); ++iy) {
      const Eigen::Vector3f c = g.centerOfCell({ix, iy, 0});
      v.push_back({*g.indexOf({c.x(), c.y(), kGround - 0.01f}), uint8_t(SemanticClass::kDriveableSurface)});
    }
  return v;
}

/// Every cell whose centre lies in the box [lo, hi], labelled `cls`.
void addSolidBox(const GridSpec& g, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi, uint8_t cls,
                 std::vector<SemanticVoxel>& truth) {
  const Eigen::Vector3i a = g.cellOf(lo), b = g.cellOf(hi);
  for (int x = a.x(); x <= b.x(); ++x)
    for (int y = a.y(); y <= b.y(); ++y)
      for (int z = a.z(); z <= b.z(); ++z) truth.push_back({g.linearIndex({x, y, z}), cls});
}

/// `truth` sorted by index, one label per cell (the later one wins: objects over the road).
std::vector<SemanticVoxel> sorted(const std::vector<SemanticVoxel>& truth) {
  std::map<uint32_t, uint8_t> by_index;
  for (const SemanticVoxel& v : truth) by_index[v.index] = v.label;
  std::vector<SemanticVoxel> out;
  for (const auto& [i, l] : by_index) out.push_back({i, l});
  return out;
}

/// Ray casting with every random part off: dropout, range noise, ghosts, flow noise.
ObservationParams exactRays(SensorModel s = SensorModel::kNuScenes32Rays) {
  ObservationParams p;
  p.sensor = s;
  p.dropout = p.far_dropout = p.false_positive_rate = p.flow_noise = p.range_noise = 0.0;
  return p;
}

bool listed(const Sweep& s, uint32_t idx) {
  for (const ObservedVoxel& v : s.voxels)
    if (v.index == idx) return true;
  return false;
}

bool inMask(const Sweep& s, uint32_t idx) { return (s.observed_mask[idx / 8] >> (idx % 8)) & 1u; }

/// Returned voxels whose cell is in [lo, hi] (cell centres).
int returnsIn(const GridSpec& g, const Sweep& s, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
  int n = 0;
  for (const ObservedVoxel& v : s.voxels) {
    const Eigen::Vector3f c = g.centerOfIndex(v.index);
    if ((c.array() >= lo.array()).all() && (c.array() <= hi.array()).all()) ++n;
  }
  return n;
}

/// A van-sized solid block 10-14.5 m ahead on the road, reaching above the sensor (its top cells
/// span z = 0 .. 0.5 m), its extent as points inside its first and last cells.
struct BlockScene {
  GridSpec g = GridSpec::coarse();
  std::vector<SemanticVoxel> truth;
  Eigen::Vector3f lo{10.3f, -1.0f, -1.6f}, hi{14.5f, 1.0f, 0.3f};
  BlockScene() {
    truth = road(g);
    addSolidBox(g, lo, hi, uint8_t(SemanticClass::kCar), truth);
    truth = sorted(truth);
  }
  Sweep sweep(const ObservationParams& p, uint64_t seed = 1) const {
    Rng rng(seed, 0);
    return observeSweep(g, truth, {}, Eigen::Vector3f::Zero(), kGround, p, rng);
  }
};

}  // namespace

TEST(RayCast, ReturnsFromTheNearFaceNotTheFarFace) {
  const BlockScene s;
  const Sweep sw = s.sweep(exactRays());
  const Eigen::Vector3f near_lo = s.g.centerOfCell(s.g.cellOf(s.lo));
  const Eigen::Vector3f far_hi = s.g.centerOfCell(s.g.cellOf(s.hi));
  // The face towards the sensor (the first x layer) has returns; the far face (last x layer) and
  // the layers behind the near face at the block's middle height have none.
  EXPECT_GT(returnsIn(s.g, sw, near_lo, {near_lo.x(), far_hi.y(), far_hi.z()}), 4);
  EXPECT_EQ(returnsIn(s.g, sw, {far_hi.x(), near_lo.y(), near_lo.z()}, far_hi), 0);
  // Nothing of the block beyond its near face is seen: its top is above the sensor.
  for (const ObservedVoxel& v : sw.voxels)
    if (v.cls == uint8_t(SemanticClass::kCar)) {
      EXPECT_LT(s.g.centerOfIndex(v.index).x(), near_lo.x() + 0.1f);
    }
}

TEST(RayCast, CellsBehindAnObjectAreUnobservedAndThoseBeforeItFree) {
  const BlockScene s;
  const Sweep sw = s.sweep(exactRays());
  ASSERT_EQ(sw.observed_mask.size(), size_t((s.g.numVoxels() + 7) / 8));
  // Road right behind the block, below its top: in the block's shadow, neither listed nor observed.
  const uint32_t behind = *s.g.indexOf({16.5f, 0.0f, kGround - 0.01f});
  EXPECT_FALSE(listed(sw, behind));
  EXPECT_FALSE(inMask(sw, behind));
  // The air at sensor height between the sensor and the block is crossed by the HDL-32E's
  // horizontal beam (its ninth, at 0 deg): observed free.
  for (const float x : {2.0f, 5.0f, 9.0f}) {
    const uint32_t air = *s.g.indexOf({x, 0.0f, 0.0f});
    EXPECT_TRUE(inMask(sw, air)) << x;
    EXPECT_FALSE(listed(sw, air)) << x;
  }
  // Far above the sensor (no beam above +10.67 deg reaches z = 2.75 m within 5 m) is unobserved.
  EXPECT_FALSE(inMask(sw, *s.g.indexOf({3.0f, 0.0f, 2.75f})));
  // Every listed voxel is in the mask.
  for (const ObservedVoxel& v : sw.voxels) EXPECT_TRUE(inMask(sw, v.index));
}

TEST(RayCast, WithoutNoiseAndDropoutTheSweepDoesNotDependOnTheSeed) {
  const BlockScene s;
  const Sweep a = s.sweep(exactRays(), 1), b = s.sweep(exactRays(), 99);
  ASSERT_FALSE(a.voxels.empty());
  ASSERT_EQ(a.voxels.size(), b.voxels.size());
  for (size_t i = 0; i < a.voxels.size(); ++i) {
    EXPECT_EQ(a.voxels[i].index, b.voxels[i].index);
    EXPECT_EQ(a.voxels[i].cls, b.voxels[i].cls);
  }
  EXPECT_EQ(a.observed_mask, b.observed_mask);
  // With noise and dropout on, the seed matters.
  ObservationParams noisy = exactRays();
  noisy.range_noise = 0.05;
  noisy.dropout = 0.2;
  const Sweep c = s.sweep(noisy, 1), d = s.sweep(noisy, 99);
  EXPECT_NE(c.observed_mask, d.observed_mask);
  noisy.dropout = 0.9;
  EXPECT_LT(s.sweep(noisy, 1).voxels.size(), a.voxels.size() / 2);
}

TEST(RayCast, FullDropoutObservesNothing) {
  const BlockScene s;
  ObservationParams p = exactRays();
  p.dropout = 1.0;
  const Sweep sw = s.sweep(p);
  EXPECT_TRUE(sw.voxels.empty());
  size_t bits = 0;
  for (const uint8_t b : sw.observed_mask) bits += size_t(__builtin_popcount(b));
  EXPECT_EQ(bits, 0u);
}

TEST(RayCast, PointsPerObjectFallWithRange) {
  const GridSpec g = GridSpec::coarse();
  std::vector<SemanticVoxel> truth = road(g);
  // Equal cars (2 x 2 x 1.6 m) face-on at 8, 30 and 48 m, each in its own direction.
  const float ranges[] = {8.0f, 30.0f, 48.0f};
  const Eigen::Vector2f dirs[] = {{1.0f, 0.0f}, {0.0f, 1.0f}, {-1.0f, 0.0f}};
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector2f c = ranges[k] * dirs[k];
    addSolidBox(g, {c.x() - 1.0f, c.y() - 1.0f, kGround}, {c.x() + 1.0f, c.y() + 1.0f, kGround + 1.6f},
                uint8_t(SemanticClass::kCar), truth);
  }
  truth = sorted(truth);
  for (const SensorModel sensor : {SensorModel::kNuScenes32Rays, SensorModel::kPandar64Rays}) {
    Rng rng(5, 6);
    const Sweep sw = observeSweep(g, truth, {}, Eigen::Vector3f::Zero(), kGround, exactRays(sensor), rng);
    int points[3] = {}, voxels[3] = {};
    for (int k = 0; k < 3; ++k)
      for (const ObservedVoxel& v : sw.voxels)
        if (v.cls == uint8_t(SemanticClass::kCar) &&
            (g.centerOfIndex(v.index).head<2>() - ranges[k] * dirs[k]).norm() < 2.0f) {
          points[k] += int(v.returns);
          ++voxels[k];
        }
    EXPECT_GT(points[0], points[1]) << sensorName(sensor);
    EXPECT_GT(points[1], points[2]) << sensorName(sensor);
    EXPECT_GT(points[2], 0) << sensorName(sensor);
    // The HDL-32E's beams, 1.33 deg apart, are sparser than the coarse voxels beyond ~22 m.
    if (sensor == SensorModel::kNuScenes32Rays) {
      EXPECT_GT(voxels[0], voxels[1]);
      EXPECT_GT(voxels[1], voxels[2]);
    }
  }
}

TEST(RayCast, PresetsHaveTheSensorsBeams) {
  EXPECT_EQ(lidarPreset(SensorModel::kNuScenes32Rays).elevations_deg.size(), 32u);
  EXPECT_EQ(lidarPreset(SensorModel::kPandar64Rays).elevations_deg.size(), 64u);
  EXPECT_NEAR(lidarPreset(SensorModel::kNuScenes32Rays).azimuth_step_deg, 1.0 / 3.0, 1e-9);
  EXPECT_NEAR(lidarPreset(SensorModel::kPandar64Rays).azimuth_step_deg, 0.2, 1e-9);
  EXPECT_EQ(lidarPreset(SensorModel::kNuScenes32).elevations_deg,
            lidarPreset(SensorModel::kNuScenes32Rays).elevations_deg);
  EXPECT_TRUE(lidarPreset(SensorModel::kVoxel).elevations_deg.empty());
  for (const std::string& name : sensorNames()) {
    ASSERT_TRUE(sensorFromName(name).has_value()) << name;
    EXPECT_EQ(sensorName(*sensorFromName(name)), name);
  }
  EXPECT_TRUE(castsRays(*sensorFromName("nuscenes32-rays")));
  EXPECT_TRUE(castsRays(*sensorFromName("pandar64-rays")));
  EXPECT_FALSE(castsRays(*sensorFromName("nuscenes32")));
  EXPECT_FALSE(castsRays(*sensorFromName("voxel")));
}

TEST(RayCast, GeneratedSequencesCarryTheMaskOnlyWhenRayCast) {
  SequenceParams p;
  p.observation.sensor = SensorModel::kPandar64Rays;
  const SequenceData rays = generateSequence(p, 3, 0);
  ASSERT_EQ(rays.observed.size(), size_t(p.history + 1));
  for (const ObservedData& o : rays.observed) {
    EXPECT_EQ(o.observed_mask.size(), size_t((p.grid.numVoxels() + 7) / 8));
    EXPECT_FALSE(o.voxels.empty());
  }
  EXPECT_EQ(toObservedFrame(rays, 0).occupancy.observed_mask.size(), size_t((p.grid.numVoxels() + 7) / 8));
  p.observation.sensor = SensorModel::kNuScenes32;
  for (const ObservedData& o : generateSequence(p, 3, 0).observed) EXPECT_TRUE(o.observed_mask.empty());
}
