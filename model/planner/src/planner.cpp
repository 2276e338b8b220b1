#include "occ4d/planner/planner.hpp"

#include <algorithm>
#include <array>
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

// The full evaluation (every term, collision and clearance) of the ranked candidates begin + k for
// k in `ranked`: the first is the plan, the rest its alternatives.
void fillRanked(const CostMaps& maps, const std::vector<Candidate>& candidates, size_t begin,
                const std::vector<size_t>& ranked, const CostWeights& w, const PlannerParams& params,
                const std::optional<Eigen::Vector2d>& target_ego,
                const std::optional<Eigen::Vector2d>& v0_ego, PlanResult* result) {
  std::vector<size_t> layer_of(maps.numLayers());
  std::iota(layer_of.begin(), layer_of.end(), size_t(0));
  for (size_t r = 0; r < ranked.size(); ++r) {
    const size_t idx = begin + ranked[r];
    // Candidates ranked over a longer horizon than the layers (learned scorer) keep their first.
    Trajectory t = candidates[idx].trajectory;
    if (t.waypoints.size() > layer_of.size()) t.waypoints.resize(layer_of.size());
    TrajectoryEvaluation e = evaluateTrajectory(maps, t, layer_of, w, params, target_ego, true, v0_ego);
    e.candidate_index = int(idx);
    if (r == 0)
      result->best = std::move(e);
    else
      result->alternatives.push_back(std::move(e));
  }
}

Eigen::Isometry2d poseOf(const Waypoint& wp) {
  Eigen::Isometry2d T = Eigen::Isometry2d::Identity();
  T.translation() = wp.p_ego;
  T.linear() = Eigen::Rotation2Dd(wp.heading).toRotationMatrix();
  return T;
}

}  // namespace

Status PlanInput::isValid(const PlannerParams& params) const {
  if (Status st = ego.isValid(); !st.ok()) return st;
  if (weights) {
    if (const Status st = weights->isValid(); !st.ok())
      return Status::error("request weights: " + st.message);
  }
  if (target_ego && !target_ego->allFinite()) return Status::error("target must be finite");
  if (top_k && (*top_k < 0 || *top_k > params.max_top_k))
    return Status::error("top_k must be in [0, " + std::to_string(params.max_top_k) + "]");
  return Status::success();
}

struct Planner::SampleCache {
  struct Entry {
    double speed, curvature;
    std::vector<double> times;
    uint64_t seed;
    std::shared_ptr<const std::vector<Candidate>> candidates;
  };
  static constexpr size_t kEntries = 16;
  std::mutex mutex;
  std::vector<Entry> entries;  // most recent last
};

std::shared_ptr<const std::vector<Candidate>> Planner::candidatesFor(const EgoState& ego,
                                                                     const std::vector<double>& times,
                                                                     uint64_t seed) const {
  {
    std::lock_guard lock(samples_->mutex);
    auto& e = samples_->entries;
    for (size_t i = e.size(); i-- > 0;) {
      if (e[i].speed == ego.speed && e[i].curvature == ego.curvature && e[i].seed == seed &&
          e[i].times == times) {
        std::rotate(e.begin() + std::ptrdiff_t(i), e.begin() + std::ptrdiff_t(i) + 1, e.end());
        return e.back().candidates;
      }
    }
  }
  auto made = std::make_shared<const std::vector<Candidate>>(sampleCandidates(ego, times, params_, seed));
  std::lock_guard lock(samples_->mutex);
  auto& e = samples_->entries;
  if (e.size() == SampleCache::kEntries) e.erase(e.begin());
  e.push_back({ego.speed, ego.curvature, times, seed, made});
  return made;
}

Planner::Planner(PlannerParams params, std::shared_ptr<const LearnedScorer> scorer)
    : params_(std::move(params)), scorer_(std::move(scorer)), samples_(std::make_shared<SampleCache>()) {
  if (const Status st = params_.isValid(); !st.ok())
    throw std::invalid_argument("invalid planner params: " + st.message);
  if (params_.scorer == Scorer::kLearned && !scorer_) {
    StatusOr<std::shared_ptr<const LearnedScorer>> builtin = LearnedScorer::builtin();
    if (!builtin.ok())
      throw std::invalid_argument("the built-in learned planner model does not load: " +
                                  builtin.status().message);
    scorer_ = *std::move(builtin);
  }
}

Planner Planner::withEgoSize(double length, double width) const {
  Planner copy = *this;
  copy.params_.ego_length = length;
  copy.params_.ego_width = width;
  if (const Status st = copy.params_.isValid(); !st.ok())
    throw std::invalid_argument("invalid planner params: " + st.message);
  return copy;
}

PlanResult Planner::plan(const PlanningScene& scene, const PlanInput& request) const {
  const StatusOr<CostMaps> maps = CostMaps::build(scene, params_);
  if (!maps.ok()) {
    PlanResult r;
    r.status = maps.status();
    return r;
  }
  return plan(*maps, request);
}

PlanResult Planner::plan(const CostMaps& maps, const PlanInput& request) const {
  PlanResult result;
  if (Status st = request.isValid(params_); !st.ok()) {
    result.status = std::move(st);
    return result;
  }
  if (maps.numLayers() == 0) {
    result.status = Status::error("cost maps have no layers");
    return result;
  }
  const uint64_t seed = request.seed ? *request.seed : params_.seed;
  std::string note;
  if (params_.scorer == Scorer::kLearned) {
    const Status accepts = learnedScorerAccepts(maps.layerTimes());
    if (accepts.ok()) {
      // The network ranks 3 s candidates; on a shorter forecast they are sampled over 3 s (the
      // draws do not depend on the horizon, so their first waypoints are the short candidates')
      // and the plan keeps the waypoints the layers cover.
      std::vector<double> times;
      for (int j = 1; j <= LearnedScorerLayout::kSteps; ++j) times.push_back(j * LearnedScorerLayout::kDt);
      const auto full = candidatesFor(request.ego, times, seed);
      const auto [begin, end] = commandRange(full->size(), request.command);
      return planLearned(maps, request, *full, begin, end);
    }
    note = accepts.message + ": ranked by cost";
  }
  // Eq. 3: tau_{t+1} = argmin over the sampled proposals tau* of f_o(s_{t+1}, tau*).
  const std::shared_ptr<const std::vector<Candidate>> sampled =
      candidatesFor(request.ego, maps.layerTimes(), seed);
  const std::vector<Candidate>& candidates = *sampled;
  const auto [begin, end] = commandRange(candidates.size(), request.command);
  result = planByCost(maps, request, candidates, begin, end);
  result.scorer_note = std::move(note);
  return result;
}

PlanResult Planner::planLearned(const CostMaps& maps, const PlanInput& request,
                                const std::vector<Candidate>& candidates, size_t begin, size_t end) const {
  PlanResult result;
  result.scorer = Scorer::kLearned;
  const CostWeights& w = request.weights ? *request.weights : params_.weights;
  const int top_k = request.top_k ? *request.top_k : params_.top_k;
  const std::optional<Eigen::Vector2d> v0_ego = Eigen::Vector2d(request.ego.speed, 0.0);
  const size_t n = end - begin;
  const size_t keep = std::min(n, size_t(top_k) + 1);
  // Hard safety first: a candidate whose footprint covers a forecast obstacle cell at any waypoint
  // is never preferred over one that does not; among those that do, fewer such waypoints first.
  // The network ranks within each group (ties to the lower, more left, index). So only the
  // groups that can fill the `keep` first places need the network: the hard safety test runs on
  // every candidate, the measures and the network on the fewest waypoint counts that hold `keep`
  // candidates (with traffic ahead, a third to a half of the candidates collide somewhere). The ranking is
  // the one of scoring them all (LearnedPlan.ScoresOnlyTheSafestGroupsAsIfAllWereScored).
  thread_local std::vector<const Trajectory*> all, chosen;
  thread_local std::vector<int> colliding;
  thread_local std::vector<size_t> chosen_index;
  all.clear();
  for (size_t k = begin; k < end; ++k) all.push_back(&candidates[k].trajectory);
  learnedScorerCollisions(maps, all, params_, &colliding);
  std::array<size_t, LearnedScorerLayout::kSteps + 1> per_count{};
  for (const int c : colliding) ++per_count[size_t(c)];
  int worst_needed = 0;  // the largest waypoint count the first `keep` places can hold
  size_t reached = per_count[0];
  while (reached < keep) reached += per_count[size_t(++worst_needed)];
  chosen.clear();
  chosen_index.clear();
  for (size_t k = 0; k < n; ++k)
    if (colliding[k] <= worst_needed) chosen.push_back(all[k]), chosen_index.push_back(k);
  // Reused per worker thread: 1800 rows are 0.8 MB, which malloc maps fresh (and the kernel
  // faults in page by page) on every plan.
  thread_local std::vector<float> features;
  learnedScorerFeatures(maps, chosen, request.ego, request.command, params_, &features, nullptr);
  // Zero rows up to the network's pass size here, where the buffer is reused (score would copy).
  if (!chosen.empty())
    features.resize(LearnedScorer::passRows(chosen.size()) * size_t(LearnedScorerLayout::kFeatures), 0.0f);
  const StatusOr<std::vector<float>> scores = scorer_->score(features);
  if (!scores.ok()) {
    result.status = Status::error("learned scorer: " + scores.status().message);
    return result;
  }
  const std::vector<float>& sc = *scores;  // by position in `chosen`
  std::vector<size_t> ranked(chosen.size());
  std::iota(ranked.begin(), ranked.end(), size_t(0));
  std::partial_sort(ranked.begin(), ranked.begin() + std::ptrdiff_t(keep), ranked.end(),
                    [&](size_t a, size_t b) {
                      const int ca = colliding[chosen_index[a]], cb = colliding[chosen_index[b]];
                      if (ca != cb) return ca < cb;
                      if (sc[a] != sc[b]) return sc[a] > sc[b];
                      return a < b;  // `chosen` keeps the candidates' order
                    });
  std::vector<size_t> order(keep);
  for (size_t r = 0; r < keep; ++r) order[r] = chosen_index[ranked[r]];
  fillRanked(maps, candidates, begin, order, w, params_, request.target_ego, v0_ego, &result);
  result.candidates_sampled = candidates.size();
  result.candidates_evaluated = n;
  result.candidates_costed = chosen.size();
  result.candidates_colliding =
      size_t(std::count_if(colliding.begin(), colliding.end(), [](int c) { return c > 0; }));
  result.status = keep == 0 ? Status::error("no candidates to evaluate") : Status::success();
  return result;
}

PlanResult Planner::planByCost(const CostMaps& maps, const PlanInput& request,
                               const std::vector<Candidate>& candidates, size_t begin, size_t end) const {
  PlanResult result;
  const CostWeights& w = request.weights ? *request.weights : params_.weights;
  const int top_k = request.top_k ? *request.top_k : params_.top_k;
  const std::vector<double> times = maps.layerTimes();
  // Comfort starts from the ego's present velocity, along its present heading.
  const std::optional<Eigen::Vector2d> v0_ego = Eigen::Vector2d(request.ego.speed, 0.0);
  const size_t n = end - begin;
  const size_t keep = std::min(n, size_t(top_k) + 1);

  // Exact branch and bound. Map terms are >= 0, so comfort + progress (cheap, no maps) bounds a
  // candidate's total from below: candidates are costed in order of that bound, each stops as soon
  // as its running total exceeds the (top_k + 1)-th best total so far, and the loop stops when
  // the bound itself does. The kept set is exactly the one exhaustive costing would keep (ties go
  // to the lower, more left, candidate index), which test_reference checks.
  std::vector<double> bound(n);
  for (size_t k = 0; k < n; ++k) {
    double comfort, progress;
    trajectoryTerms(candidates[begin + k].trajectory, w, params_, request.target_ego, &comfort, &progress,
                    v0_ego);
    bound[k] = comfort + progress;
  }
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t(0));
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return bound[a] < bound[b] || (bound[a] == bound[b] && a < b); });
  using Scored = std::pair<double, size_t>;  // (total, k); lexicographic order = preference order
  std::vector<Scored> kept;                  // max-heap: the worst kept on top
  size_t costed = 0;
  WaypointEvaluation we;
  for (const size_t k : order) {
    const bool full = kept.size() == keep;
    if (full && bound[k] > kept.front().first) break;
    ++costed;
    const auto& wps = candidates[begin + k].trajectory.waypoints;
    double total = bound[k], px = 0.0, py = 0.0, prev_t = 0.0;
    bool pruned = false;
    for (size_t j = 0; j < wps.size(); ++j) {
      const double x = wps[j].p_ego.x(), y = wps[j].p_ego.y();
      // ST-P3's speed for the margin term: the finite difference from the previous waypoint.
      const double speed = std::sqrt((x - px) * (x - px) + (y - py) * (y - py)) / (times[j] - prev_t);
      maps.waypointTerms(j, x, y, std::cos(wps[j].heading), std::sin(wps[j].heading), speed, w, params_, &we);
      total += we.safety + we.headway + we.road + we.volume;
      if (full && total > kept.front().first) {
        pruned = true;
        break;
      }
      px = x, py = y, prev_t = times[j];
    }
    if (pruned) continue;
    const Scored s{total, k};
    if (!full) {
      kept.push_back(s);
      std::push_heap(kept.begin(), kept.end());
    } else if (s < kept.front()) {
      std::pop_heap(kept.begin(), kept.end());
      kept.back() = s;
      std::push_heap(kept.begin(), kept.end());
    }
  }
  std::sort_heap(kept.begin(), kept.end());
  std::vector<size_t> best_order;
  for (const Scored& s : kept) best_order.push_back(s.second);

  fillRanked(maps, candidates, begin, best_order, w, params_, request.target_ego, v0_ego, &result);
  result.candidates_sampled = candidates.size();
  result.candidates_evaluated = end - begin;
  result.candidates_costed = costed;
  result.status = best_order.empty() ? Status::error("no candidates to evaluate") : Status::success();
  return result;
}

CheckResult Planner::check(const PlanningScene& scene, const CheckInput& request) const {
  const StatusOr<CostMaps> maps = CostMaps::build(scene, params_);
  if (!maps.ok()) {
    CheckResult r;
    r.status = maps.status();
    return r;
  }
  return check(*maps, request);
}

CheckResult Planner::check(const CostMaps& maps, const CheckInput& request) const {
  CheckResult result;
  if (request.weights) {
    if (const Status st = request.weights->isValid(); !st.ok()) {
      result.status = Status::error("request weights: " + st.message);
      return result;
    }
  }
  if (request.target_ego && !request.target_ego->allFinite()) {
    result.status = Status::error("target must be finite");
    return result;
  }
  if (request.ego) {
    if (Status st = request.ego->isValid(); !st.ok()) {
      result.status = std::move(st);
      return result;
    }
  }
  std::optional<Eigen::Vector2d> v0_ego;
  if (request.ego) v0_ego = Eigen::Vector2d(request.ego->speed, 0.0);
  if (request.trajectories.empty()) {
    result.status = Status::error("no trajectories to check");
    return result;
  }
  const CostWeights& w = request.weights ? *request.weights : params_.weights;
  const std::vector<double> times = maps.layerTimes();
  // The learned scorer scores trajectories with one waypoint on each layer it was trained on.
  std::vector<Trajectory> filled;
  bool learned_fits = params_.scorer == Scorer::kLearned;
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
        err << "trajectory " << k << " waypoint " << i << " at t=" << wp.t
            << " s matches no layer (layers at " << times.front() << " .. " << times.back()
            << " s, tolerance " << params_.time_tolerance << " s)";
        break;
      }
      layer_of.push_back(nearest);
    }
    if (err.tellp() != 0) {
      result.status = Status::error(err.str());
      result.evaluations.clear();
      return result;
    }
    fillHeadingsFromPositions(traj);
    result.evaluations.push_back(
        evaluateTrajectory(maps, traj, layer_of, w, params_, request.target_ego, true, v0_ego));
    for (size_t i = 0; i < layer_of.size(); ++i) learned_fits = learned_fits && layer_of[i] == i;
    learned_fits = learned_fits && layer_of.size() == maps.numLayers();
    filled.push_back(std::move(traj));
  }
  if (params_.scorer == Scorer::kLearned) {
    // A client trajectory cannot be extended past the layers as a sampled candidate can.
    const Status accepts = times.size() == size_t(LearnedScorerLayout::kSteps)
                               ? learnedScorerAccepts(times)
                               : Status::error("the learned scorer scores trajectories over " +
                                               std::to_string(LearnedScorerLayout::kSteps) +
                                               " layers; these are " + std::to_string(times.size()));
    if (!accepts.ok()) {
      result.scorer_note = accepts.message + ": not scored";
    } else if (!learned_fits) {
      result.scorer_note =
          "the learned scorer scores trajectories with one waypoint on every layer: not scored";
    } else {
      std::vector<const Trajectory*> ptrs;
      for (const Trajectory& t : filled) ptrs.push_back(&t);
      std::vector<float> features;
      std::vector<int> colliding;
      learnedScorerFeatures(maps, ptrs, request.ego ? *request.ego : EgoState{}, std::nullopt, params_,
                            &features, &colliding);
      const StatusOr<std::vector<float>> scores = scorer_->score(features);
      if (!scores.ok()) {
        result.status = Status::error("learned scorer: " + scores.status().message);
        result.evaluations.clear();
        return result;
      }
      result.learned_scores.assign(scores->begin(), scores->end());
      result.scorer = Scorer::kLearned;
    }
  }
  result.status = Status::success();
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

RolloutResult Planner::rollout(const PlanningScene& initial, const PlanInput& request, int steps,
                               const ForecastFn& forecast) const {
  RolloutResult result;
  if (steps < 1 || steps > 1000) {
    result.status = Status::error("rollout steps must be in [1, 1000]");
    return result;
  }
  if (!forecast) {
    result.status = Status::error("rollout needs a forecast callback");
    return result;
  }
  PlanningScene scene = initial;
  PlanInput req = request;
  Eigen::Isometry2d T_start_ego = Eigen::Isometry2d::Identity();
  double t = 0.0;
  for (int s = 1; s <= steps; ++s) {
    RolloutStep step;
    step.T_start_ego = T_start_ego;
    step.t = t;
    step.plan = plan(scene, req);
    if (!step.plan.status.ok()) {
      result.status =
          Status::error("plan at rollout step " + std::to_string(s) + ": " + step.plan.status.message);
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
    action.ego.acceleration = std::clamp((action.ego.speed - req.ego.speed) / first.t, -20.0, 20.0);
    req.ego = action.ego;
    StatusOr<PlanningScene> next = forecast(action);  // eq. 2: s_{t+2} from W(..., a_{t+1})
    if (!next.ok()) {
      result.status = Status::error("forecast after rollout step " + std::to_string(s) +
                                    " failed: " + next.status().message);
      return result;
    }
    scene = *std::move(next);
  }
  result.status = Status::success();
  return result;
}

}  // namespace occ4d::planner
