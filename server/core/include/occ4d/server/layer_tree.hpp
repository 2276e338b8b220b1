#pragma once
// One time layer's octree: an OctoMap occupancy tree whose nodes also carry the fused
// semantic class and backward flow (docs/DESIGN.md "Time layers"), in the world frame.
//
// The tree is never pruned while live (every stored voxel is a leaf at full depth) because
// class and flow make neighbouring voxels different anyway, and because the fast fusion path
// below walks leaves directly.

#include <octomap/OcTreeNode.h>
#include <octomap/OccupancyOcTreeBase.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <functional>
#include <memory>
#include <vector>

#include "occ4d/model/fusion.hpp"

namespace occ4d::server {

class LayerTree;

/// Bump allocator for the nodes one layer's fast fusion creates. A layer lives a few seconds and
/// its leaves are created in octree order, so nodes from one arena sit together in memory and
/// cost no malloc each; they are released all at once with the layer. Leaves deleted earlier
/// (the rolling window) keep their memory until then.
class NodeArena {
 public:
  NodeArena() = default;
  NodeArena(const NodeArena&) = delete;
  NodeArena& operator=(const NodeArena&) = delete;
  ~NodeArena();
  void* allocate(size_t bytes);
  /// Bytes handed out by allocate so far (nodes and children arrays).
  size_t bytesUsed() const { return bytes_used_; }

  /// Maps and faults in, ahead of time, 2 MiB chunks for about `bytes` of new nodes into the
  /// process-wide pool the arenas take their chunks from (at most kMaxPreparedBytes), and keeps
  /// the pool from unmapping them until the next call. Fusion calls it before it takes the
  /// map's writer lock: the kernel zeroing fresh huge pages was over a third of the time a frame
  /// of new voxels held that lock, and every query waited for it (issue 30 D4). Returns the
  /// bytes the pool now holds ready.
  static size_t prepare(size_t bytes);
  static constexpr size_t kMaxPreparedBytes = size_t(1) << 30;

 private:
  /// The first chunk is small (a layer of a few reports, as in tests, stays small); the rest are
  /// 2 MiB, aligned and backed by transparent huge pages where the kernel allows (madvise): a
  /// coarse sweep fused into the 0.2 m map writes ~30 MB of new nodes, and one page fault per
  /// 4 KiB page cost more than the fusion itself on a virtual machine. The 2 MiB chunks of a
  /// freed arena go to a process-wide pool (bounded, ChunkPool in layer_tree.cpp) that the next
  /// arenas take from first: in a steady stream one layer expires per frame and its chunks hold
  /// the next frame's new nodes, already faulted in (the kernel zeroing fresh huge pages was a
  /// fifth of a fine frame's fusion time).
  static constexpr size_t kFirstChunkBytes = 256 * 1024;
  static constexpr size_t kHugeChunkBytes = 2 * 1024 * 1024;
  struct Chunk {
    void* mapping = nullptr;  ///< what to release (malloc'd, or mmap'd with `mapped` bytes)
    size_t mapped = 0;
    std::byte* start = nullptr;  ///< the usable (for mapped chunks: 2 MiB-aligned) bytes
  };
  std::vector<Chunk> chunks_;
  size_t bytes_used_ = 0;
  std::byte* next_ = nullptr;
  std::byte* end_ = nullptr;
};

class LayerNode : public octomap::OcTreeNode {
  friend class LayerTree;  // walks children directly in the batched descent

 public:
  /// Nodes created while a LayerTree applies a step come from that tree's NodeArena; any other
  /// (OctoMap's own paths: updateNode, reading .ot files) from the heap. A small tag in front of
  /// each node tells delete which (deleting an arena node frees nothing: the arena does).
  static void* operator new(size_t size);
  static void operator delete(void* p) noexcept;

  LayerNode() = default;
  /// OctoMap's deep copy (its children are new heap nodes and arrays, never the arena's).
  LayerNode(const LayerNode& rhs) : octomap::OcTreeNode(rhs) { copyData(rhs); }
  LayerNode& operator=(const LayerNode& rhs) = default;
  bool operator==(const LayerNode& rhs) const;
  void copyData(const LayerNode& from);

  VoxelBelief belief() const;
  void setBelief(const VoxelBelief& b);

  std::istream& readData(std::istream& s);
  std::ostream& writeData(std::ostream& s) const;

  uint8_t cls = 0;
  /// The children array came from the tree's NodeArena (LayerTree::createChild), so it is not
  /// delete[]d; OctoMap's own paths allocate theirs on the heap and leave this false.
  bool arena_children = false;
  float class_weight = 0.0f;
  float flow[3] = {0.0f, 0.0f, 0.0f};
  float flow_weight = 0.0f;
  /// The layer's coverage sequence number through which this belief is current; the free-space
  /// updates of later coverages are applied when the leaf is read or next reported (see
  /// TimeLayeredMap::Layer::beliefOf). Bookkeeping of the live map, not written to .ot files.
  uint32_t fused_seq = 0;
};

/// One occupied world voxel a frame step reports, ready for the batched descent.
struct KeyedReport {
  uint64_t morton = 0;  ///< interleaved key bits, z|y|x per level, most significant first
  octomap::OcTreeKey key;
  uint8_t cls = 0;
  float probability = 0.0f;
  float logit_probability = 0.0f;  ///< logit(probability), computed once in resampling
  Eigen::Vector3f flow_world = Eigen::Vector3f::Zero();
};

uint64_t mortonOf(const octomap::OcTreeKey& key);

class LayerTree : public octomap::OccupancyOcTreeBase<LayerNode> {
 public:
  explicit LayerTree(double resolution);
  /// Deletes the nodes while their arena is still alive.
  ~LayerTree() override;
  LayerTree* create() const override { return new LayerTree(resolution); }
  std::string getTreeType() const override { return "Occ4dLayerTree"; }

  /// Leaf at full depth for `key`, or nullptr (never a coarser node).
  const LayerNode* findLeaf(const octomap::OcTreeKey& key) const;

  /// Applies one forecast step's reports (one per key, in any order; an order that keeps octree
  /// neighbours together, as FrameResampler's does, keeps each descent short) in one pass (the
  /// fast path): each reported leaf is brought up to date with `current_belief`
  /// (a new leaf starts from `prior_log_odds(center)`, the implicit free-space belief of earlier
  /// coverages), gets fuseReport and is marked current through `seq`. Leaves the step does not
  /// report are not visited: their free-space update is deferred to the next read or report.
  struct StepUpdate {
    const std::vector<KeyedReport>* reports = nullptr;
    float weight = 1.0f;
    uint32_t seq = 0;
    /// A leaf current through this coverage (fused_seq >= it) owes no free-space update, so its
    /// stored belief is current and `current_belief` is not called for it: the common case of a
    /// leaf every frame reports, which spares a call through std::function per report.
    uint32_t owed_after = 0;
    std::function<VoxelBelief(const LayerNode& leaf, const Eigen::Vector3f& center_world)> current_belief;
    std::function<float(const Eigen::Vector3f& center_world)> prior_log_odds;
  };
  void applyStep(const StepUpdate& update, const FusionParams& params);

  /// Deletes every leaf whose centre lies farther than `radius` (horizontally) from `center`.
  /// Returns the number of leaves removed.
  size_t evictOutside(const Eigen::Vector2f& center, float radius);

  /// Visits every leaf whose centre is inside `box`.
  void forEachLeafIn(const Eigen::AlignedBox3f& box,
                     const std::function<void(const octomap::OcTreeKey&, const LayerNode&)>& fn) const;
  /// Visits every leaf, mutable (for bookkeeping passes over the whole layer).
  void forEachLeaf(const std::function<void(const octomap::OcTreeKey&, LayerNode&)>& fn);
  /// Counts the leaves by walking the tree (any tree, whichever path filled it).
  size_t numLeaves() const;
  /// The leaves applyStep created minus those evictOutside removed, kept as they change: what
  /// status and planning read for every layer, often, under the map's reader lock, where a walk
  /// of a 0.2 m layer (hundreds of thousands of leaves) held fusion's writer back. Leaves made
  /// through OctoMap's own paths (updateNode, reading .ot files) are not counted: numLeaves().
  size_t leafCount() const { return leaf_count_; }
  /// Bytes of node memory the fast path's arena handed out (NodeArena::bytesUsed).
  size_t arenaBytes() const { return arena_.bytesUsed(); }

  Eigen::Vector3f centerOf(const octomap::OcTreeKey& key) const {
    return {float(keyToCoord(key[0])), float(keyToCoord(key[1])), float(keyToCoord(key[2]))};
  }

 private:
  Eigen::AlignedBox3f boxOf(const octomap::OcTreeKey& prefix, unsigned depth) const;
  /// createNodeChild with the children array from the arena too (one malloc per inner node
  /// otherwise: a coarse frame in the 0.2 m map makes ~100 k of them).
  LayerNode* createChild(LayerNode* node, unsigned child);
  void deleteSubtree(LayerNode* node);
  bool evictRecurs(LayerNode* node, unsigned depth, const octomap::OcTreeKey& prefix,
                   const Eigen::Vector2f& c, float r2, size_t* removed);
  NodeArena arena_;  // before the nodes are deleted in ~LayerTree, after in member order
  size_t leaf_count_ = 0;

  void leavesRecurs(const LayerNode* node, unsigned depth, const octomap::OcTreeKey& prefix,
                    const Eigen::AlignedBox3f& box,
                    const std::function<void(const octomap::OcTreeKey&, const LayerNode&)>& fn) const;

  /// Registers the tree type so that .ot files of it can be read back.
  class StaticMemberInitializer {
   public:
    StaticMemberInitializer();
  };
  static StaticMemberInitializer registration_;
};

}  // namespace occ4d::server
