#include "occ4d/forecast/learned.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include "dense_index.hpp"
#include "occ4d/model/classes.hpp"

// The compiled-in model (learned_model.S, .incbin of model/learned/learned.onnx).
extern "C" const char occ4d_learned_model_begin[];
extern "C" const char occ4d_learned_model_end[];

namespace occ4d::forecast {

namespace {

using L = LearnedLayout;

constexpr int kCols = L::kNx * L::kNy;

int bandOf(int z) {
  for (int b = 0; b < 3; ++b)
    if (z < L::kBandEnd[b]) return b;
  return 2;
}

float sigmoid(float v) { return 1.0f / (1.0f + std::exp(-v)); }

// Steps past the network's kSteps (up to twice as many; the planner asks for 6 = 3 s) move its last
// step's objects on by their mean flow.
constexpr int kMaxSteps = 2 * L::kSteps;

// Flow that the instance grouping can follow. occ4d::metrics::predictInstances (VPQ_f) and the
// server give a future voxel the id of the voxel one step earlier at its position + flow, and a
// cell empty there gives none; the network regresses each column's flow on its own, so its
// targets often land beside the previous step's voxels. Each movable column of `cur` points
// instead at the previous step's movable column nearest its own target (within `radius`
// columns; the nearest listed layer to the voxel's own), or keeps its flow if there is none.
void linkFlow(const GridSpec& grid, const std::vector<VoxelReport>& prev, std::vector<VoxelReport>& cur,
              int radius) {
  thread_local std::vector<uint16_t> layers_prev;  // per column: bit z set = movable voxel at t-1
  thread_local std::vector<int> target;            // per column of cur: column to point at, -1 = keep
  layers_prev.assign(kCols, 0);
  target.assign(kCols, -2);
  for (const VoxelReport& v : prev)
    if (isMovableClass(v.cls)) {
      const Eigen::Vector3i c = grid.cellOfIndex(v.index);
      layers_prev[size_t(c.x() * L::kNy + c.y())] |= uint16_t(1u << c.z());
    }
  const float sx = grid.voxel_size.x(), sy = grid.voxel_size.y();
  for (VoxelReport& v : cur) {
    if (!isMovableClass(v.cls) || !v.flow.allFinite()) continue;
    const Eigen::Vector3i c = grid.cellOfIndex(v.index);
    const int col = c.x() * L::kNy + c.y();
    if (target[size_t(col)] == -2) {
      // The columns of one step share their flow in x, y: one search per column.
      const float x = float(c.x()) + 0.5f + v.flow.x() / sx, y = float(c.y()) + 0.5f + v.flow.y() / sy;
      const int cx = int(std::floor(x)), cy = int(std::floor(y));
      int best = -1;
      float best_d = std::numeric_limits<float>::max();
      for (int dx = -radius; dx <= radius; ++dx)
        for (int dy = -radius; dy <= radius; ++dy) {
          const int nx = cx + dx, ny = cy + dy;
          if (nx < 0 || ny < 0 || nx >= L::kNx || ny >= L::kNy || !layers_prev[size_t(nx * L::kNy + ny)])
            continue;
          const float ex = float(nx) + 0.5f - x, ey = float(ny) + 0.5f - y;
          if (ex * ex + ey * ey < best_d) {
            best_d = ex * ex + ey * ey;
            best = nx * L::kNy + ny;
          }
        }
      target[size_t(col)] = best;
    }
    const int t = target[size_t(col)];
    if (t < 0) continue;
    const unsigned bits = layers_prev[size_t(t)];
    int z = -1;
    for (int k = 0; k < L::kNz; ++k)
      if (((bits >> k) & 1u) && (z < 0 || std::abs(k - c.z()) < std::abs(z - c.z()))) z = k;
    v.flow = grid.centerOfIndex(grid.linearIndex({t / L::kNy, t % L::kNy, z})) - grid.centerOfIndex(v.index);
  }
}

/// Labels with `id` the 8-connected group of BEV columns that `start` belongs to: the columns
/// `member` accepts that `label` has not labelled yet (`label` < 0), calling visit(column) once
/// for each (`stack`: the caller's scratch).
template <typename Member, typename Visit>
void labelGroup(int start, int id, std::vector<int>& label, std::vector<int>& stack, const Member& member,
                const Visit& visit) {
  label[size_t(start)] = id;
  stack.assign(1, start);
  while (!stack.empty()) {
    const int c = stack.back();
    stack.pop_back();
    visit(c);
    const int x = c / L::kNy, y = c % L::kNy;
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= L::kNx || ny >= L::kNy) continue;
        const int m = nx * L::kNy + ny;
        if (label[size_t(m)] >= 0 || !member(m)) continue;
        label[size_t(m)] = id;
        stack.push_back(m);
      }
  }
}

}  // namespace

void encodeLearnedInput(const std::vector<ObservedFrame>& history, const std::vector<Eigen::Vector2d>& ego_xy,
                        std::vector<float>& input) {
  input.assign(size_t(L::kInChannels) * kCols, 0.0f);
  const GridSpec grid = GridSpec::coarse();
  const ObservedFrame& present = history.back();
  const Eigen::Isometry3d T_present_world = present.T_world_ego.inverse();
  std::vector<int> top(kCols), bot(kCols), flow_count(kCols);
  std::vector<float> flow_x(kCols), flow_y(kCols);
  for (int k = 0; k < L::kFrames; ++k) {
    // Frame k of the network is history[size - kFrames + k]; a short history repeats its oldest.
    const int h = std::max(0, int(history.size()) - L::kFrames + k);
    const ObservedFrame& f = history[size_t(h)];
    const Eigen::Isometry3f T = (T_present_world * f.T_world_ego).cast<float>();
    const bool same = f.grid == grid && T.isApprox(Eigen::Isometry3f::Identity(), 1e-6f);
    float* ch = input.data() + size_t(k) * L::kPerFrame * kCols;
    std::fill(top.begin(), top.end(), 0);
    std::fill(bot.begin(), bot.end(), L::kNz);
    std::fill(flow_count.begin(), flow_count.end(), 0);
    std::fill(flow_x.begin(), flow_x.end(), 0.0f);
    std::fill(flow_y.begin(), flow_y.end(), 0.0f);
    for (const VoxelReport& v : f.occupancy.voxels) {
      if (v.index >= f.grid.numVoxels()) continue;
      Eigen::Vector3i c;
      Eigen::Vector3f flow = v.flow;
      if (same) {
        c = grid.cellOfIndex(v.index);
      } else {
        c = grid.cellOf(T * f.grid.centerOfIndex(v.index));
        if (!grid.containsCell(c)) continue;
        flow = T.linear() * flow;
      }
      const int col = c.x() * L::kNy + c.y();
      const float p = std::clamp(v.probability, 0.0f, 1.0f);
      if (isMovableClass(v.cls)) {
        ch[col] = std::max(ch[col], p);
        top[size_t(col)] = std::max(top[size_t(col)], c.z() + 1);
        bot[size_t(col)] = std::min(bot[size_t(col)], c.z());
        if (flow.allFinite()) {
          // The Python encoder averages the flow of every movable voxel the observation lists
          // with a flow (the simulator lists one per movable voxel).
          flow_x[size_t(col)] += flow.x();
          flow_y[size_t(col)] += flow.y();
          ++flow_count[size_t(col)];
        }
      } else if (isStaticClass(v.cls)) {
        float& s = ch[size_t(5 + bandOf(c.z())) * kCols + size_t(col)];
        s = std::max(s, p);
      }
    }
    for (int col = 0; col < kCols; ++col) {
      if (top[size_t(col)] > 0) {
        ch[kCols + col] = float(top[size_t(col)]) / L::kNz;
        ch[2 * kCols + col] = float(bot[size_t(col)]) / L::kNz;
      }
      if (flow_count[size_t(col)] > 0) {
        ch[3 * kCols + col] = flow_x[size_t(col)] / float(flow_count[size_t(col)]) / L::kFlowScale;
        ch[4 * kCols + col] = flow_y[size_t(col)] / float(flow_count[size_t(col)]) / L::kFlowScale;
      }
    }
  }
  float* act = input.data() + size_t(L::kFrames) * L::kPerFrame * kCols;
  for (int j = 0; j < L::kSteps && j < int(ego_xy.size()); ++j)
    for (int a = 0; a < 2; ++a)
      std::fill_n(act + size_t(2 * j + a) * kCols, kCols, float(ego_xy[size_t(j)][a]) / L::kActionScale);
}

struct LearnedForecaster::Network {
  cv::dnn::Net net;
};

LearnedForecaster::LearnedForecaster(std::unique_ptr<Network> net, LearnedParams params)
    : net_(std::move(net)), params_(params) {}

LearnedForecaster::~LearnedForecaster() = default;

StatusOr<std::unique_ptr<LearnedForecaster>> LearnedForecaster::create(const std::string& onnx,
                                                                       LearnedParams params) {
  auto fail = [](const std::string& m) { return Status::error(m); };
  if (onnx.empty()) return fail("the ONNX model is empty");
  auto net = std::make_unique<Network>();
  try {
    net->net = cv::dnn::readNetFromONNX(onnx.data(), onnx.size());
    if (net->net.empty()) return fail("OpenCV dnn could not build a network from the ONNX model");
    net->net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net->net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  } catch (const cv::Exception& e) {
    return fail(std::string("not a usable ONNX model: ") + e.what());
  }
  std::unique_ptr<LearnedForecaster> fc(new LearnedForecaster(std::move(net), params));
  // One pass on an empty scene checks that the network fits the layout (a model for another
  // grid or horizon fails here, at startup, not at the first observation).
  std::vector<float> in(size_t(L::kInChannels) * kCols, 0.0f), out;
  try {
    fc->runNetwork(in, out);
  } catch (const std::exception& e) {
    return fail(std::string("the ONNX model does not run on a (1, ") + std::to_string(L::kInChannels) + ", " +
                std::to_string(L::kNx) + ", " + std::to_string(L::kNy) + ") input: " + e.what());
  }
  return fc;
}

void LearnedForecaster::runNetwork(const std::vector<float>& input, std::vector<float>& output) const {
  std::lock_guard<std::mutex> lock(mutex_);
  // OpenCV's thread count is process-wide; it is set for this pass and not restored (the learned
  // planner's scorer sets 1 the same way): a restore by one caller could re-enable OpenCV's pool
  // under another caller's pass.
  // Only when it differs: with Debian's TBB backend each cv::setNumThreads call rebuilds
  // OpenCV's task arena (the learned planner's scorer does the same check).
  if (cv::getNumThreads() != params_.threads) cv::setNumThreads(params_.threads);
  const int shape[4] = {1, L::kInChannels, L::kNx, L::kNy};
  const cv::Mat blob(4, shape, CV_32F, const_cast<float*>(input.data()));
  net_->net.setInput(blob);
  cv::Mat y = net_->net.forward();
  if (y.dims != 4 || y.size[0] != 1 || y.size[1] != L::kOutChannels || y.size[2] != L::kNx ||
      y.size[3] != L::kNy || y.type() != CV_32F)
    throw std::runtime_error("output is not (1, " + std::to_string(L::kOutChannels) + ", " +
                             std::to_string(L::kNx) + ", " + std::to_string(L::kNy) + ") float");
  if (!y.isContinuous()) y = y.clone();
  output.assign(y.ptr<float>(), y.ptr<float>() + y.total());
}

Status LearnedForecaster::forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                                   const Horizon& horizon, const GridSpec& grid, ForecastResult& out) const {
  if (Status st = checkRequest(history, action, horizon, grid); !st.ok()) return st;
  if (grid != GridSpec::coarse())
    return Status::error(
        "the learned forecaster runs on the grid it was trained on: 200x200x16 at 0.512 m x "
        "0.512 m x 0.5 m from (-51.2, -51.2, -5) (GridSpec::coarse())");
  if (horizon.steps > uint32_t(kMaxSteps))
    return Status::error("the learned forecaster forecasts at most " + std::to_string(kMaxSteps) +
                         " steps (its network predicts " + std::to_string(L::kSteps) + "), got " +
                         std::to_string(horizon.steps));
  if (std::abs(horizon.dt - L::kDt) > 1e-6)
    return Status::error("the learned forecaster was trained at dt = 0.5 s, got " +
                         std::to_string(horizon.dt));
  const ObservedFrame& present = history.back();
  detail::prepareResult(out, horizon.steps);
  out.frame.source_id = std::string(name());
  out.frame.stamp = present.stamp;
  out.frame.dt = horizon.dt;
  out.frame.T_world_ego = present.T_world_ego;
  out.frame.grid = grid;
  // The network was trained with f = 4; the ego positions of all four steps condition it.
  const Horizon full{uint32_t(L::kSteps), L::kDt};
  const std::vector<Eigen::Isometry3d> rel = egoRelativePoses(history, action, full, params_.ego);
  std::vector<Eigen::Vector2d> ego_xy;
  for (size_t j = 1; j < rel.size(); ++j) ego_xy.push_back(rel[j].translation().head<2>());
  out.T_world_ego_future = egoFuturePoses(history, action, horizon, params_.ego);

  thread_local std::vector<float> input, output;
  encodeLearnedInput(history, ego_xy, input);
  runNetwork(input, output);

  // The present on the output grid (the present frame's own voxels when grids agree).
  thread_local std::vector<VoxelReport> present_voxels;
  present_voxels.clear();
  if (present.grid == grid) {
    present_voxels = present.occupancy.voxels;
  } else {
    detail::DenseIndex& map = detail::DenseIndex::forThread(0, grid.numVoxels());
    detail::ClearOnExit clear{map};
    for (const VoxelReport& v : present.occupancy.voxels) {
      const auto cell = grid.indexOf(present.grid.centerOfIndex(v.index));
      if (!cell) continue;
      const uint32_t s = map.get(*cell);
      if (s == 0) {
        present_voxels.push_back(v);
        present_voxels.back().index = *cell;
        map.set(*cell, uint32_t(present_voxels.size()));
      } else if (v.probability > present_voxels[s - 1].probability) {
        present_voxels[s - 1] = v;
        present_voxels[s - 1].index = *cell;
      }
    }
  }
  out.frame.steps[0].occupancy.free_probability = present.occupancy.free_probability;
  out.frame.steps[0].occupancy.voxels = present_voxels;

  // Classes of predicted movable columns: the class of the present movable column nearest to
  // where the predicted flow, followed back step by step, says the object was now (multi-source
  // breadth-first search over the present movable columns). Cars when nothing movable is seen.
  // The same search names that present column (nearest_src, at nearest_d columns), whose
  // object's observed height range gives the predicted column its layers (object_heights).
  thread_local std::vector<uint8_t> nearest_cls;
  thread_local std::vector<float> best_p;
  thread_local std::vector<int> nearest_src, nearest_d;
  nearest_cls.assign(kCols, 0);
  best_p.assign(kCols, -1.0f);
  nearest_src.assign(kCols, -1);
  nearest_d.assign(kCols, std::numeric_limits<int>::max());
  // Per present movable column: lowest and highest observed movable layer.
  thread_local std::vector<int8_t> col_lo, col_hi;
  col_lo.assign(kCols, int8_t(L::kNz));
  col_hi.assign(kCols, int8_t(-1));
  std::deque<int> queue;
  for (const VoxelReport& v : present_voxels) {
    if (!isMovableClass(v.cls)) continue;
    const Eigen::Vector3i c = grid.cellOfIndex(v.index);
    const int col = c.x() * L::kNy + c.y();
    if (best_p[size_t(col)] < 0.0f) {
      queue.push_back(col);
      nearest_src[size_t(col)] = col;
      nearest_d[size_t(col)] = 0;
    }
    if (v.probability > best_p[size_t(col)]) {
      best_p[size_t(col)] = v.probability;
      nearest_cls[size_t(col)] = v.cls;
    }
    col_lo[size_t(col)] = int8_t(std::min(int(col_lo[size_t(col)]), c.z()));
    col_hi[size_t(col)] = int8_t(std::max(int(col_hi[size_t(col)]), c.z()));
  }
  // Present objects: 8-connected groups of present movable columns, each with the lowest and
  // highest layer observed over the group.
  thread_local std::vector<int> obj_of;
  thread_local std::vector<std::pair<int, int>> obj_range;
  obj_of.assign(kCols, -1);
  obj_range.clear();
  if (params_.object_heights) {
    std::vector<int> stack;
    for (const int start : queue) {
      if (obj_of[size_t(start)] >= 0) continue;
      const int id = int(obj_range.size());
      std::pair<int, int> range(L::kNz, -1);
      labelGroup(
          start, id, obj_of, stack, [&](int m) { return col_hi[size_t(m)] >= 0; },
          [&](int c) {
            range.first = std::min(range.first, int(col_lo[size_t(c)]));
            range.second = std::max(range.second, int(col_hi[size_t(c)]));
          });
      obj_range.push_back(range);
    }
  }
  while (!queue.empty()) {
    const int col = queue.front();
    queue.pop_front();
    const int x = col / L::kNy, y = col % L::kNy;
    const int nb[4][2] = {{x - 1, y}, {x + 1, y}, {x, y - 1}, {x, y + 1}};
    for (const auto& n : nb) {
      if (n[0] < 0 || n[1] < 0 || n[0] >= L::kNx || n[1] >= L::kNy) continue;
      const int m = n[0] * L::kNy + n[1];
      if (nearest_cls[size_t(m)] != 0) continue;
      nearest_cls[size_t(m)] = nearest_cls[size_t(col)];
      nearest_src[size_t(m)] = nearest_src[size_t(col)];
      nearest_d[size_t(m)] = nearest_d[size_t(col)] + 1;
      queue.push_back(m);
    }
  }
  const float cell_x = grid.voxel_size.x(), cell_y = grid.voxel_size.y();
  auto channel = [&](uint32_t j, int c) {
    j = std::min(j, uint32_t(L::kSteps));
    return output.data() + (size_t(j - 1) * L::kPerStep + size_t(c)) * kCols;
  };

  // Cells the present's static voxels hold; a predicted mover does not overwrite them, so every
  // step lists each cell once.
  thread_local std::vector<uint8_t> static_cell;
  static_cell.assign(size_t(grid.numVoxels()), 0);
  for (const VoxelReport& v : present_voxels)
    if (!isMovableClass(v.cls)) static_cell[v.index] = 1;

  // Steps past the network's horizon: step kSteps's movable columns move on at constant velocity.
  // The flow is backward centripetal (from a voxel to its instance's centre one step earlier), so
  // one column's flow also holds its offset from the centre; the mean over an object's columns is
  // minus the object's motion per step. Objects are the 8-connected groups of emitted columns.
  thread_local std::vector<int> group;               // per column of step kSteps: group id, -1 = not emitted
  thread_local std::vector<Eigen::Vector2f> motion;  // per group: columns per step (x, y)
  group.assign(kCols, -1);
  motion.clear();
  if (horizon.steps > uint32_t(L::kSteps)) {
    const float* logit = channel(L::kSteps, 0);
    const float* fx = channel(L::kSteps, 1);
    const float* fy = channel(L::kSteps, 2);
    std::vector<int> stack;
    for (int col = 0; col < kCols; ++col) {
      if (group[size_t(col)] >= 0 || !(sigmoid(logit[col] - params_.logit_offset) >= params_.emit_threshold))
        continue;
      const int id = int(motion.size());
      Eigen::Vector2d sum(0.0, 0.0);
      int n = 0;
      labelGroup(
          col, id, group, stack,
          [&](int m) { return sigmoid(logit[m] - params_.logit_offset) >= params_.emit_threshold; },
          [&](int c) {
            sum += Eigen::Vector2d(fx[c], fy[c]);
            ++n;
          });
      const Eigen::Vector2d mean = sum / double(n) * double(L::kFlowScale);
      motion.emplace_back(float(-mean.x() / cell_x), float(-mean.y() / cell_y));
    }
  }

  thread_local std::vector<int> source;  // per target column: source column at step s, -1 = none
  thread_local std::vector<float> source_p;
  for (uint32_t j = 1; j <= horizon.steps; ++j) {
    OccupancyGrid& occ = out.frame.steps[j].occupancy;
    occ.free_probability = present.occupancy.free_probability;
    // Static classes stay in the world frame: unchanged in the present ego frame.
    for (const VoxelReport& v : present_voxels)
      if (!isMovableClass(v.cls)) occ.voxels.push_back(v);
    const uint32_t s = std::min(j, uint32_t(L::kSteps));  // the network step this one comes from
    const float k = float(j - s);                         // steps moved on past it
    const float* logit = channel(s, 0);
    const float* fx = channel(s, 1);
    const float* fy = channel(s, 2);
    const float* top = channel(s, 3);
    const float* bot = channel(s, 4);
    source.assign(kCols, -1);
    source_p.assign(kCols, -1.0f);
    for (int col = 0; col < kCols; ++col) {
      const float p = sigmoid(logit[col] - params_.logit_offset);
      if (!(p >= params_.emit_threshold)) continue;
      int target = col;
      if (j > s) {
        const Eigen::Vector2f& m = motion[size_t(group[size_t(col)])];
        const int tx = col / L::kNy + int(std::lround(k * m.x())),
                  ty = col % L::kNy + int(std::lround(k * m.y()));
        if (tx < 0 || ty < 0 || tx >= L::kNx || ty >= L::kNy) continue;
        target = tx * L::kNy + ty;
      }
      if (p > source_p[size_t(target)]) {
        source_p[size_t(target)] = p;
        source[size_t(target)] = col;
      }
    }
    for (int target = 0; target < kCols; ++target) {
      const int col = source[size_t(target)];
      if (col < 0) continue;
      const float p = source_p[size_t(target)];
      const int x = col / L::kNy, y = col % L::kNy;
      const Eigen::Vector3f flow(fx[col] * L::kFlowScale, fy[col] * L::kFlowScale, 0.0f);
      // Follow the flow back to the present to pick the class.
      float px = float(x) + 0.5f, py = float(y) + 0.5f;
      for (uint32_t t = s; t >= 1; --t) {
        const int cx = std::clamp(int(px), 0, L::kNx - 1), cy = std::clamp(int(py), 0, L::kNy - 1);
        px += channel(t, 1)[cx * L::kNy + cy] * L::kFlowScale / cell_x;
        py += channel(t, 2)[cx * L::kNy + cy] * L::kFlowScale / cell_y;
      }
      const int cx = std::clamp(int(px), 0, L::kNx - 1), cy = std::clamp(int(py), 0, L::kNy - 1);
      uint8_t cls = nearest_cls[size_t(cx * L::kNy + cy)];
      if (cls == 0) cls = uint8_t(SemanticClass::kCar);
      // Layers [z0, z1): the present object's it came from (object_heights), else the network's.
      int z1 = std::clamp(int(std::lround(top[col] * L::kNz)), 1, L::kNz);
      int z0 = std::clamp(int(std::lround(bot[col] * L::kNz)), 0, z1 - 1);
      const int src = nearest_src[size_t(cx * L::kNy + cy)];
      if (params_.object_heights && src >= 0 &&
          nearest_d[size_t(cx * L::kNy + cy)] <= params_.height_radius) {
        const std::pair<int, int>& r = obj_range[size_t(obj_of[size_t(src)])];
        z0 = r.first;
        z1 = r.second + 1;
      }
      const int tx = target / L::kNy, ty = target % L::kNy;
      for (int z = z0; z < z1; ++z) {
        VoxelReport v;
        v.index = grid.linearIndex({tx, ty, z});
        if (static_cell[v.index]) continue;
        v.cls = cls;
        v.probability = p;
        v.flow = flow;
        occ.voxels.push_back(v);
      }
    }
  }
  if (params_.link_radius > 0)
    for (uint32_t j = 1; j <= horizon.steps; ++j)
      linkFlow(grid, out.frame.steps[j - 1].occupancy.voxels, out.frame.steps[j].occupancy.voxels,
               params_.link_radius);
  // The kinematic forecaster's movers where the network emits none: every movable voxel of its
  // step j whose column is more than fallback_radius columns from all movable columns emitted
  // at step j is added, with its probability, class and flow. The network drops objects it
  // does not recognise (and its probabilities fade with the horizon); the planner needs them.
  // With persist_stationary its voxels that stay in a cell the present observes movable (objects
  // it finds stationary) are added wherever the network has none, and raise the probability
  // of a movable voxel the network lists there to theirs: parked objects persist. With
  // union_kinematic every one of its movable voxels is treated so: the union of both forecasts.
  if (params_.fallback_radius > 0) {
    ForecastResult kin;
    if (fallback_.forecast(history, action, horizon, grid, kin).ok()) {
      if (params_.present_from_kinematic && !kin.frame.steps.empty())
        out.frame.steps[0].occupancy = kin.frame.steps[0].occupancy;
      const int r = params_.fallback_radius;
      // Without the union: which cells the present observes movable (persist_stationary) and,
      // per step, which columns lie within r of the network's (near_net). The union reads neither.
      const bool by_distance = !params_.union_kinematic;
      thread_local std::vector<uint8_t> present_mov, near_net;
      if (by_distance) {
        present_mov.assign(size_t(grid.numVoxels()), 0);
        for (const VoxelReport& v : present_voxels)
          if (isMovableClass(v.cls)) present_mov[v.index] = 1;
      }
      detail::DenseIndex& cells = detail::DenseIndex::forThread(0, grid.numVoxels());  // cells listed
      detail::ClearOnExit clear{cells};
      for (uint32_t j = 1; j <= horizon.steps && j < kin.frame.steps.size(); ++j) {
        std::vector<VoxelReport>& vox = out.frame.steps[j].occupancy.voxels;
        if (by_distance) near_net.assign(kCols, 0);
        for (size_t i = 0; i < vox.size(); ++i) {
          const VoxelReport& v = vox[i];
          cells.set(v.index, uint32_t(i + 2));
          if (!by_distance || !isMovableClass(v.cls)) continue;
          const Eigen::Vector3i c = grid.cellOfIndex(v.index);
          for (int x = std::max(0, c.x() - r); x <= std::min(L::kNx - 1, c.x() + r); ++x)
            for (int y = std::max(0, c.y() - r); y <= std::min(L::kNy - 1, c.y() + r); ++y)
              near_net[size_t(x * L::kNy + y)] = 1;
        }
        for (const VoxelReport& v : kin.frame.steps[j].occupancy.voxels) {
          if (!isMovableClass(v.cls) || v.index >= grid.numVoxels()) continue;
          // The kinematic forecaster keeps this voxel where it is now (a stationary object), or
          // every mover of it joins the network's.
          const bool everywhere = !by_distance || (params_.persist_stationary && present_mov[v.index]);
          if (const uint32_t k = cells.get(v.index)) {
            VoxelReport& listed = vox[k - 2];
            if (everywhere && isMovableClass(listed.cls))
              listed.probability = std::max(listed.probability, v.probability);
            continue;
          }
          const Eigen::Vector3i c = grid.cellOfIndex(v.index);
          if (!everywhere && near_net[size_t(c.x() * L::kNy + c.y())]) continue;
          vox.push_back(v);
          cells.set(v.index, uint32_t(vox.size() + 1));
        }
        cells.clear();
      }
    }
  }
  return {};
}

std::string_view learnedModelBytes() {
  return {occ4d_learned_model_begin, size_t(occ4d_learned_model_end - occ4d_learned_model_begin)};
}

LearnedParams learnedNetParams() {
  LearnedParams p;
  p.fallback_radius = 0;  // no kinematic fallback: name() is then "learned-net"
  return p;
}

StatusOr<std::unique_ptr<Forecaster>> makeLearnedForecaster(const std::string& onnx, LearnedParams params) {
  auto fc = LearnedForecaster::create(onnx, params);
  if (!fc.ok()) return std::move(fc).status();
  return std::unique_ptr<Forecaster>(std::move(fc).value());
}

Status registerLearnedModel(std::string onnx) {
  if (auto probe = LearnedForecaster::create(onnx); !probe.ok()) return probe.status();
  auto bytes = std::make_shared<const std::string>(std::move(onnx));
  auto factory = [bytes](const LearnedParams& params) -> ForecasterFactory {
    return [bytes, params] { return makeLearnedForecaster(*bytes, params); };
  };
  registerForecaster("learned", factory(LearnedParams{}));
  registerForecaster("learned-net", factory(learnedNetParams()));
  return {};
}

StatusOr<std::unique_ptr<Forecaster>> makeBuiltInLearnedForecaster(LearnedParams params) {
  return makeLearnedForecaster(std::string(learnedModelBytes()), params);
}

}  // namespace occ4d::forecast
