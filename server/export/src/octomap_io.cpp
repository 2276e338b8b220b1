// OctoMap .bt (OcTree, occupancy bits) and .ot (ColorOcTree, full log-odds + class colour).

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <memory>
#include <optional>
#include <unordered_map>

#include "file_util.hpp"
#include "occ4d/export/export.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::exporter {

namespace {

float logit(double p) {
  p = std::clamp(p, kMinProbability, kMaxProbability);
  return float(std::log(p / (1.0 - p)));
}

// setNodeValue clamps log-odds to the tree's clamping thresholds (default 0.12..0.97), which would
// flatten the fused probabilities; widen them to the range we clamp to ourselves.
template <class Tree>
void widenClamping(Tree& tree) {
  tree.setClampingThresMin(kMinProbability);
  tree.setClampingThresMax(kMaxProbability);
}

// Where the cloud's voxel centres sit in the octree's cells, per axis, as a phase in [0, 1) of
// the resolution: 0.5 = on cell centres (a world-frame layer). A layer re-expressed in the ego
// frame by a translation (and a yaw of a multiple of 90 deg) keeps one common phase, but not 0.5:
// an ego at x = 12.5 m on a 0.2 m map puts every centre on a cell boundary, where float rounding
// sends neighbours into one cell and leaves the next empty (issue 14: ~28 % of voxels lost).
// Returns nullopt when the centres share no phase (a yawed frame: no lattice to snap to).
std::optional<Eigen::Vector3d> latticePhase(const LayerCloud& cloud) {
  if (cloud.points.empty()) return std::nullopt;
  Eigen::Vector3d phase;
  for (int axis = 0; axis < 3; ++axis) {
    double c = 0, s = 0;
    for (const LayerPoint& p : cloud.points) {
      const double u = double(axis == 0 ? p.x : axis == 1 ? p.y : p.z) / cloud.resolution;
      const double a = 2 * M_PI * (u - std::floor(u));
      c += std::cos(a);
      s += std::sin(a);
    }
    const double n = double(cloud.points.size());
    // Resultant length near 1: all centres at one phase up to float rounding (~1e-5 of a voxel).
    if (std::hypot(c, s) / n < 0.999) return std::nullopt;
    double f = std::atan2(s, c) / (2 * M_PI);
    phase[axis] = f < 0 ? f + 1 : f;
  }
  return phase;
}

// One entry per octree voxel. A cloud on a lattice off the octree's cells (latticePhase) is
// moved onto the cells by less than half a voxel, each lattice point to its own cell, so no two
// voxels merge. Otherwise several points in one octree voxel (a cloud finer than its stated
// resolution, or a yawed frame re-quantised) keep the most probable one.
using VoxelMap = std::unordered_map<octomap::OcTreeKey, size_t, octomap::OcTreeKey::KeyHash>;

template <class Tree>
StatusOr<VoxelMap> voxelsOf(const Tree& tree, const LayerCloud& cloud) {
  VoxelMap best;
  best.reserve(cloud.points.size());
  const std::optional<Eigen::Vector3d> phase = latticePhase(cloud);
  const double res = cloud.resolution;
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const LayerPoint& p = cloud.points[i];
    octomap::point3d coord(p.x, p.y, p.z);
    if (phase) {
      // The lattice point's index (rounding, robust to the float noise either side of a
      // boundary), then that cell's centre.
      for (int axis = 0; axis < 3; ++axis) {
        const double u = double(coord(axis)) / res;
        coord(axis) = float((std::floor(u - (*phase)[axis] + 0.5) + 0.5) * res);
      }
    }
    octomap::OcTreeKey key;
    if (!tree.coordToKeyChecked(coord, key))
      return Status::error("point " + std::to_string(i) + " lies outside the octree's range at resolution " +
                           std::to_string(cloud.resolution));
    auto [it, inserted] = best.emplace(key, i);
    if (!inserted && cloud.points[it->second].probability < p.probability) it->second = i;
  }
  return best;
}

template <class Tree>
Status fill(Tree& tree, const LayerCloud& cloud) {
  widenClamping(tree);
  const StatusOr<VoxelMap> voxels = voxelsOf(tree, cloud);
  if (!voxels.ok()) return voxels.status();
  for (const auto& [key, i] : *voxels) {
    const LayerPoint& p = cloud.points[i];
    // lazy_eval: inner nodes are updated once at the end, and no pruning happens on the way
    // (pruning would merge voxels of equal value, which is fine, but costs time per insert).
    tree.setNodeValue(key, logit(p.probability), true);
    if constexpr (std::is_same_v<Tree, octomap::ColorOcTree>) {
      const auto c = classColor(p.label);
      tree.setNodeColor(key, c[0], c[1], c[2]);
    }
  }
  // An empty cloud (a layer with no occupied voxel, e.g. from an all-free forecast) leaves the
  // tree without a root: ColorOcTree::updateInnerOccupancy, unlike OcTree's, does not check
  // for one and dereferences null (issue 30 C1). An empty tree needs no inner update.
  if (tree.size() > 0) tree.updateInnerOccupancy();
  return Status::success();
}

int labelOfColor(const octomap::ColorOcTreeNode::Color& c) {
  for (int k = 0; k < kNumClasses; ++k) {
    const auto rgb = classColor(k);
    if (rgb[0] == c.r && rgb[1] == c.g && rgb[2] == c.b) return k;
  }
  return 0;
}

template <class Tree>
LayerCloud leavesOf(const Tree& tree) {
  LayerCloud cloud;
  cloud.resolution = tree.getResolution();
  cloud.frame = "";
  const double res = tree.getResolution();
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    // A pruned leaf above the finest depth stands for 2^(3·levels) voxels of the same state.
    const double size = it.getSize();
    const int n = std::max(1, int(std::lround(size / res)));
    const octomap::point3d c = it.getCoordinate();
    const double start = -0.5 * size + 0.5 * res;
    LayerPoint p;
    p.probability = float(it->getOccupancy());
    if constexpr (std::is_same_v<Tree, octomap::ColorOcTree>) p.label = uint8_t(labelOfColor(it->getColor()));
    for (int ix = 0; ix < n; ++ix)
      for (int iy = 0; iy < n; ++iy)
        for (int iz = 0; iz < n; ++iz) {
          p.x = float(c.x() + start + ix * res);
          p.y = float(c.y() + start + iy * res);
          p.z = float(c.z() + start + iz * res);
          cloud.points.push_back(p);
        }
  }
  return cloud;
}

}  // namespace

Status writeBt(const LayerCloud& cloud, const std::string& path) {
  if (Status st = validateCloud(cloud); !st.ok()) return st;
  octomap::OcTree tree(cloud.resolution);
  if (Status st = fill(tree, cloud); !st.ok()) return st;
  return detail::writeAtomically(path, [&](const std::string& tmp) {
    // writeBinaryConst, not writeBinary: the latter prunes and converts the tree in place.
    if (tree.writeBinaryConst(tmp)) return Status::success();
    return Status::error("OctoMap could not write '" + path + "'");
  });
}

Status writeOt(const LayerCloud& cloud, const std::string& path) {
  if (Status st = validateCloud(cloud); !st.ok()) return st;
  octomap::ColorOcTree tree(cloud.resolution);
  if (Status st = fill(tree, cloud); !st.ok()) return st;
  return detail::writeAtomically(path, [&](const std::string& tmp) {
    if (tree.write(tmp)) return Status::success();
    return Status::error("OctoMap could not write '" + path + "'");
  });
}

StatusOr<LayerCloud> readBt(const std::string& path) {
  octomap::OcTree tree(0.1);
  if (!tree.readBinary(path)) return Status::error("OctoMap could not read binary tree '" + path + "'");
  return leavesOf(tree);
}

StatusOr<LayerCloud> readOt(const std::string& path) {
  // The read goes through OctoMap's tree-type registry; ColorOcTree registers itself.
  std::unique_ptr<octomap::AbstractOcTree> tree(octomap::AbstractOcTree::read(path));
  if (!tree) return Status::error("OctoMap could not read '" + path + "'");
  const auto* color = dynamic_cast<const octomap::ColorOcTree*>(tree.get());
  if (!color) return Status::error("'" + path + "' holds a " + tree->getTreeType() + ", not a ColorOcTree");
  return leavesOf(*color);
}

}  // namespace occ4d::exporter
