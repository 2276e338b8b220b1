#include "occ4d/planner/planner.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace occ4d::planner {
namespace {

// Curvature of the circle through the origin (heading 0) and (p, heading): exact for circles,
// the mean curvature of the step otherwise.
double stepCurvature(const Waypoint& wp) {
  const double chord = wp.p_ego.norm();
  if (chord < 1e-6) return 0.0;
  return 2.0 * std::sin(0.5 * wp.heading) / chord;
}

Eigen::Isometry2d poseOf(const Waypoint& wp) {
  Eigen::Isometry2d T = Eigen::Isometry2d::Identity();
  T.translation() = wp.p_ego;
  T.linear() = Eigen::Rotation2Dd(wp.heading).toRotationMatrix();
  return T;
}

}  // namespace

bool PlanRequest::isValid(const PlannerParams& params, std::string* error) const {
  std::string why;
  if (!ego.isValid(&why)) {
  } else if (weights && !weights->isValid(&why)) {
    why = "request weights: " + why;
  } else if (target_ego && !target_ego->allFinite()) {
    why = "target must be finite";
  } else if (top_k && (*top_k < 0 || *top_k > params.max_top_k)) {
    why = "top_k must be in [0, " + std::to_string(params.max_top_k) + "]";
  }
  if (error) *error = why;
  return why.empty();
}

Planner::Planner(PlannerParams params) : params_(std::move(params)) {
  std::string why;
  if (!params_.isValid(&why)) throw std::invalid_argument("invalid planner params: " + why);
}

PlanResult Planner::plan(const PlanningScene& scene, const PlanRequest& request) const {
  std::string why;
  const std::optional<CostMaps> maps = CostMaps::build(scene, params_, &why);
  if (!maps) {
    PlanResult r;
    r.error = why;
    return r;
  }
  return plan(*maps, request);
}

PlanResult Planner::plan(const CostMaps& maps, const PlanRequest& request) const {
  PlanResult result;
  if (!request.isValid(params_, &result.error)) return result;
  if (maps.numLayers() == 0) {
    result.error = "cost maps have no layers";
    return result;
  }
  const CostWeights& w = request.weights ? *request.weights : params_.weights;
  const int top_k = request.top_k ? *request.top_k : params_.top_k;
  const std::vector<double> times = maps.layerTimes();
  // Comfort starts from the ego's present velocity, along its present heading.
  const std::optional<Eigen::Vector2d> v0_ego = Eigen::Vector2d(request.ego.speed, 0.0);
  std::vector<size_t> layer_of(times.size());
  std::iota(layer_of.begin(), layer_of.end(), size_t(0));

  // Eq. 3: tau_{t+1} = argmin over the sampled proposals tau* of f_o(s_{t+1}, tau*).
  const std::vector<Candidate> candidates =
      sampleCandidates(request.ego, times, params_, request.seed ? *request.seed : params_.seed);
  const auto [begin, end] = commandRange(candidates.size(), request.command);
  // Layer-major: all candidates' waypoints on layer j before layer j + 1, so that one layer's
  // tables stay in cache.
  const size_t n = end - begin;
  struct Pose {
    double x, y, c, s, speed;
  };
  std::vector<Pose> poses(n);
  std::vector<double> total(n, 0.0);
  WaypointEvaluation we;
  for (size_t j = 0; j < times.size(); ++j) {
    const double dt = times[j] - (j == 0 ? 0.0 : times[j - 1]);
    for (size_t k = 0; k < n; ++k) {
      const Waypoint& wp = candidates[begin + k].trajectory.waypoints[j];
      Pose& q = poses[k];
      // ST-P3's speed for the margin term: the finite difference from the previous waypoint.
      const double px = j == 0 ? 0.0 : q.x, py = j == 0 ? 0.0 : q.y;
      q = {wp.p_ego.x(), wp.p_ego.y(), std::cos(wp.heading), std::sin(wp.heading), 0.0};
      q.speed = std::sqrt((q.x - px) * (q.x - px) + (q.y - py) * (q.y - py)) / dt;
    }
    for (size_t k = 0; k < n; ++k) {
      const Pose& q = poses[k];
      maps.waypointTerms(j, q.x, q.y, q.c, q.s, q.speed, w, params_, &we);
      total[k] += we.safety + we.headway + we.road + we.volume;
    }
  }
  for (size_t k = 0; k < n; ++k) {
    double comfort, progress;
    trajectoryTerms(candidates[begin + k].trajectory, w, params_, request.target_ego, &comfort, &progress, v0_ego);
    total[k] += comfort + progress;
  }

  // Ties go to the lower (more left) candidate index, so results are deterministic.
  std::vector<size_t> order(total.size());
  std::iota(order.begin(), order.end(), size_t(0));
  const size_t keep = std::min(order.size(), size_t(top_k) + 1);
  std::partial_sort(order.begin(), order.begin() + keep, order.end(), [&](size_t a, size_t b) {
    return total[a] < total[b] || (total[a] == total[b] && a < b);
  });
  for (size_t r = 0; r < keep; ++r) {
    const size_t idx = begin + order[r];
    TrajectoryEvaluation e =
        evaluateTrajectory(maps, candidates[idx].trajectory, layer_of, w, params_, request.target_ego, true, v0_ego);
    e.candidate_index = int(idx);
    if (r == 0)
      result.best = std::move(e);
    else
      result.alternatives.push_back(std::move(e));
  }
  result.candidates_sampled = candidates.size();
  result.candidates_evaluated = end - begin;
  result.ok = keep > 0;
  if (!result.ok) result.error = "no candidates to evaluate";
  return result;
}

CheckResult Planner::check(const PlanningScene& scene, const CheckRequest& request) const {
  std::string why;
  const std::optional<CostMaps> maps = CostMaps::build(scene, params_, &why);
  if (!maps) {
    CheckResult r;
    r.error = why;
    return r;
  }
  return check(*maps, request);
}

CheckResult Planner::check(const CostMaps& maps, const CheckRequest& request) const {
  CheckResult result;
  std::string why;
  if (request.weights && !request.weights->isValid(&why)) {
    result.error = "request weights: " + why;
    return result;
  }
  if (request.target_ego && !request.target_ego->allFinite()) {
    result.error = "target must be finite";
    return result;
  }
  if (request.ego && !request.ego->isValid(&why)) {
    result.error = why;
    return result;
  }
  std::optional<Eigen::Vector2d> v0_ego;
  if (request.ego) v0_ego = Eigen::Vector2d(request.ego->speed, 0.0);
  if (request.trajectories.empty()) {
    result.error = "no trajectories to check";
    return result;
  }
  const CostWeights& w = request.weights ? *request.weights : params_.weights;
  const std::vector<double> times = maps.layerTimes();
  for (size_t k = 0; k < request.trajectories.size(); ++k) {
    Trajectory traj = request.trajectories[k];
    std::ostringstream err;
    if (traj.waypoints.empty()) err << "trajectory " << k << " has no waypoints";
    std::vector<size_t> layer_of;
    double prev_t = 0.0;
    for (size_t i = 0; err.tellp() == 0 && i < traj.waypoints.size(); ++i) {
      const Waypoint& wp = traj.waypoints[i];
      if (!wp.p_ego.allFinite() || !std::isfinite(wp.t) || std::isinf(wp.heading)) {
        err << "trajectory " << k << " waypoint " << i << " is not finite";
        break;
      }
      if (wp.t <= prev_t) {
        err << "trajectory " << k << " waypoint " << i << " at t=" << wp.t
            << " s is not after the previous one (" << prev_t << " s)";
        break;
      }
      prev_t = wp.t;
      size_t nearest = 0;
      for (size_t j = 1; j < times.size(); ++j)
        if (std::fabs(times[j] - wp.t) < std::fabs(times[nearest] - wp.t)) nearest = j;
      if (std::fabs(times[nearest] - wp.t) > params_.time_tolerance) {
        err << "trajectory " << k << " waypoint " << i << " at t=" << wp.t << " s matches no layer (layers at "
            << times.front() << " .. " << times.back() << " s, tolerance " << params_.time_tolerance << " s)";
        break;
      }
      layer_of.push_back(nearest);
    }
    if (err.tellp() != 0) {
      result.error = err.str();
      result.evaluations.clear();
      return result;
    }
    fillHeadingsFromPositions(traj);
    result.evaluations.push_back(
        evaluateTrajectory(maps, traj, layer_of, w, params_, request.target_ego, true, v0_ego));
  }
  result.ok = true;
  return result;
}

ActionCondition actionFromTrajectory(const Trajectory& trajectory, std::optional<Command> command) {
  ActionCondition a;
  a.command = command;
  if (trajectory.waypoints.empty()) return a;
  const Waypoint& first = trajectory.waypoints.front();
  a.velocity = first.p_ego / first.t;
  a.curvature = stepCurvature(first);
  Eigen::Vector2d prev_p = Eigen::Vector2d::Zero();
  double prev_h = 0.0;
  for (const Waypoint& wp : trajectory.waypoints) {
    // Each (dx, dy) in the ego frame of the step before (ActionCondition::trajectory).
    a.trajectory.push_back(Eigen::Rotation2Dd(-prev_h).toRotationMatrix() * (wp.p_ego - prev_p));
    prev_p = wp.p_ego, prev_h = wp.heading;
  }
  return a;
}

RolloutResult Planner::rollout(const PlanningScene& initial, const PlanRequest& request, int steps,
                               const ForecastFn& forecast) const {
  RolloutResult result;
  if (steps < 1 || steps > 1000) {
    result.error = "rollout steps must be in [1, 1000]";
    return result;
  }
  if (!forecast) {
    result.error = "rollout needs a forecast callback";
    return result;
  }
  PlanningScene scene = initial;
  PlanRequest req = request;
  Eigen::Isometry2d T_start_ego = Eigen::Isometry2d::Identity();
  double t = 0.0;
  for (int s = 1; s <= steps; ++s) {
    RolloutStep step;
    step.T_start_ego = T_start_ego;
    step.t = t;
    step.plan = plan(scene, req);
    if (!step.plan.ok) {
      result.error = "plan at rollout step " + std::to_string(s) + ": " + step.plan.error;
      return result;
    }
    // Execute the first planned step (eq. 3: tau_{t+1}).
    const Trajectory best = step.plan.best.trajectory;
    const Waypoint& first = best.waypoints.front();
    const Eigen::Isometry2d T_prev_ego = poseOf(first);
    T_start_ego = T_start_ego * T_prev_ego;
    t += first.t;
    Waypoint executed;
    executed.t = t;
    executed.p_ego = T_start_ego.translation();
    executed.heading = Eigen::Rotation2Dd(T_start_ego.linear()).angle();
    executed.speed = first.speed;
    result.executed_start.push_back(executed);
    result.steps.push_back(std::move(step));
    if (s == steps) break;

    RolloutAction action;
    action.step = s;
    action.t = t;
    action.action = actionFromTrajectory(best, req.command);  // eq. 3-4: tau_{t+1} becomes a_{t+1}
    action.T_prev_ego = T_prev_ego;
    action.T_start_ego = T_start_ego;
    action.ego.speed = std::max(0.0, first.speed);
    action.ego.curvature = std::clamp(stepCurvature(first), -1.0, 1.0);
    req.ego = action.ego;
    std::string why;
    std::optional<PlanningScene> next = forecast(action, &why);  // eq. 2: s_{t+2} from W(..., a_{t+1})
    if (!next) {
      result.error = "forecast after rollout step " + std::to_string(s) + " failed: " + why;
      return result;
    }
    scene = std::move(*next);
  }
  result.ok = true;
  return result;
}

}  // namespace occ4d::planner
