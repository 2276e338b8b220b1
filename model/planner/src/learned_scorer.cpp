#include "occ4d/planner/learned_scorer.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

extern "C" const char occ4d_learned_planner_model_begin[];
extern "C" const char occ4d_learned_planner_model_end[];

namespace occ4d::planner {
namespace {

using L = LearnedScorerLayout;
static_assert(L::kDt == 0.5, "the messages below say 0.5 s");

// Maximum of |lateral acc|, |longitudinal acc| and |jerk| by finite differences, starting from the
// present velocity (v0 along x), as the comfort term measures them.
void comfortMeasures(const Trajectory& traj, double v0, double* lat, double* lon, double* jerk) {
  Eigen::Vector2d prev_p = Eigen::Vector2d::Zero(), prev_v(v0, 0.0);
  double prev_t = 0.0, prev_speed = v0, prev_acc = 0.0;
  *lat = *lon = *jerk = 0.0;
  for (size_t i = 0; i < traj.waypoints.size(); ++i) {
    const Waypoint& wp = traj.waypoints[i];
    const double dt = wp.t - prev_t;
    const Eigen::Vector2d v = (wp.p_ego - prev_p) / dt;
    const Eigen::Vector2d acc = (v - prev_v) / dt;
    *lon = std::max(*lon, std::fabs(acc.x()));
    *lat = std::max(*lat, std::fabs(acc.y()));
    const double speed = v.norm(), eacc = (speed - prev_speed) / dt;
    if (i >= 1) *jerk = std::max(*jerk, std::fabs(eacc - prev_acc) / dt);
    prev_p = wp.p_ego, prev_v = v, prev_t = wp.t, prev_speed = speed, prev_acc = eacc;
  }
}

// The direction of travel at a waypoint: the step from the previous one, or the previous
// direction when a step is too short to tell (`chord` and `prev_p` carry over between waypoints).
void advanceChord(const Waypoint& wp, Eigen::Vector2d* prev_p, Eigen::Vector2d* chord) {
  const Eigen::Vector2d step = wp.p_ego - *prev_p;
  if (step.norm() > 0.01) *chord = step.normalized();
  *prev_p = wp.p_ego;
}

// Hard safety at one waypoint, beyond the footprint the cost reads: the box the collision metric
// scores (ST-P3 / UniAD: heading from the previous waypoint, centre safety_extend_ahead along
// it), widened by safety_extend_side and lengthened by safety_extend_length.
bool metricBoxCoversObstacle(const CostMaps& maps, size_t layer, const Waypoint& wp,
                             const Eigen::Vector2d& chord, const PlannerParams& params) {
  const Eigen::Vector2d c = wp.p_ego + params.safety_extend_ahead * chord;
  return maps.coversObstacle(layer, c.x(), c.y(), chord.x(), chord.y(),
                             0.5 * params.ego_length + params.safety_extend_length,
                             0.5 * params.ego_width + params.safety_extend_side);
}

}  // namespace

void learnedScorerCollisions(const CostMaps& maps, const std::vector<const Trajectory*>& trajectories,
                             const PlannerParams& params, std::vector<int>* colliding) {
  colliding->assign(trajectories.size(), 0);
  // Both boxes lie inside a square around the waypoint whatever the headings: the footprint
  // within its half diagonal of its centre, the metric's box within safety_extend_ahead plus its
  // half diagonal. Most waypoints have no obstacle cell in that square: one lookup, no sine.
  const double footprint_reach = std::fabs(params.footprint_forward_offset) +
                                 std::hypot(0.5 * params.ego_length, 0.5 * params.ego_width);
  const double metric_reach = std::fabs(params.safety_extend_ahead) +
                              std::hypot(0.5 * params.ego_length + params.safety_extend_length,
                                         0.5 * params.ego_width + params.safety_extend_side);
  const double reach = std::max(footprint_reach, metric_reach) + 1e-9;
  for (size_t k = 0; k < trajectories.size(); ++k) {
    const Trajectory& traj = *trajectories[k];
    const size_t steps = std::min(traj.waypoints.size(), size_t(L::kSteps));
    Eigen::Vector2d prev_p = Eigen::Vector2d::Zero(), chord(1.0, 0.0);
    int hits = 0;
    for (size_t j = 0; j < steps; ++j) {
      const Waypoint& wp = traj.waypoints[j];
      const size_t layer = std::min(j, maps.numLayers() - 1);
      advanceChord(wp, &prev_p, &chord);
      if (!maps.obstacleInSquare(layer, wp.p_ego.x(), wp.p_ego.y(), reach)) continue;
      const double ch = std::cos(wp.heading), sh = std::sin(wp.heading);
      // The footprint (as measured by learnedScorerFeatures) or the metric's box.
      if (maps.footprintCoversObstacle(layer, wp.p_ego.x(), wp.p_ego.y(), ch, sh, params) ||
          metricBoxCoversObstacle(maps, layer, wp, chord, params))
        ++hits;
    }
    (*colliding)[k] = hits;
  }
}

Status learnedScorerAccepts(const std::vector<double>& times) {
  if (times.empty() || times.size() > size_t(L::kSteps))
    return Status::error("the learned scorer plans on 1 to " + std::to_string(L::kSteps) +
                         " layers 0.5 s apart; these layers are " + std::to_string(times.size()));
  for (size_t j = 0; j < times.size(); ++j)
    if (std::fabs(times[j] - double(j + 1) * L::kDt) > 0.05)
      return Status::error("the learned scorer plans on layers 0.5 s apart; layer " + std::to_string(j) +
                           " is at " + std::to_string(std::lround(times[j] * 1000.0)) + " ms");
  return Status::success();
}

void learnedScorerFeatures(const CostMaps& maps, const std::vector<Candidate>& candidates, size_t begin,
                           size_t end, const EgoState& ego, std::optional<Command> command,
                           const PlannerParams& params, std::vector<float>* features,
                           std::vector<int>* colliding) {
  std::vector<const Trajectory*> trajectories;
  trajectories.reserve(end - begin);
  for (size_t k = begin; k < end; ++k) trajectories.push_back(&candidates[k].trajectory);
  learnedScorerFeatures(maps, trajectories, ego, command, params, features, colliding);
}

void learnedScorerFeatures(const CostMaps& maps, const std::vector<const Trajectory*>& trajectories,
                           const EgoState& ego, std::optional<Command> command, const PlannerParams& params,
                           std::vector<float>* features, std::vector<int>* colliding) {
  const size_t n = trajectories.size();
  // Every value below is written (zeros included): a worker's buffer is reused without clearing.
  features->resize(n * size_t(L::kFeatures));
  if (colliding) colliding->assign(n, 0);
  std::array<float, 6> present_probes{};
  for (int q = 0; q < 6; ++q) present_probes[size_t(q)] = maps.roadAt(0, 0.0, L::kProbes[q]);
  for (size_t k = 0; k < n; ++k) {
    const Trajectory& traj = *trajectories[k];
    float* f = features->data() + k * size_t(L::kFeatures);
    const size_t steps = std::min(traj.waypoints.size(), size_t(L::kSteps));
    Eigen::Vector2d prev_p = Eigen::Vector2d::Zero(), chord(1.0, 0.0);
    for (size_t j = 0; j < steps; ++j) {
      const Waypoint& wp = traj.waypoints[j];
      const double ch = std::cos(wp.heading), sh = std::sin(wp.heading);
      // Beyond the last layer (a forecast shorter than 3 s) the last layer holds.
      const size_t layer = std::min(j, maps.numLayers() - 1);
      const WaypointMeasures m = maps.waypointMeasures(layer, wp.p_ego.x(), wp.p_ego.y(), ch, sh, params);
      float* s = f + j * size_t(L::kPerStep);
      auto log1pOrZero = [](double v) { return v > 0.0 ? float(std::log1p(v)) : 0.0f; };  // most sums are 0
      s[0] = log1pOrZero(m.movable);
      s[1] = log1pOrZero(m.margin);
      s[2] = log1pOrZero(m.headway);
      s[3] = float(m.offroad / 20.0);
      s[4] = float(m.unknown / 20.0);
      s[5] = m.obstacle > 0 ? 1.0f : 0.0f;
      s[6] = float(m.volume);
      s[7] = float(wp.p_ego.x() / 30.0);
      s[8] = float(wp.p_ego.y() / 10.0);
      s[9] = float(wp.heading);
      const double nx = -sh, ny = ch;
      for (int q = 0; q < 6; ++q)
        s[10 + q] = maps.roadAt(layer, wp.p_ego.x() + L::kProbes[q] * nx, wp.p_ego.y() + L::kProbes[q] * ny);
      // Hard safety: the footprint the cost reads (heading of the curve, centred on the waypoint),
      // or the metric's box.
      if (colliding) {
        advanceChord(wp, &prev_p, &chord);
        if (m.obstacle > 0 || metricBoxCoversObstacle(maps, layer, wp, chord, params)) ++(*colliding)[k];
      }
    }
    // Waypoints beyond a short trajectory read as zeros.
    std::fill(f + steps * size_t(L::kPerStep), f + size_t(L::kSteps * L::kPerStep), 0.0f);
    float* g = f + L::kSteps * L::kPerStep;
    // The final speed by finite difference (client trajectories to check carry no speeds).
    double v_end = ego.speed;
    if (const size_t w = traj.waypoints.size(); w >= 1) {
      const Waypoint& last = traj.waypoints[w - 1];
      const Eigen::Vector2d prev_p = w >= 2 ? traj.waypoints[w - 2].p_ego : Eigen::Vector2d::Zero();
      const double prev_t = w >= 2 ? traj.waypoints[w - 2].t : 0.0;
      v_end = (last.p_ego - prev_p).norm() / std::max(last.t - prev_t, 1e-6);
    }
    double lat, lon, jerk;
    comfortMeasures(traj, ego.speed, &lat, &lon, &jerk);
    g[0] = float(v_end / 15.0);
    g[1] = float((v_end - ego.speed) / 5.0);
    g[2] = float(lat / 5.0);
    g[3] = float(lon / 5.0);
    g[4] = float(std::min(jerk, 50.0) / 5.0);
    g[5] = float(ego.speed / 15.0);
    g[6] = float(ego.curvature * 10.0);
    g[7] = g[8] = g[9] = 0.0f;
    if (command) g[7 + int(*command)] = 1.0f;
    g[10] = float(std::clamp(ego.acceleration, -10.0, 10.0) / 3.0);
    for (int q = 0; q < 6; ++q) g[11 + q] = present_probes[size_t(q)];
  }
}

struct LearnedScorer::Pool {
  std::string onnx;
  std::mutex mutex;
  /// Idle networks with the row count of their last pass: OpenCV sets a network up again (shapes,
  /// buffers, fusion) whenever its input shape changes, and the planner scores as many rows as
  /// its safest candidate groups hold, so passes run on row counts rounded up to a bucket
  /// (LearnedScorer::passRows) and a caller takes a network of its bucket. At most kMaxIdle wait.
  static constexpr size_t kMaxIdle = 32;
  struct Idle {
    size_t rows;
    std::unique_ptr<cv::dnn::Net> net;
  };
  std::vector<Idle> idle;

  StatusOr<std::unique_ptr<cv::dnn::Net>> take(size_t rows) {
    {
      std::lock_guard lock(mutex);
      // Otherwise a new one (a 20 kB model, made once per concurrent caller and row count).
      const auto it = std::find_if(idle.begin(), idle.end(), [&](const Idle& i) { return i.rows == rows; });
      if (it != idle.end()) {
        std::unique_ptr<cv::dnn::Net> net = std::move(it->net);
        idle.erase(it);
        return net;
      }
    }
    try {
      auto net = std::make_unique<cv::dnn::Net>(cv::dnn::readNetFromONNX(onnx.data(), onnx.size()));
      if (net->empty()) return Status::error("OpenCV dnn could not build a network from the ONNX model");
      net->setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
      net->setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
      return net;
    } catch (const cv::Exception& e) {
      return Status::error(std::string("not a usable ONNX model: ") + e.what());
    }
  }
  void give(size_t rows, std::unique_ptr<cv::dnn::Net> net) {
    std::lock_guard lock(mutex);
    if (idle.size() == kMaxIdle) idle.erase(idle.begin());  // the longest idle
    idle.push_back({rows, std::move(net)});
  }
};

LearnedScorer::LearnedScorer(std::unique_ptr<Pool> pool) : pool_(std::move(pool)) {}
LearnedScorer::~LearnedScorer() = default;

StatusOr<std::shared_ptr<const LearnedScorer>> LearnedScorer::create(const std::string& onnx) {
  if (onnx.empty()) return Status::error("the ONNX model is empty");
  auto pool = std::make_unique<Pool>();
  pool->onnx = onnx;
  std::shared_ptr<const LearnedScorer> scorer(new LearnedScorer(std::move(pool)));
  const StatusOr<std::vector<float>> probe = scorer->score(std::vector<float>(size_t(L::kFeatures), 0.0f));
  if (!probe.ok()) return probe.status();
  return scorer;
}

StatusOr<std::shared_ptr<const LearnedScorer>> LearnedScorer::builtin() {
  static const StatusOr<std::shared_ptr<const LearnedScorer>> model =
      create(std::string(occ4d_learned_planner_model_begin,
                         size_t(occ4d_learned_planner_model_end - occ4d_learned_planner_model_begin)));
  return model;
}

size_t LearnedScorer::passRows(size_t rows) {
  // Multiples of 128: the sampler's 600 and 1800 rows pass as 640 and 1920 (7 % more rows for
  // the network's 0.3 ms), and 15 buckets cover everything up to 1800.
  constexpr size_t kBucket = 128;
  return (rows + kBucket - 1) / kBucket * kBucket;
}

StatusOr<std::vector<float>> LearnedScorer::score(const std::vector<float>& features) const {
  const size_t given = features.size() / size_t(L::kFeatures);
  if (given == 0 || given * size_t(L::kFeatures) != features.size())
    return Status::error("learned scorer input must be rows of " + std::to_string(L::kFeatures) + " values");
  // Rows of zeros up to the pass's bucket (each row's score is its own: the network is per row).
  const size_t rows = passRows(given);
  thread_local std::vector<float> padded;
  const float* input = features.data();
  if (rows != given) {
    padded.assign(rows * size_t(L::kFeatures), 0.0f);
    std::copy(features.begin(), features.end(), padded.begin());
    input = padded.data();
  }
  StatusOr<std::unique_ptr<cv::dnn::Net>> taken = pool_->take(rows);
  if (!taken.ok()) return taken.status();
  std::unique_ptr<cv::dnn::Net> net = std::move(taken).value();
  std::vector<float> out;
  Status status = Status::success();
  try {
    // The network runs on the calling thread: the planner's workers are the parallelism, and
    // OpenCV's own pool synchronises through atomics ThreadSanitizer cannot see. OpenCV's thread
    // count is process-wide and is not restored afterwards (the learned forecaster sets its own,
    // 1 by default, the same way): a restore by one caller could re-enable the pool under
    // another's pass. Set only when it differs: with Debian's TBB backend every
    // cv::setNumThreads call terminates and rebuilds OpenCV's task arena, which blocks the
    // caller (two planning workers spent 60 % of their plan time waiting there) and is not safe
    // from two threads at once.
    if (cv::getNumThreads() != 1) {
      static std::mutex set_threads;
      std::lock_guard set_lock(set_threads);
      if (cv::getNumThreads() != 1) cv::setNumThreads(1);
    }
    const int shape[2] = {int(rows), L::kFeatures};
    const cv::Mat blob(2, shape, CV_32F, const_cast<float*>(input));
    net->setInput(blob);
    cv::Mat y = net->forward();
    if (y.total() != rows || y.type() != CV_32F) {
      status = Status::error("the ONNX model does not give one score per candidate (" + std::to_string(rows) +
                             " rows of " + std::to_string(L::kFeatures) + " in, " +
                             std::to_string(y.total()) + " values out)");
    } else {
      if (!y.isContinuous()) y = y.clone();
      out.assign(y.ptr<float>(), y.ptr<float>() + given);
    }
  } catch (const cv::Exception& e) {
    status = Status::error(std::string("the ONNX model does not run on (N, ") + std::to_string(L::kFeatures) +
                           ") candidate features: " + e.what());
  }
  pool_->give(rows, std::move(net));
  if (!status.ok()) return status;
  return out;
}

}  // namespace occ4d::planner
