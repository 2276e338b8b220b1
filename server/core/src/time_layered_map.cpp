#include "occ4d/server/time_layered_map.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <mutex>
#include <optional>
#include <sstream>

#include "layer_internal.hpp"
#include "occ4d/model/classes.hpp"
#include "parallel.hpp"

namespace occ4d::server {

namespace {

double msSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// Each step is resampled in this many parts (voxel ranges), each sorted on its own and applied
/// one after the other (their keys are disjoint): five steps then balance over two threads.
constexpr size_t kPartsPerStep = 2;

struct PreparedStep {
  float weight = 1.0f;
  float free_probability = 0.1f;
  std::shared_ptr<const std::vector<uint8_t>> mask;  // null: the step covers its whole grid
  std::vector<KeyedReport> parts[kPartsPerStep];     // each sorted by morton
};

/// Finds the leaves of one layer's tree for a run of keys, each descent starting from the deepest
/// node its path shares with the previous key's (LayerTree::findLeaf starts every key at the
/// root). The points of one query are usually near each other in order (a grid, a path, a
/// footprint), so most descents take a few steps instead of 16; any order gives the same leaves.
class LeafFinder {
 public:
  explicit LeafFinder(const LayerTree& tree) : tree_(tree) { path_[0] = tree.getRoot(); }

  /// The leaf at full depth for `key`, or nullptr: what LayerTree::findLeaf returns.
  const LayerNode* find(const octomap::OcTreeKey& key) {
    if (!path_[0]) return nullptr;
    unsigned depth = 0;  // path_[depth] is the new key's node at that depth
    if (have_previous_) {
      const unsigned diff =
          unsigned(key[0] ^ previous_[0]) | unsigned(key[1] ^ previous_[1]) | unsigned(key[2] ^ previous_[2]);
      // Keys equal in their `shared` top bits have the same nodes down to depth `shared`.
      const unsigned shared = diff == 0 ? kDepth : unsigned(__builtin_clz(diff)) - (32u - kDepth);
      if (shared > reached_) {  // the same missing child as the previous key's
        previous_ = key;
        return nullptr;
      }
      depth = shared;
    }
    previous_ = key;
    have_previous_ = true;
    const LayerNode* node = path_[depth];
    for (; depth < kDepth; ++depth) {
      const unsigned idx = octomap::computeChildIdx(key, int(kDepth - 1 - depth));
      if (!tree_.nodeChildExists(node, idx)) {
        reached_ = depth;
        return nullptr;
      }
      node = tree_.getNodeChild(node, idx);
      path_[depth + 1] = node;
    }
    reached_ = kDepth;
    return node;
  }

 private:
  static constexpr unsigned kDepth = 16;  // LayerTree's depth (OctoMap's default)
  const LayerTree& tree_;
  const LayerNode* path_[kDepth + 1];  // [0] is the root; [d] for d <= reached_ are set
  // Read only once have_previous_ is set; zeroed so that -O3 sees no uninitialised read.
  octomap::OcTreeKey previous_{0, 0, 0};
  bool have_previous_ = false;
  unsigned reached_ = 0;  ///< the previous key's path exists down to this depth
};

}  // namespace

Status MapParams::isValid() const {
  std::ostringstream why;
  if (!(resolution >= 0.01 && resolution <= 10.0)) why << "map.resolution must be in [0.01, 10] m; ";
  if (!(layer_dt >= 0.001 && layer_dt <= 3600.0))
    why << "map.layer_dt must be in [0.001, 3600] s (got " << layer_dt << "); ";
  if (!(window_radius > 0.0)) why << "map.window_radius must be > 0 m; ";
  // An octree of depth 16 spans 65536 voxels; the window must fit with room for ego motion.
  if (resolution > 0 && window_radius > 0.25 * 65536.0 * resolution)
    why << "map.window_radius is too large for map.resolution (octree spans 65536 voxels); ";
  if (!(history_s >= 0.0 && history_s <= 86400.0))
    why << "map.history_s must be in [0, 86400] s (got " << history_s << "); ";
  if (max_coverages_per_layer < 1 || max_coverages_per_layer > 4096)
    why << "map.max_coverages_per_layer must be in [1, 4096] (got " << max_coverages_per_layer << "); ";
  if (fusion_threads < 1 || fusion_threads > 64)
    why << "map.fusion_threads must be in [1, 64] (got " << fusion_threads << "); ";
  if (const Status st = fusion.isValid(); !st.ok()) why << st.message << "; ";
  const std::string s = why.str();
  if (s.empty()) return Status::success();
  return Status::error(s.substr(0, s.size() - 2));
}

TimeLayeredMap::TimeLayeredMap(MapParams params) : params_(std::move(params)), keys_(params_.resolution) {}
TimeLayeredMap::~TimeLayeredMap() = default;

namespace {

using LayerMap = std::map<int64_t, std::unique_ptr<TimeLayeredMap::Layer>>;

/// Each step's layer key, weight, free probability and mask; a step whose layer is older than
/// `oldest_allowed` is marked unused (it would be evicted at once).
void planSteps(const ForecastFrame& frame, const MapParams& params, double oldest_allowed,
               std::vector<PreparedStep>& prepared, std::vector<int64_t>& step_key,
               std::vector<char>& step_used) {
  for (size_t si = 0; si < frame.steps.size(); ++si) {
    const ForecastStep& step = frame.steps[si];
    step_key[si] = layerKey(frame.stamp + double(step.j) * frame.dt, params.layer_dt);
    step_used[si] = double(step_key[si]) * params.layer_dt >= oldest_allowed - 1e-9;
    PreparedStep& prep = prepared[si];
    prep.weight = float(params.fusion.weight(step.j));
    prep.free_probability = step.occupancy.free_probability;
    prep.mask.reset();
    if (!step.occupancy.coversWholeGrid()) {
      // A forecast from a masked observation carries the same mask on every step: keep one copy.
      const PreparedStep* before = si > 0 ? &prepared[si - 1] : nullptr;
      if (before && before->mask && *before->mask == step.occupancy.observed_mask)
        prep.mask = before->mask;
      else
        prep.mask = std::make_shared<const std::vector<uint8_t>>(step.occupancy.observed_mask);
    }
  }
}

/// Resamples the used steps' occupied voxels onto map keys, sorted in octree (morton) order, in
/// parallel over steps and parts.
void resampleSteps(const ForecastFrame& frame, const Eigen::Isometry3f& T_world_ego, const LayerTree& keys,
                   int threads, const std::vector<char>& step_used, std::vector<PreparedStep>& prepared) {
  // Steps of one frame share most columns, so with two or more the column table pays.
  std::vector<const ForecastStep*> table_steps;
  if (frame.steps.size() >= 2)
    for (const ForecastStep& s : frame.steps) table_steps.push_back(&s);
  const FrameResampler resampler(frame.grid, T_world_ego, keys, table_steps, threads);
  auto prepare_part = [&](size_t task) {
    const size_t si = task / kPartsPerStep, part = task % kPartsPerStep;
    std::vector<KeyedReport>& out = prepared[si].parts[part];
    out.clear();
    if (!step_used[si]) return;
    const size_t n = frame.steps[si].occupancy.voxels.size();
    resampler.resample(frame.steps[si], out, n * part / kPartsPerStep, n * (part + 1) / kPartsPerStep);
  };
  detail::parallelFor(frame.steps.size() * kPartsPerStep, threads, prepare_part);
}

/// Applies the prepared steps to their layers (created as needed), layers in parallel, each
/// layer's steps in frame order. Called under the writer lock; returns the layers touched.
size_t applySteps(const ForecastFrame& frame, const Eigen::Isometry3f& T_world_ego,
                  const std::map<int64_t, std::vector<size_t>>& by_layer,
                  const std::vector<PreparedStep>& prepared, const MapParams& params, LayerMap& layers) {
  const Eigen::AlignedBox3f frame_box = worldBoxOf(frame.grid, T_world_ego);
  std::vector<std::pair<TimeLayeredMap::Layer*, const std::vector<size_t>*>> work;
  for (auto& [key, steps] : by_layer) {
    auto& slot = layers[key];
    if (!slot) {
      slot = std::make_unique<TimeLayeredMap::Layer>();
      slot->key = key;
      slot->t = double(key) * params.layer_dt;
      slot->tree = std::make_unique<LayerTree>(params.resolution);
    }
    work.emplace_back(slot.get(), &steps);
  }
  const FusionParams& fp = params.fusion;
  auto fuse_layer = [&](size_t i) {
    TimeLayeredMap::Layer& layer = *work[i].first;
    for (const size_t si : *work[i].second) {
      const PreparedStep& prep = prepared[si];
      const uint32_t seq = layer.next_seq++;
      LayerTree::StepUpdate u;
      u.weight = prep.weight;
      u.seq = seq;
      u.owed_after = layer.coverages.empty() ? 0 : layer.coverages.back().seq;
      u.current_belief = [&layer, &fp](const LayerNode& leaf, const Eigen::Vector3f& c) {
        return layer.beliefOf(leaf, c, fp);
      };
      u.prior_log_odds = [&layer, &fp](const Eigen::Vector3f& c) {
        return layer.implicitLogOdds(c, fp, nullptr);
      };
      for (const auto& part : prep.parts) {  // disjoint keys: one after the other is one step
        u.reports = &part;
        layer.tree->applyStep(u, fp);
      }
      layer.addCoverage(Coverage::of(T_world_ego, frame.grid, prep.weight * logit(prep.free_probability),
                                     frame_box, seq, prep.mask),
                        params.max_coverages_per_layer, fp);
    }
  };
  detail::parallelFor(work.size(), params.fusion_threads, fuse_layer);
  return work.size();
}

/// Set from before the writer lock is waited for until after it is released, also if fusion throws.
struct ApplyingFlag {
  std::atomic<bool>& flag;
  explicit ApplyingFlag(std::atomic<bool>& f) : flag(f) { flag.store(true, std::memory_order_relaxed); }
  ~ApplyingFlag() { flag.store(false, std::memory_order_relaxed); }
  ApplyingFlag(const ApplyingFlag&) = delete;
  ApplyingFlag& operator=(const ApplyingFlag&) = delete;
};

}  // namespace

FuseStats TimeLayeredMap::fuse(const ForecastFrame& frame, FrameClock clock) {
  FuseStats stats;
  const auto t_prepare = std::chrono::steady_clock::now();
  const Eigen::Isometry3f T_world_ego = frame.T_world_ego.cast<float>();
  const bool moves_present = clock == FrameClock::kMovesPresent;

  double oldest_allowed = -std::numeric_limits<double>::infinity();
  {
    std::shared_lock lock(mutex_);
    // A frame that follows the present cannot move it, so its steps are kept against the present.
    if (has_pose_)
      oldest_allowed =
          (moves_present ? std::max(newest_stamp_, frame.stamp) : newest_stamp_) - params_.history_s;
  }

  // ---- prepare, outside the lock and in parallel over steps.
  std::vector<int64_t> step_key(frame.steps.size());
  std::vector<char> step_used(frame.steps.size(), 0);
  // Kept per calling thread so that the report buffers' capacity survives from frame to frame.
  // (Lambdas run on TBB workers, which would see their own thread_local: pass the reference.)
  thread_local std::vector<PreparedStep> prepared_buffers;
  std::vector<PreparedStep>& prepared = prepared_buffers;
  if (prepared.size() < frame.steps.size()) prepared.resize(frame.steps.size());
  planSteps(frame, params_, oldest_allowed, prepared, step_key, step_used);
  resampleSteps(frame, T_world_ego, keys_, params_.fusion_threads, step_used, prepared);
  std::map<int64_t, std::vector<size_t>> by_layer;  // layer key -> its steps, in frame order
  for (size_t si = 0; si < frame.steps.size(); ++si) {
    if (!step_used[si]) {
      ++stats.steps_skipped;
      continue;
    }
    for (const auto& part : prepared[si].parts) stats.map_reports += part.size();
    by_layer[step_key[si]].push_back(si);
  }
  stats.prepare_ms = msSince(t_prepare);

  // ---- node memory for the leaves the frame is expected to create, faulted in before the lock.
  const auto t_memory = std::chrono::steady_clock::now();
  std::vector<size_t> layer_reports;  // per layer of by_layer, in its order
  for (const auto& [key, steps] : by_layer) {
    size_t n = 0;
    for (const size_t si : steps)
      for (const auto& part : prepared[si].parts) n += part.size();
    layer_reports.push_back(n);
  }
  {
    double expected_leaves = 0.0;
    size_t i = 0;
    std::shared_lock lock(mutex_);
    for (const auto& [key, steps] : by_layer) {
      const auto it = layers_.find(key);
      const bool has_leaves = it != layers_.end() && it->second->tree->leafCount() > 0;
      expected_leaves += double(layer_reports[i++]) * (has_leaves ? new_leaf_share_.load() : 1.0);
    }
    lock.unlock();
    NodeArena::prepare(size_t(expected_leaves * bytes_per_new_leaf_.load()));
  }
  stats.memory_ms = msSince(t_memory);

  // ---- apply, under the writer lock: readers never see half a frame.
  const auto t_apply = std::chrono::steady_clock::now();
  std::optional<ApplyingFlag> applying(std::in_place, applying_);
  std::unique_lock lock(mutex_);
  // Before and after, per layer: its leaves and node bytes (what prepare's estimate learns from).
  struct LayerGrowth {
    size_t reports = 0, leaves = 0, bytes = 0;
    bool had_leaves = false;
  };
  std::vector<LayerGrowth> growth;
  for (const auto& [key, steps] : by_layer) {
    LayerGrowth g;
    g.reports = layer_reports[growth.size()];
    if (const auto it = layers_.find(key); it != layers_.end()) {
      g.leaves = it->second->tree->leafCount();
      g.bytes = it->second->tree->arenaBytes();
      g.had_leaves = g.leaves > 0;
    }
    growth.push_back(g);
  }
  stats.layers_touched = applySteps(frame, T_world_ego, by_layer, prepared, params_, layers_);
  {
    size_t i = 0, new_leaves = 0, new_bytes = 0, reports_into_leaves = 0, new_in_those = 0;
    for (const auto& [key, steps] : by_layer) {
      const LayerTree& tree = *layers_.at(key)->tree;
      const LayerGrowth& g = growth[i++];
      const size_t added = tree.leafCount() - std::min(tree.leafCount(), g.leaves);
      new_leaves += added;
      new_bytes += tree.arenaBytes() - std::min(tree.arenaBytes(), g.bytes);
      if (g.had_leaves) {
        reports_into_leaves += g.reports;
        new_in_those += added;
      }
    }
    stats.new_leaves = new_leaves;
    // Learnt from frames large enough to say (a few reports say nothing of the next frame).
    if (new_leaves >= 1000) bytes_per_new_leaf_.store(double(new_bytes) / double(new_leaves));
    if (reports_into_leaves >= 1000)
      new_leaf_share_.store(double(new_in_those) / double(reports_into_leaves));
  }
  for (const auto& [key, steps] : by_layer) layers_[key]->changed_at = version_ + 1;
  if (moves_present) advancePresentLocked(frame);
  std::vector<std::unique_ptr<Layer>> expired = evictLocked();
  ++version_;
  lock.unlock();
  applying.reset();
  stats.apply_ms = msSince(t_apply);
  // Freeing an expired layer's nodes takes milliseconds; readers and the next frame need not wait.
  const auto t_cleanup = std::chrono::steady_clock::now();
  expired.clear();
  stats.cleanup_ms = msSince(t_cleanup);
  return stats;
}

void TimeLayeredMap::advancePresentLocked(const ForecastFrame& frame) {
  if (has_pose_ && frame.stamp < newest_stamp_) return;  // an older frame of the clock source
  if (has_pose_ && frame.stamp > newest_stamp_) {
    if (has_previous_) {
      before_previous_stamp_ = previous_stamp_;
      before_previous_T_world_ego_ = previous_T_world_ego_;
      has_before_previous_ = true;
    }
    previous_stamp_ = newest_stamp_;
    previous_T_world_ego_ = newest_T_world_ego_;
    has_previous_ = true;
  }
  newest_stamp_ = frame.stamp;
  newest_T_world_ego_ = frame.T_world_ego;
  has_pose_ = true;
}

std::vector<std::unique_ptr<TimeLayeredMap::Layer>> TimeLayeredMap::evictLocked() {
  std::vector<std::unique_ptr<Layer>> expired;
  const double oldest = newest_stamp_ - params_.history_s;
  for (auto it = layers_.begin(); it != layers_.end();) {
    if (it->second->t < oldest - 1e-9) {
      expired.push_back(std::move(it->second));
      it = layers_.erase(it);
    } else {
      ++it;
    }
  }
  const Eigen::Vector2f c = newest_T_world_ego_.translation().head<2>().cast<float>();
  for (auto& [key, layer] : layers_)
    if (layer->tree->evictOutside(c, float(params_.window_radius)) > 0) layer->changed_at = version_ + 1;
  return expired;
}

bool TimeLayeredMap::empty() const {
  std::shared_lock lock(mutex_);
  return !has_pose_;
}

uint64_t TimeLayeredMap::version() const {
  std::shared_lock lock(mutex_);
  return version_;
}

double TimeLayeredMap::newestStamp() const {
  std::shared_lock lock(mutex_);
  return newest_stamp_;
}

Eigen::Isometry3d TimeLayeredMap::newestPose() const {
  std::shared_lock lock(mutex_);
  return newest_T_world_ego_;
}

double TimeLayeredMap::egoSpeed() const {
  std::shared_lock lock(mutex_);
  if (!has_previous_ || newest_stamp_ <= previous_stamp_) return 0.0;
  return (newest_T_world_ego_.translation() - previous_T_world_ego_.translation()).head<2>().norm() /
         (newest_stamp_ - previous_stamp_);
}

double TimeLayeredMap::egoAcceleration() const {
  std::shared_lock lock(mutex_);
  if (!has_before_previous_ || newest_stamp_ <= previous_stamp_ || previous_stamp_ <= before_previous_stamp_)
    return 0.0;
  const double v1 =
      (newest_T_world_ego_.translation() - previous_T_world_ego_.translation()).head<2>().norm() /
      (newest_stamp_ - previous_stamp_);
  const double v0 =
      (previous_T_world_ego_.translation() - before_previous_T_world_ego_.translation()).head<2>().norm() /
      (previous_stamp_ - before_previous_stamp_);
  return std::clamp((v1 - v0) / (0.5 * (newest_stamp_ - before_previous_stamp_)), -20.0, 20.0);
}

const TimeLayeredMap::Layer* TimeLayeredMap::findLayer(int64_t key) const {
  auto it = layers_.find(key);
  return it == layers_.end() ? nullptr : it->second.get();
}

bool TimeLayeredMap::inWindow(const Eigen::Vector3f& p_world) const {
  if (!has_pose_) return false;
  const Eigen::Vector2f c = newest_T_world_ego_.translation().head<2>().cast<float>();
  return (p_world.head<2>() - c).squaredNorm() <= float(params_.window_radius * params_.window_radius);
}

namespace {
/// One layer's answer for the map voxel centred at `center_world`: its stored leaf's belief, or
/// the implicit one (unknown where no coverage saw it). Shared by the one-point and batched paths.
PointAnswer answerOfVoxel(const TimeLayeredMap::Layer& layer, const LayerNode* leaf,
                          const Eigen::Vector3f& center_world, const FusionParams& fp) {
  PointAnswer a;
  if (leaf) {
    const VoxelBelief b = layer.beliefOf(*leaf, center_world, fp);
    a.probability = sigmoid(b.log_odds);
    a.state = a.probability > fp.occupied_threshold ? VoxelState::kOccupied : VoxelState::kFree;
    a.cls = a.state == VoxelState::kOccupied ? b.cls : 0;
    a.flow_world = b.flow;
    return a;
  }
  bool covered = false;
  const float L = layer.implicitLogOdds(center_world, fp, &covered);
  if (!covered) return a;
  a.probability = sigmoid(L);
  a.state = a.probability > fp.occupied_threshold ? VoxelState::kOccupied : VoxelState::kFree;
  return a;
}
}  // namespace

PointAnswer TimeLayeredMap::answerAt(const Layer& layer, const Eigen::Vector3f& p_world) const {
  octomap::OcTreeKey key;
  if (!layer.tree->coordToKeyChecked(octomap::point3d(p_world.x(), p_world.y(), p_world.z()), key)) return {};
  return answerOfVoxel(layer, layer.tree->findLeaf(key), layer.tree->centerOf(key), params_.fusion);
}

PointAnswer TimeLayeredMap::answerAtTime(const Eigen::Vector3f& p_world, double t) const {
  if (!std::isfinite(t) || !inWindow(p_world)) return {};
  const double s = t / params_.layer_dt;
  const double k0f = std::floor(s + 1e-9);
  const double alpha = s - k0f;
  const int64_t k0 = int64_t(k0f);
  if (alpha < 1e-6 || alpha > 1.0 - 1e-6) {
    const Layer* layer = findLayer(alpha < 0.5 ? k0 : k0 + 1);
    return layer ? answerAt(*layer, p_world) : PointAnswer{};
  }
  const Layer* l0 = findLayer(k0);
  const Layer* l1 = findLayer(k0 + 1);
  if (!l0 || !l1) return {};
  const PointAnswer a0 = answerAt(*l0, p_world);
  const PointAnswer a1 = answerAt(*l1, p_world);
  if (a0.state == VoxelState::kUnknown || a1.state == VoxelState::kUnknown) return {};
  PointAnswer a;
  a.probability = float((1.0 - alpha) * a0.probability + alpha * a1.probability);
  a.state = a.probability > params_.fusion.occupied_threshold ? VoxelState::kOccupied : VoxelState::kFree;
  // Class and flow come from the nearer layer that is occupied there.
  const PointAnswer& near = alpha < 0.5 ? a0 : a1;
  const PointAnswer& far = alpha < 0.5 ? a1 : a0;
  const PointAnswer& src = near.state == VoxelState::kOccupied ? near : far;
  a.cls = a.state == VoxelState::kOccupied ? src.cls : 0;
  a.flow_world = src.flow_world;
  return a;
}

std::vector<PointAnswer> TimeLayeredMap::query(const std::vector<Eigen::Vector3d>& p_world, double t) const {
  std::shared_lock lock(mutex_);
  // A few points: answerAtTime each (the set-up below costs more than it saves: a single point
  // took 0.13 us that way instead of 0.11).
  constexpr size_t kResolvedOnceFrom = 8;
  if (p_world.size() < kResolvedOnceFrom) {
    std::vector<PointAnswer> few;
    few.reserve(p_world.size());
    for (const auto& p : p_world) few.push_back(answerAtTime(p.cast<float>(), t));
    return few;
  }
  std::vector<PointAnswer> out(p_world.size());
  // What answerAtTime resolves for every point, once: the layer(s) around t and the weight
  // between them, the window. The answers are answerAtTime's, point for point.
  const double s = t / params_.layer_dt;
  if (!has_pose_ || !std::isfinite(t) || !(std::abs(s) < 4e18)) return out;  // no layer that far
  const double k0f = std::floor(s + 1e-9);
  const double alpha = s - k0f;
  const int64_t k0 = int64_t(k0f);
  const bool single = alpha < 1e-6 || alpha > 1.0 - 1e-6;
  const Layer* l0 = single ? findLayer(alpha < 0.5 ? k0 : k0 + 1) : findLayer(k0);
  const Layer* l1 = single ? nullptr : findLayer(k0 + 1);
  if (!l0 || (!single && !l1)) return out;
  const Eigen::Vector2f c = newest_T_world_ego_.translation().head<2>().cast<float>();
  const float r2 = float(params_.window_radius * params_.window_radius);
  const FusionParams& fp = params_.fusion;
  LeafFinder f0(*l0->tree);
  std::optional<LeafFinder> f1;
  if (l1) f1.emplace(*l1->tree);
  // answerAt, with the key computed once for both layers (they share the map's resolution).
  auto answer = [&](const Layer& layer, LeafFinder& finder, const octomap::OcTreeKey& key) {
    return answerOfVoxel(layer, finder.find(key), keys_.centerOf(key), fp);
  };
  for (size_t i = 0; i < p_world.size(); ++i) {
    const Eigen::Vector3f p = p_world[i].cast<float>();
    if (!((p.head<2>() - c).squaredNorm() <= r2)) continue;
    octomap::OcTreeKey key;
    if (!keys_.coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), key)) continue;
    if (single) {
      out[i] = answer(*l0, f0, key);
      continue;
    }
    const PointAnswer a0 = answer(*l0, f0, key);
    const PointAnswer a1 = answer(*l1, *f1, key);
    if (a0.state == VoxelState::kUnknown || a1.state == VoxelState::kUnknown) continue;
    PointAnswer& a = out[i];
    a.probability = float((1.0 - alpha) * a0.probability + alpha * a1.probability);
    a.state = a.probability > fp.occupied_threshold ? VoxelState::kOccupied : VoxelState::kFree;
    const PointAnswer& near = alpha < 0.5 ? a0 : a1;
    const PointAnswer& far = alpha < 0.5 ? a1 : a0;
    const PointAnswer& src = near.state == VoxelState::kOccupied ? near : far;
    a.cls = a.state == VoxelState::kOccupied ? src.cls : 0;
    a.flow_world = src.flow_world;
  }
  return out;
}

std::vector<BoxAnswerVoxel> TimeLayeredMap::box(const Eigen::AlignedBox3d& box_world, double t,
                                                size_t max_voxels, bool* truncated) const {
  std::shared_lock lock(mutex_);
  std::vector<BoxAnswerVoxel> out;
  if (truncated) *truncated = false;
  const Eigen::AlignedBox3f box = box_world.cast<float>();
  // Only stored voxels can be occupied; collect candidates from the layer(s) around t.
  const double s = t / params_.layer_dt;
  // No layer lives that far from zero (or at NaN): answer nothing instead of overflowing the key
  // (fuzz_requests found a box time whose key conversion was undefined behaviour).
  if (!(std::abs(s) < 4e18)) return out;
  const int64_t k0 = int64_t(std::floor(s + 1e-9));
  std::vector<octomap::OcTreeKey> candidates;
  for (int64_t k : {k0, k0 + 1}) {
    const Layer* layer = findLayer(k);
    if (!layer) continue;
    layer->tree->forEachLeafIn(
        box, [&](const octomap::OcTreeKey& key, const LayerNode&) { candidates.push_back(key); });
  }
  std::sort(
      candidates.begin(), candidates.end(),
      [](const octomap::OcTreeKey& a, const octomap::OcTreeKey& b) { return mortonOf(a) < mortonOf(b); });
  candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
  for (const auto& key : candidates) {
    const Eigen::Vector3f c = keys_.centerOf(key);
    const PointAnswer a = answerAtTime(c, t);
    if (a.state != VoxelState::kOccupied) continue;
    if (out.size() >= max_voxels) {
      if (truncated) *truncated = true;
      break;
    }
    out.push_back({c, a.probability, a.cls});
  }
  return out;
}

std::vector<LayerSummary> TimeLayeredMap::layers() const {
  std::shared_lock lock(mutex_);
  std::vector<LayerSummary> out;
  for (const auto& [key, layer] : layers_)
    out.push_back({key, layer->t, layer->tree->leafCount(), layer->coverages.size(), layer->changed_at});
  return out;
}

std::optional<VoxelBelief> TimeLayeredMap::beliefAt(int64_t layer_key, const octomap::OcTreeKey& key) const {
  std::shared_lock lock(mutex_);
  const Layer* layer = findLayer(layer_key);
  if (!layer) return std::nullopt;
  if (const LayerNode* leaf = layer->tree->findLeaf(key))
    return layer->beliefOf(*leaf, layer->tree->centerOf(key), params_.fusion);
  bool covered = false;
  VoxelBelief b;
  b.log_odds = layer->implicitLogOdds(layer->tree->centerOf(key), params_.fusion, &covered);
  if (!covered) return std::nullopt;
  return b;
}

LayerCloud TimeLayeredMap::layerCloud(int64_t key, bool ego_frame, float min_probability) const {
  std::shared_lock lock(mutex_);
  return observedLocked(key, ego_frame, min_probability, false).occupied;
}

ObservedLayer TimeLayeredMap::observedLayer(int64_t key, bool ego_frame) const {
  std::shared_lock lock(mutex_);
  return observedLocked(key, ego_frame, 0.0f, true);
}

namespace {
/// The map voxels whose centres may lie in a layer's coverages and in the rolling window (a disc
/// of `radius` around `centre`): the union of the coverages' world boxes, cut to the disc's
/// square, as an inclusive key range. False when there is none.
bool coveredKeyRange(const std::vector<Coverage>& coverages, const LayerTree& keys,
                     const Eigen::Vector2f& centre, float radius, octomap::OcTreeKey* lo,
                     octomap::OcTreeKey* hi) {
  Eigen::AlignedBox3f seen;
  for (const Coverage& c : coverages) seen.extend(c.world_box);
  if (seen.isEmpty()) return false;
  seen.min().head<2>() = seen.min().head<2>().cwiseMax(centre - Eigen::Vector2f::Constant(radius));
  seen.max().head<2>() = seen.max().head<2>().cwiseMin(centre + Eigen::Vector2f::Constant(radius));
  if (seen.isEmpty()) return false;
  const Eigen::Vector3f a = seen.min(), b = seen.max();
  return keys.coordToKeyChecked(octomap::point3d(a.x(), a.y(), a.z()), *lo) &&
         keys.coordToKeyChecked(octomap::point3d(b.x(), b.y(), b.z()), *hi);
}
}  // namespace

ObservedLayer TimeLayeredMap::observedLocked(int64_t key, bool ego_frame, float min_probability,
                                             bool with_unstored) const {
  ObservedLayer out;
  for (LayerCloud* cloud : {&out.occupied, &out.implicit_occupied, &out.free}) {
    cloud->resolution = params_.resolution;
    cloud->frame = ego_frame ? "ego" : "world";
  }
  const Layer* layer = findLayer(key);
  if (!layer) return out;
  const Eigen::Isometry3f T_ego_world = newest_T_world_ego_.inverse().cast<float>();
  const FusionParams& fp = params_.fusion;
  auto add = [&](LayerCloud& cloud, Eigen::Vector3f c, const PointAnswer& a) {
    Eigen::Vector3f f = a.flow_world;
    if (ego_frame) {
      c = T_ego_world * c;
      f = T_ego_world.linear() * f;
    }
    cloud.points.push_back({c.x(), c.y(), c.z(), a.cls, a.probability, f.x(), f.y(), f.z(), float(layer->t)});
  };
  const float inf = std::numeric_limits<float>::infinity();
  layer->tree->forEachLeafIn(
      Eigen::AlignedBox3f(Eigen::Vector3f::Constant(-inf), Eigen::Vector3f::Constant(inf)),
      [&](const octomap::OcTreeKey& k, const LayerNode& n) {
        const Eigen::Vector3f c = layer->tree->centerOf(k);
        if (!inWindow(c)) return;
        PointAnswer a = answerOfVoxel(*layer, &n, c, fp);
        if (a.state == VoxelState::kOccupied) {
          if (a.probability >= min_probability) add(out.occupied, c, a);
        } else if (with_unstored) {
          a.flow_world.setZero();
          add(out.free, c, a);
        }
      });
  if (!with_unstored || !has_pose_) return out;
  // The voxels no frame reported: every one of the coverages' boxes that a coverage observed. The
  // key loop runs z fastest, so consecutive keys share most of their path for the LeafFinder.
  octomap::OcTreeKey lo, hi;
  const Eigen::Vector2f centre = newest_T_world_ego_.translation().head<2>().cast<float>();
  if (!coveredKeyRange(layer->coverages, keys_, centre, float(params_.window_radius), &lo, &hi)) return out;
  LeafFinder stored(*layer->tree);
  octomap::OcTreeKey k;
  for (unsigned x = lo[0]; x <= hi[0]; ++x)
    for (unsigned y = lo[1]; y <= hi[1]; ++y)
      for (unsigned z = lo[2]; z <= hi[2]; ++z) {
        k[0] = octomap::key_type(x), k[1] = octomap::key_type(y), k[2] = octomap::key_type(z);
        const Eigen::Vector3f c = keys_.centerOf(k);
        if (!inWindow(c) || stored.find(k)) continue;
        const PointAnswer a = answerOfVoxel(*layer, nullptr, c, fp);
        if (a.state != VoxelState::kUnknown)
          add(a.state == VoxelState::kOccupied ? out.implicit_occupied : out.free, c, a);
      }
  return out;
}

}  // namespace occ4d::server
