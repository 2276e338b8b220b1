// .bt and .ot round trips, checked through our readers and through OctoMap's own API.

#include <gtest/gtest.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <tuple>

#include "occ4d/export/export.hpp"
#include "occ4d/model/classes.hpp"
#include "synthetic_layer.hpp"

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

fs::path tempDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("occ4d_test_octo_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

using VoxelKey = std::tuple<long, long, long>;
VoxelKey keyOf(const LayerPoint& p, double res) {
  return {std::lround(std::floor(p.x / res)), std::lround(std::floor(p.y / res)),
          std::lround(std::floor(p.z / res))};
}
std::map<VoxelKey, LayerPoint> byVoxel(const LayerCloud& c) {
  std::map<VoxelKey, LayerPoint> m;
  for (const auto& p : c.points) m[keyOf(p, c.resolution)] = p;
  return m;
}
float clampedP(float p) { return float(std::clamp(double(p), kMinProbability, kMaxProbability)); }

TEST(BtExport, OccupancyOfEveryVoxelRoundTrips) {
  const LayerCloud cloud = testing::syntheticLayer();
  const fs::path dir = tempDir("bt");
  const std::string file = (dir / "layer.bt").string();
  std::string err;
  err = writeBt(cloud, file).message;
  ASSERT_TRUE(err.empty()) << err;

  const auto back = readBt(file);
  ASSERT_TRUE(back.ok()) << back.status().message;
  EXPECT_NEAR(back->resolution, cloud.resolution, 1e-9);
  const auto want = byVoxel(cloud), got = byVoxel(*back);
  ASSERT_EQ(got.size(), want.size());
  size_t occupied = 0;
  for (const auto& [key, p] : want) {
    auto it = got.find(key);
    ASSERT_NE(it, got.end()) << "voxel at " << p.x << "," << p.y << "," << p.z << " lost";
    EXPECT_EQ(it->second.probability >= 0.5f, p.probability >= 0.5f);
    EXPECT_NEAR(it->second.x, p.x, 1e-4);
    occupied += p.probability >= 0.5f;
  }
  EXPECT_GT(occupied, 0u);
  EXPECT_LT(occupied, want.size());  // the layer has free voxels too: both states tested

  // OctoMap's own reader and search(): what octovis and octomap_server would see.
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(file));
  EXPECT_NEAR(tree.getResolution(), cloud.resolution, 1e-9);
  for (const auto& p : cloud.points) {
    const octomap::OcTreeNode* n = tree.search(p.x, p.y, p.z);
    ASSERT_NE(n, nullptr);
    EXPECT_EQ(tree.isNodeOccupied(n), p.probability >= 0.5f);
  }
  EXPECT_EQ(tree.search(100.0, 100.0, 0.0), nullptr);  // unknown stays unknown
  fs::remove_all(dir);
}

TEST(OtExport, ProbabilityAndClassOfEveryVoxelRoundTrip) {
  const LayerCloud cloud = testing::syntheticLayer(2.5, 5);
  const fs::path dir = tempDir("ot");
  const std::string file = (dir / "layer.ot").string();
  std::string err;
  err = writeOt(cloud, file).message;
  ASSERT_TRUE(err.empty()) << err;

  const auto back = readOt(file);
  ASSERT_TRUE(back.ok()) << back.status().message;
  const auto want = byVoxel(cloud), got = byVoxel(*back);
  ASSERT_EQ(got.size(), want.size());
  for (const auto& [key, p] : want) {
    auto it = got.find(key);
    ASSERT_NE(it, got.end());
    EXPECT_NEAR(it->second.probability, clampedP(p.probability), 1e-5);
    EXPECT_EQ(int(it->second.label), int(p.label));
  }

  std::unique_ptr<octomap::AbstractOcTree> tree(octomap::AbstractOcTree::read(file));
  ASSERT_TRUE(tree);
  EXPECT_EQ(tree->getTreeType(), "ColorOcTree");
  auto* color = dynamic_cast<octomap::ColorOcTree*>(tree.get());
  ASSERT_NE(color, nullptr);
  for (const auto& p : cloud.points) {
    const octomap::ColorOcTreeNode* n = color->search(p.x, p.y, p.z);
    ASSERT_NE(n, nullptr);
    const auto rgb = classColor(p.label);
    EXPECT_EQ(n->getColor(), octomap::ColorOcTreeNode::Color(rgb[0], rgb[1], rgb[2]));
    EXPECT_NEAR(n->getOccupancy(), clampedP(p.probability), 1e-5);
  }
  fs::remove_all(dir);
}

TEST(OctomapExport, PointsSharingAVoxelKeepTheMostProbable) {
  LayerCloud c;
  c.resolution = 0.2;
  c.points.push_back({0.11f, 0.11f, 0.11f, 4, 0.3f, 0, 0, 0, 0});
  c.points.push_back({0.15f, 0.12f, 0.18f, 7, 0.8f, 0, 0, 0, 0});
  c.points.push_back({0.13f, 0.19f, 0.12f, 1, 0.6f, 0, 0, 0, 0});
  const fs::path dir = tempDir("dup");
  std::string err;
  err = writeOt(c, (dir / "d.ot").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  const auto back = readOt((dir / "d.ot").string());
  ASSERT_TRUE(back.ok()) << back.status().message;
  ASSERT_EQ(back->points.size(), 1u);
  EXPECT_NEAR(back->points[0].probability, 0.8f, 1e-5);
  EXPECT_EQ(back->points[0].label, 7);
  EXPECT_NEAR(back->points[0].x, 0.1f, 1e-5);  // the voxel's centre
  fs::remove_all(dir);
}

TEST(OctomapExport, ReadersRefuseWrongFiles) {
  const fs::path dir = tempDir("wrong");
  std::string err;
  const LayerCloud cloud = testing::syntheticLayer();
  // A plain OcTree written with write() is a valid .ot, but not a ColorOcTree.
  octomap::OcTree plain(0.2);
  plain.updateNode(0.1, 0.1, 0.1, true);
  ASSERT_TRUE(plain.write((dir / "plain.ot").string()));
  err = readOt((dir / "plain.ot").string()).status().message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("not a ColorOcTree"), std::string::npos) << err;
  err = readBt((dir / "missing.bt").string()).status().message;
  EXPECT_FALSE(err.empty());
  EXPECT_FALSE(err.empty());
  LayerCloud far = cloud;
  far.points[0].x = 1e6f;  // beyond the 16-bit key range at 0.2 m (±6.5 km)
  err = writeBt(far, (dir / "far.bt").string()).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("outside the octree"), std::string::npos) << err;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace occ4d::exporter

namespace occ4d::exporter {
namespace {

// Issue 14 defect 3: an ego-frame export whose ego position puts the voxel centres on octree
// cell boundaries (ego at x = 12.5 m on a 0.2 m grid) merged neighbouring columns and lost about
// a quarter of the voxels. Every voxel must keep its own cell, within half a voxel of its centre.
TEST(OctomapExport, EgoFrameOnCellBoundariesKeepsEveryVoxel) {
  const LayerCloud world = testing::syntheticLayer(1.0, 3);
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();
  T_world_ego.translation() = Eigen::Vector3d(12.5, -3.3, 0.1);  // all three axes on boundaries
  const LayerCloud ego = transformCloud(world, T_world_ego.inverse(), "ego");
  const fs::path d = tempDir("egoframe");
  std::string err;
  err = writeBt(ego, (d / "ego.bt").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  err = writeOt(ego, (d / "ego.ot").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  const auto bt = readBt((d / "ego.bt").string());
  ASSERT_TRUE(bt.ok()) << bt.status().message;
  const auto ot = readOt((d / "ego.ot").string());
  ASSERT_TRUE(ot.ok()) << bt.status().message;
  EXPECT_EQ(bt->points.size(), ego.points.size());
  ASSERT_EQ(ot->points.size(), ego.points.size());
  // The layer moved as a whole by half a voxel per axis (up or down: the boundary's float noise
  // decides), each ego point onto its own read-back cell, with its class.
  const double res = ego.resolution;
  std::map<VoxelKey, LayerPoint> cells = byVoxel(*ot);
  size_t matched = 0;
  for (int combo = 0; combo < 8 && matched < ego.points.size(); ++combo) {
    const double dx = (combo & 1 ? 0.5 : -0.5) * res, dy = (combo & 2 ? 0.5 : -0.5) * res,
                 dz = (combo & 4 ? 0.5 : -0.5) * res;
    matched = 0;
    for (const LayerPoint& p : ego.points) {
      LayerPoint shifted = p;
      shifted.x += float(dx), shifted.y += float(dy), shifted.z += float(dz);
      // Now on a cell centre, well inside the cell keyOf floors to.
      const auto it = cells.find(keyOf(shifted, res));
      if (it == cells.end() || it->second.label != p.label) break;
      ++matched;
    }
  }
  EXPECT_EQ(matched, ego.points.size());
  fs::remove_all(d);
}

// A layer on its own cells (world frame) is written where it is: no shift.
TEST(OctomapExport, WorldFrameLayerIsNotMoved) {
  const LayerCloud world = testing::syntheticLayer(1.0, 4);
  const fs::path d = tempDir("worldframe");
  std::string err;
  err = writeOt(world, (d / "w.ot").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  const auto ot = readOt((d / "w.ot").string());
  ASSERT_TRUE(ot.ok()) << ot.status().message;
  const auto in = byVoxel(world), out = byVoxel(*ot);
  ASSERT_EQ(in.size(), out.size());
  for (const auto& [key, p] : in) {
    const auto it = out.find(key);
    ASSERT_NE(it, out.end());
    EXPECT_NEAR(it->second.x, p.x, 1e-4);
  }
  fs::remove_all(d);
}

// Three states as the map answers them, counted by liboctomap itself (OcTree::isNodeOccupied on
// the leaves): every point of `occupied` occupied, of `free` free, nothing else in the tree. The
// probabilities either side of OctoMap's fixed 0.5 rule are the map's own threshold at work
// (fusion.occupied_threshold 0.3 or 0.7: occupied above it), and p = 0.5 is free for the map.
struct StateCounts {
  size_t occupied = 0, free = 0;
};
/// Voxels per state: a pruned leaf counts as the voxels it stands for.
template <class Tree>
StateCounts countLeaves(const Tree& tree) {
  StateCounts n;
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const size_t side = size_t(1) << (tree.getTreeDepth() - it.getDepth());
    (tree.isNodeOccupied(*it) ? n.occupied : n.free) += side * side * side;
  }
  return n;
}

TEST(OctomapExport, FreeSpaceIsWrittenFreeAndOccupiedOccupied) {
  LayerCloud occupied, free;
  occupied.resolution = free.resolution = 0.2;
  auto at = [](int i, float p) {
    return LayerPoint{float((i + 0.5) * 0.2), 0.1f, 0.1f, 4, p, 0, 0, 0, 2.0f};
  };
  for (int i = 0; i < 10; ++i) occupied.points.push_back(at(i, i < 5 ? 0.9f : 0.4f));  // 0.4: threshold 0.3
  for (int i = 10; i < 40; ++i)
    free.points.push_back(at(i, i < 20 ? 0.1f : i < 30 ? 0.5f : 0.6f));  // 0.6: 0.7
  free.points.push_back(at(3, 0.05f));  // the same voxel as an occupied one: occupied wins
  const fs::path dir = tempDir("free_space");
  std::string err = writeBt(occupied, free, (dir / "layer.bt").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  err = writeOt(occupied, free, (dir / "layer.ot").string()).message;
  ASSERT_TRUE(err.empty()) << err;

  octomap::OcTree bt(0.1);
  ASSERT_TRUE(bt.readBinary((dir / "layer.bt").string()));
  const StateCounts b = countLeaves(bt);
  EXPECT_EQ(b.occupied, 10u);
  EXPECT_EQ(b.free, 30u);
  std::unique_ptr<octomap::AbstractOcTree> read(octomap::AbstractOcTree::read((dir / "layer.ot").string()));
  const auto* ot = dynamic_cast<const octomap::ColorOcTree*>(read.get());
  ASSERT_NE(ot, nullptr);
  const StateCounts o = countLeaves(*ot);
  EXPECT_EQ(o.occupied, 10u);
  EXPECT_EQ(o.free, 30u);
  // Probabilities on the right side of 0.5 are kept; the others moved just across it.
  const auto back = byVoxel(*readOt((dir / "layer.ot").string()));
  EXPECT_NEAR(back.at(keyOf(at(0, 0), 0.2)).probability, 0.9f, 1e-5);
  EXPECT_NEAR(back.at(keyOf(at(3, 0), 0.2)).probability, 0.9f, 1e-5);
  EXPECT_EQ(back.at(keyOf(at(3, 0), 0.2)).label, 4);
  EXPECT_NEAR(back.at(keyOf(at(7, 0), 0.2)).probability, 0.5f, 1e-6);
  EXPECT_NEAR(back.at(keyOf(at(12, 0), 0.2)).probability, 0.1f, 1e-5);
  EXPECT_LT(back.at(keyOf(at(25, 0), 0.2)).probability, 0.5f);
  EXPECT_NEAR(back.at(keyOf(at(25, 0), 0.2)).probability, 0.5f, 1e-6);
  EXPECT_LT(back.at(keyOf(at(35, 0), 0.2)).probability, 0.5f);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace occ4d::exporter
