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
  const fs::path d = fs::temp_directory_path() / ("occ4d_test_octo_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

using VoxelKey = std::tuple<long, long, long>;
VoxelKey keyOf(const LayerPoint& p, double res) {
  return {std::lround(std::floor(p.x / res)), std::lround(std::floor(p.y / res)), std::lround(std::floor(p.z / res))};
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
  ASSERT_TRUE(writeBt(cloud, file, &err)) << err;

  const auto back = readBt(file, &err);
  ASSERT_TRUE(back) << err;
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
  ASSERT_TRUE(writeOt(cloud, file, &err)) << err;

  const auto back = readOt(file, &err);
  ASSERT_TRUE(back) << err;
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
  ASSERT_TRUE(writeOt(c, (dir / "d.ot").string(), &err)) << err;
  const auto back = readOt((dir / "d.ot").string(), &err);
  ASSERT_TRUE(back) << err;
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
  EXPECT_FALSE(readOt((dir / "plain.ot").string(), &err));
  EXPECT_NE(err.find("not a ColorOcTree"), std::string::npos) << err;
  EXPECT_FALSE(readBt((dir / "missing.bt").string(), &err));
  EXPECT_FALSE(err.empty());
  LayerCloud far = cloud;
  far.points[0].x = 1e6f;  // beyond the 16-bit key range at 0.2 m (±6.5 km)
  EXPECT_FALSE(writeBt(far, (dir / "far.bt").string(), &err));
  EXPECT_NE(err.find("outside the octree"), std::string::npos) << err;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace occ4d::exporter
