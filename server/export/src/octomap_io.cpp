// OctoMap .bt (OcTree, occupancy bits) and .ot (ColorOcTree, full log-odds + class colour).

#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <vector>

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

// How a point's log-odds is written. kAsProbability: logit(p), so OctoMap's fixed rule (occupied
// iff p >= 0.5) gives its state. kOccupied / kFree: the point's state is known (the map answered it
// with its own, configurable threshold, `fusion.occupied_threshold`, and "occupied" means p above
// it): logit(p) is moved just onto that side of OctoMap's rule when it is not there already, so
// octomap tools see the state the server answers (with the default threshold 0.5 only a free
// voxel of p = 0.5 exactly moves, to 0.49999975).
enum class Side { kAsProbability, kOccupied, kFree };
constexpr float kFreeLogOddsBound = -1e-6f;

float logOddsOf(float probability, Side side) {
  const float L = logit(probability);
  switch (side) {
    case Side::kOccupied:
      return std::max(L, 0.0f);  // OcTree::isNodeOccupied: log-odds >= logit(0.5) = 0
    case Side::kFree:
      return std::min(L, kFreeLogOddsBound);
    case Side::kAsProbability:
      break;
  }
  return L;
}

/// Points written into one tree: a cloud and how its points' log-odds are written.
struct TreePart {
  const LayerCloud* cloud;
  Side side;
};

template <class Fn>
void forEachPoint(const std::vector<TreePart>& parts, Fn&& fn) {
  for (const TreePart& part : parts)
    for (const LayerPoint& p : part.cloud->points) fn(p, part.side);
}

// Where the points' voxel centres sit in the octree's cells, per axis, as a phase in [0, 1) of
// the resolution: 0.5 = on cell centres (a world-frame layer). A layer re-expressed in the ego
// frame by a translation (and a yaw of a multiple of 90 deg) keeps one common phase, but not 0.5:
// an ego at x = 12.5 m on a 0.2 m map puts every centre on a cell boundary, where float rounding
// sends neighbours into one cell and leaves the next empty (issue 14: ~28 % of voxels lost).
// Returns nullopt when the centres share no phase (a yawed frame: no lattice to snap to).
std::optional<Eigen::Vector3d> latticePhase(const std::vector<TreePart>& parts, double resolution) {
  size_t n = 0;
  for (const TreePart& part : parts) n += part.cloud->points.size();
  if (n == 0) return std::nullopt;
  Eigen::Vector3d phase;
  for (int axis = 0; axis < 3; ++axis) {
    double c = 0, s = 0;
    forEachPoint(parts, [&](const LayerPoint& p, Side) {
      const double u = double(axis == 0 ? p.x : axis == 1 ? p.y : p.z) / resolution;
      const double a = 2 * M_PI * (u - std::floor(u));
      c += std::cos(a);
      s += std::sin(a);
    });
    // Resultant length near 1: all centres at one phase up to float rounding (~1e-5 of a voxel).
    if (std::hypot(c, s) / double(n) < 0.999) return std::nullopt;
    double f = std::atan2(s, c) / (2 * M_PI);
    phase[axis] = f < 0 ? f + 1 : f;
  }
  return phase;
}

// Every point into its octree voxel: fn(key, log-odds, label), or why a point has none. Points on
// a lattice off the octree's cells (latticePhase) are moved onto the cells by less than half a
// voxel, each lattice point to its own cell, so no two voxels merge.
template <class Tree, class Fn>
Status forEachVoxel(const Tree& tree, const std::vector<TreePart>& parts, double resolution, Fn&& fn) {
  const std::optional<Eigen::Vector3d> phase = latticePhase(parts, resolution);
  size_t index = 0;
  Status failed = Status::success();
  forEachPoint(parts, [&](const LayerPoint& p, Side side) {
    if (!failed.ok()) return;
    octomap::point3d coord(p.x, p.y, p.z);
    if (phase) {
      // The lattice point's index (rounding, robust to the float noise either side of a
      // boundary), then that cell's centre.
      for (int axis = 0; axis < 3; ++axis) {
        const double u = double(coord(axis)) / resolution;
        coord(axis) = float((std::floor(u - (*phase)[axis] + 0.5) + 0.5) * resolution);
      }
    }
    octomap::OcTreeKey key;
    if (!tree.coordToKeyChecked(coord, key)) {
      failed = Status::error("point " + std::to_string(index) +
                             " lies outside the octree's range at resolution " + std::to_string(resolution));
      return;
    }
    ++index;
    fn(key, logOddsOf(p.probability, side), p.label);
  });
  return failed;
}

template <class Tree>
void setColor(const Tree&, typename Tree::NodeType* node, uint8_t label) {
  if constexpr (std::is_base_of_v<octomap::ColorOcTree, Tree>) {
    const auto c = classColor(label);
    node->setColor(c[0], c[1], c[2]);
  }
}

// One point per voxel, unpruned (the one-cloud writers): several points in one octree voxel (a
// cloud finer than its stated resolution, or a yawed frame re-quantised) keep the highest
// log-odds (the first of equal ones).
template <class Tree>
Status fillEach(Tree& tree, const std::vector<TreePart>& parts, double resolution) {
  return forEachVoxel(tree, parts, resolution, [&](const octomap::OcTreeKey& key, float L, uint8_t label) {
    if (const auto* set = tree.search(key); set && set->getLogOdds() >= L) return;
    // lazy_eval: inner nodes are updated once at the end, and no pruning happens on the way.
    setColor(tree, tree.setNodeValue(key, L, true), label);
  });
}

// The octree built at once from its voxels (the writers with free space). A layer's free space is
// millions of voxels, mostly with the log-odds of their neighbours (the same coverages saw them):
// inserted one by one, each costs a descent and a node allocation (~1.5 us, ~50 bytes), and
// pruning afterwards visits them all again. Sorted in octree (Morton) order, each node's voxels are
// a contiguous run: a node whose run is all of its voxels with one value (and, for .ot, one colour)
// becomes one leaf, as OctoMap's lossless prune would make it, without its children ever existing.
struct TreeVoxel {
  uint64_t morton = 0;  ///< key bits interleaved x, y, z from the root down: OctoMap's child order
  float log_odds = 0;
  uint8_t label = 0;
};

uint64_t mortonOf(const octomap::OcTreeKey& k, unsigned depth) {
  uint64_t m = 0;
  for (int b = int(depth) - 1; b >= 0; --b)
    m = (m << 3) | uint64_t((k[0] >> b) & 1u) | uint64_t((k[1] >> b) & 1u) << 1 |
        uint64_t((k[2] >> b) & 1u) << 2;
  return m;
}

/// OctoMap's tree with its root reachable, for building it node by node (createNodeChild is
/// public, the root is not); written and read as the plain tree type.
template <class Tree>
struct BuiltTree : Tree {
  using Tree::Tree;
  typename Tree::NodeType* makeRoot() {
    this->root = new typename Tree::NodeType();
    ++this->tree_size;
    return this->root;
  }
};

template <class Tree>
void buildNode(BuiltTree<Tree>& tree, typename Tree::NodeType* node, unsigned level, const TreeVoxel* begin,
               const TreeVoxel* end) {
  const unsigned depth = tree.getTreeDepth();
  const bool uniform = std::all_of(begin, end, [&](const TreeVoxel& v) {
    return v.log_odds == begin->log_odds &&
           (!std::is_same_v<Tree, octomap::ColorOcTree> || v.label == begin->label);
  });
  if (level == depth || (uniform && uint64_t(end - begin) == uint64_t(1) << (3 * (depth - level)))) {
    node->setLogOdds(begin->log_odds);
    setColor(tree, node, begin->label);
    return;
  }
  const unsigned shift = 3 * (depth - level - 1);
  for (const TreeVoxel* run = begin; run != end;) {
    const unsigned child = unsigned(run->morton >> shift) & 7u;
    const TreeVoxel* next = std::find_if(
        run, end, [&](const TreeVoxel& v) { return (unsigned(v.morton >> shift) & 7u) != child; });
    buildNode(tree, tree.createNodeChild(node, child), level + 1, run, next);
    run = next;
  }
}

template <class Tree>
Status fillAtOnce(BuiltTree<Tree>& tree, const std::vector<TreePart>& parts, double resolution) {
  std::vector<TreeVoxel> voxels;
  size_t n = 0;
  for (const TreePart& part : parts) n += part.cloud->points.size();
  voxels.reserve(n);
  const unsigned depth = tree.getTreeDepth();
  const Status st =
      forEachVoxel(tree, parts, resolution, [&](const octomap::OcTreeKey& key, float L, uint8_t label) {
        voxels.push_back({mortonOf(key, depth), L, label});
      });
  if (!st.ok()) return st;
  // Points sharing a voxel keep the highest log-odds, the first of equal ones (stable sort): an
  // occupied one wins over a free one.
  std::stable_sort(voxels.begin(), voxels.end(), [](const TreeVoxel& a, const TreeVoxel& b) {
    return a.morton < b.morton || (a.morton == b.morton && a.log_odds > b.log_odds);
  });
  voxels.erase(std::unique(voxels.begin(), voxels.end(),
                           [](const TreeVoxel& a, const TreeVoxel& b) { return a.morton == b.morton; }),
               voxels.end());
  if (voxels.empty()) return Status::success();
  buildNode(tree, tree.makeRoot(), 0, voxels.data(), voxels.data() + voxels.size());
  return Status::success();
}

template <class Tree>
Status fill(BuiltTree<Tree>& tree, const std::vector<TreePart>& parts, double resolution) {
  widenClamping(tree);
  const bool states_known = std::any_of(parts.begin(), parts.end(),
                                        [](const TreePart& p) { return p.side != Side::kAsProbability; });
  if (Status st = states_known ? fillAtOnce(tree, parts, resolution) : fillEach(tree, parts, resolution);
      !st.ok())
    return st;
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

/// The clouds of one tree, checked: valid points and one resolution.
StatusOr<double> treeResolution(const std::vector<TreePart>& parts) {
  for (const TreePart& part : parts)
    if (Status st = validateCloud(*part.cloud); !st.ok()) return st;
  const double res = parts.front().cloud->resolution;
  for (const TreePart& part : parts)
    if (!part.cloud->points.empty() && part.cloud->resolution != res)
      return Status::error("the free voxels' resolution " + std::to_string(part.cloud->resolution) +
                           " differs from the occupied ones' " + std::to_string(res));
  return res;
}

template <class Tree>
Status writeTree(const std::vector<TreePart>& parts, const std::string& path) {
  const StatusOr<double> res = treeResolution(parts);
  if (!res.ok()) return res.status();
  BuiltTree<Tree> tree(*res);
  if (Status st = fill(tree, parts, *res); !st.ok()) return st;
  return detail::writeAtomically(path, [&](const std::string& tmp) {
    // .bt: writeBinaryConst, not writeBinary: the latter prunes and converts the tree in place.
    bool written = false;
    if constexpr (std::is_same_v<Tree, octomap::OcTree>)
      written = tree.writeBinaryConst(tmp);
    else
      written = tree.write(tmp);
    if (written) return Status::success();
    return Status::error("OctoMap could not write '" + path + "'");
  });
}

std::vector<TreePart> partsOf(const LayerCloud& occupied, const LayerCloud& free) {
  return {{&occupied, Side::kOccupied}, {&free, Side::kFree}};
}

}  // namespace

Status writeBt(const LayerCloud& cloud, const std::string& path) {
  return writeTree<octomap::OcTree>({{&cloud, Side::kAsProbability}}, path);
}

Status writeOt(const LayerCloud& cloud, const std::string& path) {
  return writeTree<octomap::ColorOcTree>({{&cloud, Side::kAsProbability}}, path);
}

Status writeBt(const LayerCloud& occupied, const LayerCloud& free, const std::string& path) {
  return writeTree<octomap::OcTree>(partsOf(occupied, free), path);
}

Status writeOt(const LayerCloud& occupied, const LayerCloud& free, const std::string& path) {
  return writeTree<octomap::ColorOcTree>(partsOf(occupied, free), path);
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
