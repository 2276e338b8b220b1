// Flow queries: the flow at a point, and where its object will be later.
//
// Backward centripetal flow (docs/DESIGN.md "Grid and classes") points from a voxel at t to its
// instance's centre at t - dt. So for the instance around a point, mean(v) is its centre c_t and
// mean(v + flow(v)) is c_{t-dt}; their difference is its motion over the last step. To follow it
// forward, the object in the next layer is the set of voxels whose flow points back at c_t.

#include <cmath>
#include <deque>
#include <mutex>
#include <unordered_set>

#include "layer_internal.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::server {

namespace {

struct KeyHash {
  size_t operator()(const octomap::OcTreeKey& k) const { return size_t(mortonOf(k)); }
};

/// 26-connected occupied movable voxels around `seed` (at most max_voxels, within max_extent m).
std::vector<std::pair<Eigen::Vector3f, Eigen::Vector3f>> instanceAround(const TimeLayeredMap::Layer& layer,
                                                                        const FusionParams& fp,
                                                                        const octomap::OcTreeKey& seed,
                                                                        float threshold_log_odds,
                                                                        size_t max_voxels, float max_extent) {
  const LayerTree& tree = *layer.tree;
  std::vector<std::pair<Eigen::Vector3f, Eigen::Vector3f>> out;  // (centre, flow)
  std::unordered_set<octomap::OcTreeKey, KeyHash> seen;
  std::deque<octomap::OcTreeKey> frontier{seed};
  seen.insert(seed);
  const Eigen::Vector3f seed_c = tree.centerOf(seed);
  while (!frontier.empty() && out.size() < max_voxels) {
    const octomap::OcTreeKey k = frontier.front();
    frontier.pop_front();
    const LayerNode* n = tree.findLeaf(k);
    if (!n || !isMovableClass(n->cls)) continue;
    const Eigen::Vector3f c = tree.centerOf(k);
    if (layer.beliefOf(*n, c, fp).log_odds <= threshold_log_odds) continue;
    if ((c - seed_c).cwiseAbs().maxCoeff() > max_extent) continue;
    out.emplace_back(c, Eigen::Vector3f(n->flow[0], n->flow[1], n->flow[2]));
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          if (!dx && !dy && !dz) continue;
          const octomap::OcTreeKey nk{uint16_t(k[0] + dx), uint16_t(k[1] + dy), uint16_t(k[2] + dz)};
          if (seen.insert(nk).second) frontier.push_back(nk);
        }
  }
  return out;
}

}  // namespace

std::vector<FlowFollowAnswer> TimeLayeredMap::flow(const std::vector<Eigen::Vector3d>& p_world, double t,
                                                   double follow_dt) const {
  std::shared_lock lock(mutex_);
  const double dt = params_.layer_dt;
  const float thr_L = logit(params_.fusion.occupied_threshold);
  constexpr size_t kMaxInstanceVoxels = 20000;
  constexpr float kMaxExtent = 8.0f;       // half-size of the largest instance we follow (bus, trailer)
  constexpr float kMatchTolerance = 1.0f;  // m between a flow target and the previous centre

  std::vector<FlowFollowAnswer> out;
  out.reserve(p_world.size());
  for (const auto& pd : p_world) {
    const Eigen::Vector3f p = pd.cast<float>();
    FlowFollowAnswer ans;
    ans.at = answerAtTime(p, t);
    if (ans.at.state != VoxelState::kOccupied) {
      out.push_back(ans);
      continue;
    }
    if (!isMovableClass(ans.at.cls)) {
      ans.future_valid = true;  // static structure stays where it is in the world frame
      ans.future_position = p;
      out.push_back(ans);
      continue;
    }
    // Start at the layer nearest to t.
    int64_t k = layerKey(t, dt);
    const Layer* layer = findLayer(k);
    octomap::OcTreeKey seed;
    if (!layer || !layer->tree->coordToKeyChecked(octomap::point3d(p.x(), p.y(), p.z()), seed)) {
      out.push_back(ans);
      continue;
    }
    const auto inst = instanceAround(*layer, params_.fusion, seed, thr_L, kMaxInstanceVoxels, kMaxExtent);
    if (inst.empty()) {
      out.push_back(ans);
      continue;
    }
    Eigen::Vector3f c_now = Eigen::Vector3f::Zero(), c_before = Eigen::Vector3f::Zero();
    for (const auto& [c, f] : inst) {
      c_now += c;
      c_before += c + f;
    }
    c_now /= float(inst.size());
    c_before /= float(inst.size());
    Eigen::Vector3f velocity = (c_now - c_before) / float(dt);
    ans.velocity_world = velocity;

    const Eigen::Vector3f c_start = c_now;
    const double t_start = double(k) * dt;
    const double t_goal = t + std::max(0.0, follow_dt);
    double t_cur = t_start;
    Eigen::Vector3f c_cur = c_now;
    Eigen::Vector3f c_goal = c_cur + velocity * float(t_goal - t_cur);
    while (t_cur + 1e-9 < t_goal) {
      const Layer* next = findLayer(k + 1);
      Eigen::Vector3f c_next = c_cur + velocity * float(dt);
      if (next) {
        // The next layer's voxels whose flow points back at our centre are our object.
        const float r = kMaxExtent + velocity.norm() * float(dt);
        const Eigen::AlignedBox3f search(c_next - Eigen::Vector3f::Constant(r),
                                         c_next + Eigen::Vector3f::Constant(r));
        Eigen::Vector3f sum = Eigen::Vector3f::Zero();
        size_t n = 0;
        next->tree->forEachLeafIn(search, [&](const octomap::OcTreeKey& key, const LayerNode& node) {
          if (!isMovableClass(node.cls)) return;
          const Eigen::Vector3f v = next->tree->centerOf(key);
          if (next->beliefOf(node, v, params_.fusion).log_odds <= thr_L) return;
          const Eigen::Vector3f target = v + Eigen::Vector3f(node.flow[0], node.flow[1], node.flow[2]);
          if ((target - c_cur).norm() > kMatchTolerance) return;
          sum += v;
          ++n;
        });
        if (n > 0) {
          c_next = sum / float(n);
          velocity = (c_next - c_cur) / float(dt);
        }
      }
      const double t_next = t_cur + dt;
      if (t_next >= t_goal - 1e-9) {
        const float a = float((t_goal - t_cur) / dt);
        c_goal = c_cur + a * (c_next - c_cur);
        break;
      }
      c_cur = c_next;
      t_cur = t_next;
      ++k;
    }
    if (t_goal <= t_start) c_goal = c_start + velocity * float(t_goal - t_start);
    ans.future_valid = true;
    ans.future_position = p + (c_goal - c_start);
    out.push_back(ans);
  }
  return out;
}

}  // namespace occ4d::server
