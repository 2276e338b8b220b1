#include "occ4d/forecast/learned.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include "dense_index.hpp"
#include "learned_decode.hpp"
#include "occ4d/model/classes.hpp"

// The compiled-in model (learned_model.S, .incbin of model/learned/learned.onnx).
extern "C" const char occ4d_learned_model_begin[];
extern "C" const char occ4d_learned_model_end[];

namespace occ4d::forecast {

namespace {

using L = LearnedLayout;
using learned::kCols;

int bandOf(int z) {
  for (int b = 0; b < 3; ++b)
    if (z < L::kBandEnd[b]) return b;
  return 2;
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

// The learned forecaster's algorithm (docs/LEARNED.md): the observed history and the ego's
// future positions encoded into the network's input, one forward pass, its output decoded into
// voxels (learned_decode: calibrated columns with the present objects' classes and layers, moved
// on past its horizon, their flow linked), then the union with the kinematic forecaster's movers.
Status LearnedForecaster::forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                                   const Horizon& horizon, const GridSpec& grid, ForecastResult& out) const {
  if (Status st = checkRequest(history, action, horizon, grid); !st.ok()) return st;
  if (Status st = learned::checkTrainedRequest(horizon, grid); !st.ok()) return st;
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
  const learned::NetworkOutput net{output};

  thread_local std::vector<VoxelReport> present_voxels;
  learned::presentOnGrid(present, grid, present_voxels);
  out.frame.steps[0].occupancy.free_probability = present.occupancy.free_probability;
  out.frame.steps[0].occupancy.voxels = present_voxels;
  thread_local learned::PresentColumns present_columns;
  present_columns.build(present_voxels, grid, params_.object_heights);
  // Cells the present's static voxels hold; a predicted mover does not overwrite them, so every
  // step lists each cell once.
  thread_local std::vector<uint8_t> static_cell;
  static_cell.assign(size_t(grid.numVoxels()), 0);
  for (const VoxelReport& v : present_voxels)
    if (!isMovableClass(v.cls)) static_cell[v.index] = 1;
  thread_local learned::PastHorizonMotion motion;
  motion.build(net, params_, grid, horizon.steps);

  for (uint32_t j = 1; j <= horizon.steps; ++j) {
    OccupancyGrid& occ = out.frame.steps[j].occupancy;
    occ.free_probability = present.occupancy.free_probability;
    learned::emitNetworkStep(occ, j, net, present_voxels, present_columns, motion, static_cell, grid,
                             params_);
  }
  if (params_.link_radius > 0)
    for (uint32_t j = 1; j <= horizon.steps; ++j)
      learned::linkFlow(grid, out.frame.steps[j - 1].occupancy.voxels, out.frame.steps[j].occupancy.voxels,
                        params_.link_radius);
  // The network drops objects it does not recognise (and its probabilities fade with the
  // horizon); the planner needs them: the kinematic forecaster's movers join (fallback_radius).
  if (params_.fallback_radius > 0) {
    ForecastResult kin;
    if (fallback_.forecast(history, action, horizon, grid, kin).ok())
      learned::mergeKinematic(out, kin, present_voxels, grid, horizon.steps, params_);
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
