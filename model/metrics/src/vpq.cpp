#include "occ4d/metrics/vpq.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <tuple>

namespace occ4d::metrics {

Status VpqParams::isValid() const {
  std::string why;
  if (!(centre_threshold >= 0.0f && centre_threshold < 1.0f)) why += "centre_threshold must be in [0,1); ";
  if (nms_kernel < 1 || nms_kernel % 2 == 0) why += "nms_kernel must be odd and >= 1; ";
  if (max_centres < 1) why += "max_centres must be >= 1; ";
  if (!(merge_distance >= 0.0f)) why += "merge_distance must be >= 0; ";
  if (!(iou_threshold >= 0.0f && iou_threshold < 1.0f)) why += "iou_threshold must be in [0,1); ";
  if (why.empty()) return Status::success();
  return Status::error(why.substr(0, why.size() - 2));
}

namespace {

// A dense scratch array over the whole grid, reused between calls of one thread; only the entries
// written are reset afterwards, so a call costs O(listed voxels) after the first allocation.
template <typename T>
class DenseScratch {
 public:
  T* acquire(int64_t n, T empty) {
    if (int64_t(data_.size()) < n || empty_ != empty) data_.assign(size_t(n), empty);
    empty_ = empty;
    return data_.data();
  }
  void release(const std::vector<uint32_t>& touched) {
    for (uint32_t i : touched) data_[i] = empty_;
  }

 private:
  std::vector<T> data_;
  T empty_{};
};

thread_local DenseScratch<float> tl_prob;
thread_local DenseScratch<int32_t> tl_slot;
thread_local DenseScratch<uint32_t> tl_ids;

int findRoot(std::vector<int>& parent, int i) {
  while (parent[size_t(i)] != i) {
    parent[size_t(i)] = parent[size_t(parent[size_t(i)])];
    i = parent[size_t(i)];
  }
  return i;
}

}  // namespace

std::vector<Eigen::Vector3f> findInstanceCentres(const GridSpec& grid,
                                                 const std::vector<MovableVoxel>& present,
                                                 const VpqParams& params) {
  const int64_t n = grid.numVoxels();
  float* prob = tl_prob.acquire(n, -1.0f);
  std::vector<uint32_t> touched;
  touched.reserve(present.size());
  for (const MovableVoxel& v : present) {
    if (int64_t(v.index) >= n) continue;
    prob[v.index] = v.probability;
    touched.push_back(v.index);
  }

  // NMS: as F.threshold(p, thr, -1) then "p == maxpool(p)" in Cam4DOcc; ties survive.
  const int r = params.nms_kernel / 2;
  std::vector<uint32_t> candidates;
  for (const MovableVoxel& v : present) {
    if (int64_t(v.index) >= n || !(v.probability > params.centre_threshold)) continue;
    const Eigen::Vector3i c = grid.cellOfIndex(v.index);
    bool is_max = true;
    for (int dx = -r; dx <= r && is_max; ++dx)
      for (int dy = -r; dy <= r && is_max; ++dy)
        for (int dz = -r; dz <= r; ++dz) {
          const Eigen::Vector3i q = c + Eigen::Vector3i(dx, dy, dz);
          if (!grid.containsCell(q)) continue;
          if (prob[grid.linearIndex(q)] > v.probability) {
            is_max = false;
            break;
          }
        }
    if (is_max) candidates.push_back(v.index);
  }
  tl_prob.release(touched);
  std::sort(candidates.begin(), candidates.end());

  // Plateaus: 26-connected candidates become one (their centroid, the blob's highest score).
  int32_t* slot = tl_slot.acquire(n, -1);
  for (size_t i = 0; i < candidates.size(); ++i) slot[candidates[i]] = int32_t(i);
  std::vector<int> parent(candidates.size());
  std::iota(parent.begin(), parent.end(), 0);
  for (size_t i = 0; i < candidates.size(); ++i) {
    const Eigen::Vector3i c = grid.cellOfIndex(candidates[i]);
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const Eigen::Vector3i q = c + Eigen::Vector3i(dx, dy, dz);
          if (!grid.containsCell(q)) continue;
          const int32_t j = slot[grid.linearIndex(q)];
          if (j < 0) continue;
          const int a = findRoot(parent, int(i)), b = findRoot(parent, j);
          if (a != b) parent[size_t(std::max(a, b))] = std::min(a, b);
        }
  }
  tl_slot.release(candidates);

  struct Blob {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    float score = 0.0f;
  };
  std::map<int, Blob> blobs;  // ordered by root (lowest candidate index): deterministic
  {
    // Scores are needed per candidate; look them up from the input (both sorted by index).
    std::vector<MovableVoxel> sorted = present;
    std::sort(sorted.begin(), sorted.end(),
              [](const MovableVoxel& a, const MovableVoxel& b) { return a.index < b.index; });
    size_t k = 0;
    for (size_t i = 0; i < candidates.size(); ++i) {
      while (sorted[k].index < candidates[i]) ++k;
      Blob& b = blobs[findRoot(parent, int(i))];
      b.sum += grid.centerOfIndex(candidates[i]).cast<double>();
      ++b.count;
      b.score = std::max(b.score, sorted[k].probability);
    }
  }
  std::vector<Eigen::Vector3f> centre;
  std::vector<float> score;
  for (const auto& [root, b] : blobs) {
    (void)root;
    centre.push_back((b.sum / b.count).cast<float>());
    score.push_back(b.score);
  }

  // Centre clustering: each centre becomes the mean of those within merge_distance.
  std::vector<Eigen::Vector3f> merged;
  std::vector<float> merged_score;
  std::vector<Eigen::Vector3i> merged_cell;
  for (size_t i = 0; i < centre.size(); ++i) {
    Eigen::Vector3f sum = Eigen::Vector3f::Zero();
    int cnt = 0;
    float best = 0.0f;
    for (size_t j = 0; j < centre.size(); ++j)
      if ((centre[j] - centre[i]).norm() < params.merge_distance || i == j) {
        sum += centre[j];
        ++cnt;
        best = std::max(best, score[j]);
      }
    const Eigen::Vector3f m = sum / float(cnt);
    const Eigen::Vector3i cell = grid.cellOf(m);
    // Duplicates are the same voxel after merging (Cam4DOcc: unique of the rounded centres).
    if (std::find(merged_cell.begin(), merged_cell.end(), cell) != merged_cell.end()) continue;
    merged.push_back(m);
    merged_score.push_back(best);
    merged_cell.push_back(cell);
  }
  std::vector<size_t> order(merged.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return merged_score[a] > merged_score[b]; });
  if (int(order.size()) > params.max_centres) order.resize(size_t(params.max_centres));
  std::vector<Eigen::Vector3f> out;
  for (size_t i : order) out.push_back(merged[i]);
  return out;
}

std::vector<std::vector<uint32_t>> predictInstances(const GridSpec& grid,
                                                    const std::vector<std::vector<MovableVoxel>>& frames,
                                                    const VpqParams& params) {
  std::vector<std::vector<uint32_t>> ids(frames.size());
  if (frames.empty()) return ids;
  const std::vector<Eigen::Vector3f> centres = findInstanceCentres(grid, frames[0], params);

  // Present: group by flow to the nearest centre (Cam4DOcc group_pixels).
  ids[0].assign(frames[0].size(), 0);
  if (!centres.empty()) {
    for (size_t i = 0; i < frames[0].size(); ++i) {
      const Eigen::Vector3f target = grid.centerOfIndex(frames[0][i].index) + frames[0][i].flow;
      float best = std::numeric_limits<float>::max();
      uint32_t best_id = 0;
      for (size_t c = 0; c < centres.size(); ++c) {
        const float d = (centres[c] - target).squaredNorm();
        if (d < best) {
          best = d;
          best_id = uint32_t(c + 1);
        }
      }
      ids[0][i] = best_id;
    }
  }

  // Future: warp the previous frame's ids along the backward flow (nearest voxel).
  const int64_t n = grid.numVoxels();
  uint32_t* prev = tl_ids.acquire(n, 0u);
  std::vector<uint32_t> touched;
  for (size_t t = 1; t < frames.size(); ++t) {
    tl_ids.release(touched);
    touched.clear();
    for (size_t i = 0; i < frames[t - 1].size(); ++i) {
      const uint32_t idx = frames[t - 1][i].index;
      if (int64_t(idx) >= n) continue;
      prev[idx] = ids[t - 1][i];
      touched.push_back(idx);
    }
    ids[t].assign(frames[t].size(), 0);
    for (size_t i = 0; i < frames[t].size(); ++i) {
      const Eigen::Vector3f target = grid.centerOfIndex(frames[t][i].index) + frames[t][i].flow;
      if (!target.allFinite()) continue;
      const Eigen::Vector3i cell = grid.cellOf(target);
      if (grid.containsCell(cell)) ids[t][i] = prev[grid.linearIndex(cell)];
    }
  }
  tl_ids.release(touched);
  return ids;
}

PanopticCounts matchFrame(const std::vector<InstanceVoxel>& gt, const std::vector<MovableVoxel>& pred,
                          const std::vector<uint32_t>& pred_ids, std::map<uint32_t, uint32_t>& id_mapping,
                          float iou_threshold) {
  std::map<uint32_t, uint64_t> gt_area, pred_area;
  std::map<std::pair<uint32_t, uint32_t>, uint64_t> inter;
  for (const InstanceVoxel& v : gt)
    if (v.id) ++gt_area[v.id];
  for (size_t i = 0; i < pred.size(); ++i)
    if (pred_ids[i]) ++pred_area[pred_ids[i]];
  size_t i = 0, j = 0;
  while (i < gt.size() && j < pred.size()) {
    if (gt[i].index < pred[j].index) {
      ++i;
    } else if (pred[j].index < gt[i].index) {
      ++j;
    } else {
      if (gt[i].id && pred_ids[j]) ++inter[{gt[i].id, pred_ids[j]}];
      ++i;
      ++j;
    }
  }
  struct Pair {
    double iou;
    uint32_t g, p;
  };
  std::vector<Pair> pairs;
  for (const auto& [key, c] : inter) {
    const double uni = double(gt_area[key.first] + pred_area[key.second] - c);
    const double iou = double(c) / uni;
    if (iou > iou_threshold) pairs.push_back({iou, key.first, key.second});
  }
  std::stable_sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.iou > b.iou; });

  PanopticCounts r;
  std::map<uint32_t, bool> gt_matched, pred_matched;
  for (const Pair& pr : pairs) {
    if (gt_matched[pr.g] || pred_matched[pr.p]) continue;
    gt_matched[pr.g] = pred_matched[pr.p] = true;
    auto it = id_mapping.find(pr.g);
    if (it != id_mapping.end() && it->second != pr.p) {
      // Not temporally consistent: the ground-truth instance was tracked by another id before.
      ++r.fp;
      ++r.fn;
      it->second = pr.p;
      continue;
    }
    ++r.tp;
    r.iou_sum += pr.iou;
    id_mapping[pr.g] = pr.p;
  }
  for (const auto& [g, a] : gt_area) {
    (void)a;
    if (!gt_matched[g]) ++r.fn;
  }
  for (const auto& [p, a] : pred_area) {
    (void)a;
    if (!pred_matched[p]) ++r.fp;
  }
  return r;
}

PanopticCounts VpqAccumulator::addSample(const GridSpec& grid,
                                         const std::vector<std::vector<InstanceVoxel>>& gt,
                                         const std::vector<std::vector<MovableVoxel>>& pred) {
  const std::vector<std::vector<uint32_t>> ids = predictInstances(grid, pred, params_);
  std::map<uint32_t, uint32_t> mapping;
  PanopticCounts sample;
  const size_t steps = std::min(gt.size(), pred.size());
  for (size_t t = 0; t < steps; ++t)
    sample += matchFrame(gt[t], pred[t], ids[t], mapping, params_.iou_threshold);
  totals_ += sample;
  if (sample.denominator() > 0.0) {
    sum_ += sample.iou_sum / sample.denominator();  // eq. 4 over t = 0..f
    ++scored_;
  } else {
    ++skipped_;
  }
  return sample;
}

double VpqAccumulator::vpq() const {
  return scored_ ? sum_ / scored_ : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace occ4d::metrics
