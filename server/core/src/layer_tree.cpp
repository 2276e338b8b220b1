#include "occ4d/server/layer_tree.hpp"

#include <sys/mman.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <mutex>
#include <new>

namespace occ4d::server {

namespace {
constexpr unsigned kTreeDepth = 16;

/// The key prefix of child `child` (OctoMap's child index: x | y << 1 | z << 2) of a node whose
/// children differ in key bit `bit`.
octomap::OcTreeKey childPrefix(octomap::OcTreeKey prefix, unsigned bit, unsigned child) {
  if (child & 1u) prefix[0] |= uint16_t(1u << bit);
  if (child & 2u) prefix[1] |= uint16_t(1u << bit);
  if (child & 4u) prefix[2] |= uint16_t(1u << bit);
  return prefix;
}

uint64_t spreadBits(uint32_t v) {
  // Spread 16 bits so that bit b lands at 3b.
  uint64_t x = v & 0xFFFF;
  x = (x | (x << 16)) & 0x0000FF0000FFull;
  x = (x | (x << 8)) & 0x00F00F00F00Full;
  x = (x | (x << 4)) & 0x0C30C30C30C3ull;
  x = (x | (x << 2)) & 0x249249249249ull;
  return x;
}
}  // namespace

// ---------------------------------------------------------------- node memory

namespace {
// The arena new LayerNodes come from on this thread (set while a tree applies a step).
thread_local NodeArena* t_node_arena = nullptr;

// Every LayerNode has this in front of it: where it came from.
struct alignas(alignof(LayerNode)) NodeTag {
  bool from_arena;
};
constexpr size_t kTagBytes = sizeof(NodeTag);

class ArenaScope {
 public:
  explicit ArenaScope(NodeArena* arena) : previous_(t_node_arena) { t_node_arena = arena; }
  ~ArenaScope() { t_node_arena = previous_; }
  ArenaScope(const ArenaScope&) = delete;
  ArenaScope& operator=(const ArenaScope&) = delete;

 private:
  NodeArena* previous_;
};
}  // namespace

namespace {
/// Freed arenas' 2 MiB chunks, for the next arenas (see NodeArena). It holds at most as many as
/// the arena being freed had, or kMinChunks (256 MiB) if that is more: never more than one layer's
/// worth beside the map's own layers; the rest are unmapped.
class ChunkPool {
 public:
  static constexpr size_t kMinChunks = 128;
  bool take(void** mapping, size_t* mapped, std::byte** start) {
    std::lock_guard lock(mutex_);
    if (free_.empty()) return false;
    *mapping = free_.back().mapping;
    *mapped = free_.back().mapped;
    *start = free_.back().start;
    free_.pop_back();
    return true;
  }
  /// False when the pool is full (the caller unmaps the chunk); `arena_chunks`: how many the
  /// arena that gives it had.
  bool give(void* mapping, size_t mapped, std::byte* start, size_t arena_chunks) {
    std::lock_guard lock(mutex_);
    if (free_.size() >= std::max({kMinChunks, arena_chunks, prepared_floor_})) return false;
    free_.push_back({mapping, mapped, start});
    return true;
  }
  /// Chunks held now; from now on the pool keeps up to `floor` of them (see NodeArena::prepare).
  size_t holdAtLeast(size_t floor) {
    std::lock_guard lock(mutex_);
    prepared_floor_ = floor;
    return free_.size();
  }
  void add(void* mapping, size_t mapped, std::byte* start) {
    std::lock_guard lock(mutex_);
    free_.push_back({mapping, mapped, start});
  }

 private:
  struct Entry {
    void* mapping;
    size_t mapped;
    std::byte* start;
  };
  std::mutex mutex_;
  std::vector<Entry> free_;
  size_t prepared_floor_ = 0;
};

ChunkPool& chunkPool() {
  static ChunkPool* pool = new ChunkPool();  // never destroyed: arenas may be freed at exit
  return *pool;
}
}  // namespace

NodeArena::~NodeArena() {
  for (const Chunk& c : chunks_) {
    if (c.mapped) {
      if (!chunkPool().give(c.mapping, c.mapped, c.start, chunks_.size())) munmap(c.mapping, c.mapped);
    } else {
      std::free(c.mapping);
    }
  }
}

namespace {
constexpr size_t kHugeChunk = 2 * 1024 * 1024;

/// A fresh 2 MiB chunk, 2 MiB-aligned so that a huge page can back it (mapped with one chunk
/// to spare, the spare unmapped again); false when mmap fails.
bool mapChunk(void** mapping, size_t* mapped, std::byte** start) {
  void* m = mmap(nullptr, 2 * kHugeChunk, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  if (m == MAP_FAILED) return false;
  auto* first = static_cast<std::byte*>(m);
  auto* aligned = reinterpret_cast<std::byte*>((reinterpret_cast<uintptr_t>(m) + kHugeChunk - 1) &
                                               ~uintptr_t(kHugeChunk - 1));
  if (aligned > first) munmap(first, size_t(aligned - first));
  if (const size_t tail = size_t(first + 2 * kHugeChunk - (aligned + kHugeChunk)); tail > 0)
    munmap(aligned + kHugeChunk, tail);
  *mapping = aligned;
  *mapped = kHugeChunk;
  *start = aligned;
  madvise(aligned, kHugeChunk, MADV_HUGEPAGE);  // a hint: without THP it is ordinary memory
  return true;
}

/// Faults a chunk's pages in: in one call where the kernel can (Linux 5.14), else one write per
/// page (on a virtual machine each fault is an exit: 2 MB of 4 KiB faults took ~8 ms here).
void populate(std::byte* start) {
#ifdef MADV_POPULATE_WRITE
  if (madvise(start, kHugeChunk, MADV_POPULATE_WRITE) == 0) return;
#endif
  for (size_t off = 0; off < kHugeChunk; off += 4096) start[off] = std::byte{0};
}
}  // namespace

size_t NodeArena::prepare(size_t bytes) {
  static_assert(kHugeChunk == kHugeChunkBytes);
  const size_t wanted = (std::min(bytes, kMaxPreparedBytes) + kHugeChunk - 1) / kHugeChunk;
  size_t held = chunkPool().holdAtLeast(wanted);
  for (; held < wanted; ++held) {
    void* mapping = nullptr;
    size_t mapped = 0;
    std::byte* start = nullptr;
    if (!mapChunk(&mapping, &mapped, &start)) break;
    populate(start);
    chunkPool().add(mapping, mapped, start);
  }
  return held * kHugeChunk;
}

void* NodeArena::allocate(size_t bytes) {
  bytes = (bytes + alignof(LayerNode) - 1) & ~(alignof(LayerNode) - 1);
  if (next_ == nullptr || size_t(end_ - next_) < bytes) {
    // Not zeroed: every node is constructed in place (fresh pages come zeroed anyway).
    Chunk c;
    std::byte* start = nullptr;
    size_t size = kFirstChunkBytes;
    if (!chunks_.empty() &&
        (chunkPool().take(&c.mapping, &c.mapped, &start) || mapChunk(&c.mapping, &c.mapped, &start))) {
      // A freed arena's or a prepared chunk has its pages faulted in already.
      size = kHugeChunkBytes;
    }
    if (!start) {
      c.mapping = std::malloc(size);
      if (!c.mapping) throw std::bad_alloc();
      start = static_cast<std::byte*>(c.mapping);
    }
    c.start = start;
    chunks_.push_back(c);
    next_ = start;
    end_ = start + size;
  }
  void* p = next_;
  next_ += bytes;
  bytes_used_ += bytes;
  return p;
}

namespace {
/// LayerNodes alive on the heap, in every tree. While there are none, a tree holds arena nodes
/// and arena children arrays only, and freeing it needs no walk over its nodes (~LayerTree).
std::atomic<size_t> g_heap_nodes{0};
}  // namespace

void* LayerNode::operator new(size_t size) {
  NodeArena* arena = t_node_arena;
  void* raw = nullptr;
  if (arena) {
    raw = arena->allocate(kTagBytes + size);
  } else {
    raw = ::operator new(kTagBytes + size);
    g_heap_nodes.fetch_add(1, std::memory_order_relaxed);
  }
  static_cast<NodeTag*>(raw)->from_arena = arena != nullptr;
  return static_cast<std::byte*>(raw) + kTagBytes;
}

void LayerNode::operator delete(void* p) noexcept {
  if (!p) return;
  void* raw = static_cast<std::byte*>(p) - kTagBytes;
  if (!static_cast<NodeTag*>(raw)->from_arena) {
    ::operator delete(raw);
    g_heap_nodes.fetch_sub(1, std::memory_order_relaxed);
  }
}

uint64_t mortonOf(const octomap::OcTreeKey& key) {
  return spreadBits(key[0]) | (spreadBits(key[1]) << 1) | (spreadBits(key[2]) << 2);
}

// ---------------------------------------------------------------- LayerNode

bool LayerNode::operator==(const LayerNode& rhs) const {
  return rhs.value == value && rhs.cls == cls && rhs.class_weight == class_weight && rhs.flow[0] == flow[0] &&
         rhs.flow[1] == flow[1] && rhs.flow[2] == flow[2] && rhs.flow_weight == flow_weight;
}

void LayerNode::copyData(const LayerNode& from) {
  OcTreeNode::copyData(from);
  cls = from.cls;
  class_weight = from.class_weight;
  for (int i = 0; i < 3; ++i) flow[i] = from.flow[i];
  flow_weight = from.flow_weight;
  fused_seq = from.fused_seq;
}

VoxelBelief LayerNode::belief() const {
  VoxelBelief b;
  b.log_odds = value;
  b.cls = cls;
  b.class_weight = class_weight;
  b.flow = Eigen::Vector3f(flow[0], flow[1], flow[2]);
  b.flow_weight = flow_weight;
  return b;
}

void LayerNode::setBelief(const VoxelBelief& b) {
  value = b.log_odds;
  cls = b.cls;
  class_weight = b.class_weight;
  flow[0] = b.flow.x();
  flow[1] = b.flow.y();
  flow[2] = b.flow.z();
  flow_weight = b.flow_weight;
}

std::istream& LayerNode::readData(std::istream& s) {
  s.read(reinterpret_cast<char*>(&value), sizeof(value));
  s.read(reinterpret_cast<char*>(&cls), sizeof(cls));
  s.read(reinterpret_cast<char*>(&class_weight), sizeof(class_weight));
  s.read(reinterpret_cast<char*>(flow), sizeof(flow));
  s.read(reinterpret_cast<char*>(&flow_weight), sizeof(flow_weight));
  return s;
}

std::ostream& LayerNode::writeData(std::ostream& s) const {
  s.write(reinterpret_cast<const char*>(&value), sizeof(value));
  s.write(reinterpret_cast<const char*>(&cls), sizeof(cls));
  s.write(reinterpret_cast<const char*>(&class_weight), sizeof(class_weight));
  s.write(reinterpret_cast<const char*>(flow), sizeof(flow));
  s.write(reinterpret_cast<const char*>(&flow_weight), sizeof(flow_weight));
  return s;
}

// ---------------------------------------------------------------- LayerTree

LayerTree::StaticMemberInitializer LayerTree::registration_;

LayerTree::StaticMemberInitializer::StaticMemberInitializer() {
  LayerTree* tree = new LayerTree(0.1);
  tree->clearKeyRays();
  octomap::AbstractOcTree::registerTreeType(tree);
}

LayerTree::LayerTree(double resolution) : octomap::OccupancyOcTreeBase<LayerNode>(resolution) {}

LayerTree::~LayerTree() {
  // Not OctoMap's clear(): it would delete[] children arrays that came from the arena. When no
  // LayerNode lives on the heap, this tree's nodes and children arrays are all its arena's, which
  // frees them at once below: deleting them one by one would free nothing and cost a walk over
  // every node (a tenth of a fine frame's fusion time, for the layer that expires). Nodes that
  // live on the heap (made through OctoMap's own paths) are counted while they live, so if this
  // tree had one the count is not zero now.
  if (root && g_heap_nodes.load(std::memory_order_relaxed) > 0) deleteSubtree(root);
  root = nullptr;
  tree_size = 0;
}

const LayerNode* LayerTree::findLeaf(const octomap::OcTreeKey& key) const {
  const LayerNode* node = root;
  for (int bit = int(kTreeDepth) - 1; node && bit >= 0; --bit) {
    const unsigned idx = octomap::computeChildIdx(key, bit);
    if (!node->children || !node->children[idx]) return nullptr;
    node = static_cast<const LayerNode*>(node->children[idx]);
  }
  return node;
}

Eigen::AlignedBox3f LayerTree::boxOf(const octomap::OcTreeKey& prefix, unsigned depth) const {
  const float size = float(resolution * double(1u << (kTreeDepth - depth)));
  const int offset = static_cast<int>(tree_max_val);
  Eigen::Vector3f lo;
  for (int a = 0; a < 3; ++a) lo[a] = static_cast<float>((static_cast<int>(prefix[a]) - offset) * resolution);
  return {lo, lo + Eigen::Vector3f::Constant(size)};
}

void LayerTree::applyStep(const StepUpdate& u, const FusionParams& params) {
  const std::vector<KeyedReport>& reports = *u.reports;
  if (reports.empty()) return;
  const ArenaScope scope(&arena_);
  if (!root) {
    root = new LayerNode();
    tree_size = 1;
  }
  // One pass over the reports, keeping the path from the root to the previous report's leaf: a
  // report shares the path down to the level where its morton code first differs from the
  // previous one's, and descends from there (in octree order mostly one or two levels).
  LayerNode* path[kTreeDepth + 1];
  path[0] = root;
  uint64_t previous = 0;
  for (size_t i = 0; i < reports.size(); ++i) {
    const KeyedReport& r = reports[i];
    unsigned depth = 0;
    if (i > 0) {
      const uint64_t diff = r.morton ^ previous;
      if (diff == 0) continue;  // one report per key: a repeated key (if adjacent) is ignored
      depth = kTreeDepth - 1 - unsigned(63 - __builtin_clzll(diff)) / 3;
    }
    previous = r.morton;
    LayerNode* node = path[depth];
    for (; depth < kTreeDepth; ++depth) {
      const unsigned child = unsigned(r.morton >> (3 * (kTreeDepth - 1 - depth))) & 7u;
      LayerNode* c = nullptr;
      if (nodeChildExists(node, child)) {
        c = getNodeChild(node, child);
      } else {
        c = createChild(node, child);
        if (depth + 1 == kTreeDepth) {
          // A new leaf: its belief so far is the implicit one, current through every coverage.
          c->setLogOdds(u.prior_log_odds(centerOf(r.key)));
          c->cls = 0;
          c->class_weight = 0.0f;
          c->flow[0] = c->flow[1] = c->flow[2] = 0.0f;
          c->flow_weight = 0.0f;
          c->fused_seq = u.seq;
          ++leaf_count_;
        }
      }
      path[depth + 1] = c;
      node = c;
    }
    VoxelBelief b =
        node->fused_seq >= u.owed_after ? node->belief() : u.current_belief(*node, centerOf(r.key));
    fuseReportLogit(b, r.cls, r.probability, r.logit_probability, r.flow_world, u.weight, params);
    node->setBelief(b);
    node->fused_seq = u.seq;
  }
  size_changed = true;
}

LayerNode* LayerTree::createChild(LayerNode* node, unsigned child) {
  if (!node->children) {
    auto** children =
        static_cast<octomap::AbstractOcTreeNode**>(arena_.allocate(8 * sizeof(octomap::AbstractOcTreeNode*)));
    std::fill(children, children + 8, nullptr);
    node->children = children;
    node->arena_children = true;
  }
  auto* c = new LayerNode();  // from the arena: applyStep's ArenaScope
  node->children[child] = c;
  ++tree_size;
  size_changed = true;
  return c;
}

void LayerTree::deleteSubtree(LayerNode* node) {
  if (node->children) {
    for (unsigned i = 0; i < 8; ++i)
      if (node->children[i]) deleteSubtree(static_cast<LayerNode*>(node->children[i]));
    if (!node->arena_children) delete[] node->children;
    node->children = nullptr;
    node->arena_children = false;
  }
  delete node;
  --tree_size;
}

size_t LayerTree::evictOutside(const Eigen::Vector2f& center, float radius) {
  if (!root) return 0;
  size_t removed = 0;
  if (evictRecurs(root, 0, octomap::OcTreeKey(0, 0, 0), center, radius * radius, &removed)) {
    deleteSubtree(root);
    root = nullptr;
    tree_size = 0;
  }
  leaf_count_ -= std::min(leaf_count_, removed);
  size_changed = true;
  return removed;
}

// Returns true when `node` should be deleted by its parent (nothing left below it).
bool LayerTree::evictRecurs(LayerNode* node, unsigned depth, const octomap::OcTreeKey& prefix,
                            const Eigen::Vector2f& c, float r2, size_t* removed) {
  if (depth == kTreeDepth) {
    const Eigen::Vector3f p = centerOf(prefix);
    if ((p.head<2>() - c).squaredNorm() > r2) {
      ++*removed;
      return true;
    }
    return false;
  }
  const Eigen::AlignedBox3f box = boxOf(prefix, depth);
  const Eigen::Vector2f lo = box.min().head<2>(), hi = box.max().head<2>();
  const Eigen::Vector2f far = (c - lo).cwiseAbs().cwiseMax((c - hi).cwiseAbs());
  if (far.squaredNorm() <= r2) return false;  // box wholly inside the window
  const unsigned bit = kTreeDepth - 1 - depth;
  bool any_left = false;
  for (unsigned child = 0; child < 8; ++child) {
    if (!nodeChildExists(node, child)) continue;
    const octomap::OcTreeKey child_prefix = childPrefix(prefix, bit, child);
    LayerNode* ch = getNodeChild(node, child);
    if (evictRecurs(ch, depth + 1, child_prefix, c, r2, removed)) {
      if (depth + 1 < kTreeDepth) {
        // Leaves below were counted as they were judged; drop the now-empty subtree.
        deleteSubtree(ch);
      } else {
        delete ch;
        --tree_size;
      }
      node->children[child] = nullptr;
    } else {
      any_left = true;
    }
  }
  return !any_left;
}

void LayerTree::forEachLeafIn(
    const Eigen::AlignedBox3f& box,
    const std::function<void(const octomap::OcTreeKey&, const LayerNode&)>& fn) const {
  if (root) leavesRecurs(root, 0, octomap::OcTreeKey(0, 0, 0), box, fn);
}

void LayerTree::leavesRecurs(
    const LayerNode* node, unsigned depth, const octomap::OcTreeKey& prefix, const Eigen::AlignedBox3f& box,
    const std::function<void(const octomap::OcTreeKey&, const LayerNode&)>& fn) const {
  if (depth == kTreeDepth) {
    if (box.contains(centerOf(prefix))) fn(prefix, *node);
    return;
  }
  if (!boxOf(prefix, depth).intersects(box)) return;
  const unsigned bit = kTreeDepth - 1 - depth;
  for (unsigned child = 0; child < 8; ++child) {
    if (!node->children || !node->children[child]) continue;
    const octomap::OcTreeKey child_prefix = childPrefix(prefix, bit, child);
    leavesRecurs(static_cast<const LayerNode*>(node->children[child]), depth + 1, child_prefix, box, fn);
  }
}

void LayerTree::forEachLeaf(const std::function<void(const octomap::OcTreeKey&, LayerNode&)>& fn) {
  // The same walk as forEachLeafIn over all space; the nodes belong to this (non-const) tree.
  const float inf = std::numeric_limits<float>::infinity();
  forEachLeafIn(
      Eigen::AlignedBox3f(Eigen::Vector3f::Constant(-inf), Eigen::Vector3f::Constant(inf)),
      [&](const octomap::OcTreeKey& key, const LayerNode& leaf) { fn(key, const_cast<LayerNode&>(leaf)); });
}

size_t LayerTree::numLeaves() const {
  size_t n = 0;
  const float inf = std::numeric_limits<float>::infinity();
  forEachLeafIn(Eigen::AlignedBox3f(Eigen::Vector3f::Constant(-inf), Eigen::Vector3f::Constant(inf)),
                [&](const octomap::OcTreeKey&, const LayerNode&) { ++n; });
  return n;
}

}  // namespace occ4d::server
