#include "plan_service.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>

#include "cancel_book.hpp"
#include "occ4d/model/layer_cloud.hpp"

namespace occ4d::server {

namespace {

std::optional<Command> commandOf(int8_t c) {
  if (c == 0) return Command::kLeft;
  if (c == 1) return Command::kForward;
  if (c == 2) return Command::kRight;
  return std::nullopt;
}

/// BEV layers j = 1..steps from the fused map, in the newest ego frame. steps = 0: every fused
/// future layer there is, up to kDefaultHorizonSteps. Without them, `why` says why: kNotReady for
/// an empty map (as export answers), else kBadRequest.
std::optional<planner::PlanningScene> sceneFromMap(TimeLayeredMap& map, uint32_t steps, ServiceStatus* why) {
  if (map.empty()) {
    why->fail(ReplyStatus::kNotReady, "no forecast has been fused yet: nothing to plan on");
    return std::nullopt;
  }
  const double dt = map.params().layer_dt;
  const int64_t k_now = layerKey(map.newestStamp(), dt);
  std::map<int64_t, bool> present;
  for (const auto& l : map.layers()) present[l.key] = true;
  if (steps == 0) {
    while (steps < kDefaultHorizonSteps && present.count(k_now + int64_t(steps) + 1)) ++steps;
    if (steps == 0) {
      why->fail(ReplyStatus::kBadRequest,
                "the fused forecasts have no future layer after now: nothing to plan on");
      return std::nullopt;
    }
  }
  std::vector<planner::ForecastLayer> layers;
  for (uint32_t j = 1; j <= steps; ++j) {
    if (!present.count(k_now + j)) {
      why->fail(ReplyStatus::kBadRequest, "no fused layer at now + " + std::to_string(j * dt) +
                                              " s; the forecasts reach " + std::to_string(j - 1) +
                                              " steps: ask for a shorter horizon");
      return std::nullopt;
    }
    const LayerCloud cloud = map.layerCloud(k_now + int64_t(j), /*ego_frame=*/true, 0.0f);
    planner::ForecastLayer& layer = layers.emplace_back();
    layer.t = j * dt;
    layer.voxel_xy = float(cloud.resolution);
    layer.voxels.reserve(cloud.points.size());
    for (const auto& p : cloud.points)
      layer.voxels.push_back({Eigen::Vector3f(p.x, p.y, p.z), p.label, p.probability});
  }
  return planner::planningSceneFromLayers(planner::PlannerParams{}.grid, layers);
}

}  // namespace

/// Cost maps of the newest fused map, shared by every plan and check request until the next frame
/// is fused: building them (layer clouds, rasterising, summed-area tables) costs tens of ms, a
/// plan on them a few. Keyed by map version, horizon and ego size (the footprint shapes the maps).
/// One build at a time: concurrent requests for a new version wait for it instead of repeating it.
class PlanService::CostMapCache {
 public:
  struct Entry {
    uint64_t version = 0;
    uint32_t steps = 0;  // as asked (0: as far as the layers reach)
    double length = 0, width = 0;
    std::shared_ptr<const planner::CostMaps> maps;
  };

  std::shared_ptr<const planner::CostMaps> get(TimeLayeredMap& map, uint32_t steps, const EgoQuery& ego,
                                               const planner::Planner& planner, ServiceStatus* why) {
    std::lock_guard lock(mutex_);
    const uint64_t version = map.version();
    for (const Entry& e : entries_)
      if (e.version == version && e.steps == steps && e.length == ego.length && e.width == ego.width) {
        return e.maps;
      }
    auto scene = sceneFromMap(map, steps, why);
    if (!scene) return nullptr;
    auto maps = planner.prepare(*scene);
    if (!maps.ok()) {
      why->fail(ReplyStatus::kBadRequest, maps.status().message);
      return nullptr;
    }
    auto shared = std::make_shared<const planner::CostMaps>(std::move(*maps));
    // Entries of older versions are never asked for again.
    entries_.erase(std::remove_if(entries_.begin(), entries_.end(),
                                  [&](const Entry& e) { return e.version != version; }),
                   entries_.end());
    if (entries_.size() >= kMaxEntries) entries_.erase(entries_.begin());
    entries_.push_back({version, steps, ego.length, ego.width, shared});
    return shared;
  }

 private:
  static constexpr size_t kMaxEntries = 8;
  std::mutex mutex_;
  std::vector<Entry> entries_;
};

std::string plannerLabel(const std::string& name, planner::Scorer configured, planner::Scorer used,
                         const std::string& note, const char* fallback) {
  if (configured != planner::Scorer::kLearned || used == planner::Scorer::kLearned) return name;
  std::string why = note;
  for (const char* tail : {": ranked by cost", ": not scored"}) {
    const std::string t = tail;
    if (why.size() >= t.size() && why.compare(why.size() - t.size(), t.size(), t) == 0)
      why.erase(why.size() - t.size());
  }
  return name + " (" + fallback + (why.empty() ? "" : ": " + why) + ")";
}

PlanService::PlanService(TimeLayeredMap& map, const ServerConfig& config, Forecasting forecasting)
    : map_(map),
      config_(config),
      forecasting_(std::move(forecasting)),
      cache_(std::make_unique<CostMapCache>()),
      planner_name_(plannerDescription(config)) {
  const planner::PlannerParams params = configuredParams();
  if (params.scorer == planner::Scorer::kLearned) {
    auto scorer = planner::LearnedScorer::builtin();
    // Planner's constructor reports a model that does not load, per request, as a bad request.
    if (scorer.ok()) scorer_ = *std::move(scorer);
  }
  try {
    planner_.emplace(params, scorer_);
  } catch (const std::exception& e) {
    planner_error_ = e.what();
  }
}

PlanService::~PlanService() = default;

void PlanService::settle(ServiceStatus& s, const RequestControl* control) {
  if (control && control->cancelled()) s.fail(ReplyStatus::kCancelled, kCancelledWhileRunning);
}

planner::PlannerParams PlanService::configuredParams() const {
  planner::PlannerParams p;
  if (const auto profile = planner::plannerProfileFromName(config_.planner))
    planner::applyPlannerProfile(*profile, &p);
  if (const auto sampler = planner::samplerProfileFromName(config_.plan_sampler))
    planner::applySamplerProfile(*sampler, &p);
  p.unknown_road_cost = config_.plan_unknown_road_cost;
  return p;
}

planner::Planner PlanService::plannerFor(const EgoQuery& ego) const {
  if (!planner_) throw std::invalid_argument(planner_error_);
  if (ego.length <= 0 && ego.width <= 0) return *planner_;
  const planner::PlannerParams& p = planner_->params();
  return planner_->withEgoSize(ego.length > 0 ? ego.length : p.ego_length,
                               ego.width > 0 ? ego.width : p.ego_width);
}

double PlanService::speedOf(const EgoQuery& ego) const {
  return ego.speed >= 0 ? ego.speed : map_.egoSpeed();
}

PlanOutcome PlanService::refusedPlan(std::string why, const RequestControl* control) const {
  PlanOutcome a = refused<PlanOutcome>(std::move(why), control);
  a.t0 = map_.newestStamp();
  a.T_world_ego = map_.newestPose();
  return a;
}

PlanOutcome PlanService::plan(const PlanQuery& q, const RequestControl* control) const {
  const auto t0 = std::chrono::steady_clock::now();
  PlanOutcome a;
  try {
    const planner::Planner planner = plannerFor(q.ego);
    if (auto maps = cache_->get(map_, q.horizon_steps, q.ego, planner, &a)) {
      planner::PlanInput pr;
      pr.ego = {speedOf(q.ego), q.ego.curvature, map_.egoAcceleration()};
      pr.command = commandOf(q.command);
      if (q.has_weights)
        pr.weights = planner::CostWeights{q.weights[0], q.weights[1], q.weights[2],
                                          q.weights[3], q.weights[4], q.weights[5]};
      pr.top_k = int(q.top_k);
      a.result = planner.plan(*maps, pr);
      if (!a.result.status.ok()) a.fail(ReplyStatus::kBadRequest, a.result.status.message);
      a.planner = plannerLabel(planner_name_, planner.params().scorer, a.result.scorer, a.result.scorer_note);
    }
  } catch (const std::exception& e) {
    a.fail(ReplyStatus::kBadRequest, e.what());
  }
  settle(a, control);
  a.t0 = map_.newestStamp();
  a.T_world_ego = map_.newestPose();
  a.plan_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return a;
}

CheckOutcome PlanService::check(const CheckQuery& q, const RequestControl* control) const {
  CheckOutcome a;
  std::vector<planner::Trajectory> trajectories;
  trajectories.reserve(q.trajectories.size());
  for (const auto& in : q.trajectories) {
    planner::Trajectory tr;
    tr.waypoints.reserve(in.size());
    for (const auto& w : in) tr.waypoints.push_back({w.t, Eigen::Vector2d(w.x, w.y), w.heading, w.speed});
    trajectories.push_back(std::move(tr));
  }
  const uint32_t steps = uint32_t(std::lround(q.t_max / map_.params().layer_dt));
  try {
    const planner::Planner planner = plannerFor(q.ego);
    if (auto maps = cache_->get(map_, std::max(1u, steps), q.ego, planner, &a)) {
      planner::CheckInput cr;
      cr.trajectories = std::move(trajectories);
      cr.ego = planner::EgoState{speedOf(q.ego), q.ego.curvature, map_.egoAcceleration()};
      planner::CheckResult r = planner.check(*maps, cr);
      if (!r.status.ok()) {
        a.fail(ReplyStatus::kBadRequest, r.status.message);
      } else {
        a.evaluations = std::move(r.evaluations);
        a.learned_scores = std::move(r.learned_scores);
        a.planner =
            plannerLabel(planner_name_, planner.params().scorer, r.scorer, r.scorer_note, "not scored");
      }
    }
  } catch (const std::exception& e) {
    a.fail(ReplyStatus::kBadRequest, e.what());
  }
  settle(a, control);
  if (!a.ok()) {
    a.evaluations.clear();
    a.learned_scores.clear();
  }
  return a;
}

RolloutOutcome PlanService::rollout(const RolloutQuery& q, const RequestControl* control) const {
  RolloutOutcome a;
  const uint32_t horizon = q.horizon_steps ? q.horizon_steps : kDefaultRolloutHorizonSteps;
  std::vector<ObservedFrame> history;
  if (!forecasting_.forecaster) {
    a.fail(ReplyStatus::kBadRequest,
           "rollout needs the server's own forecaster (config forecaster is 'none')");
  } else {
    history = forecasting_.history ? forecasting_.history() : std::vector<ObservedFrame>{};
    if (history.empty())
      a.fail(ReplyStatus::kNotReady,
             "rollout needs observations: none received yet (publish ObservationFrames)");
  }
  if (a.ok()) {
    try {
      const double dt = config_.map.layer_dt;
      // The executed steps so far, as (dx, dy) in the ego frame of the step before: with the
      // plan's own next steps this is the action condition of the next forecast (eq. 3-4).
      std::vector<Eigen::Vector2d> executed_steps;
      auto forecast_scene = [&](const planner::RolloutAction* act) -> StatusOr<planner::PlanningScene> {
        // A cancelled rollout stops here, before its next forecast.
        if (control && control->cancelled()) return Status::error(kCancelledWhileRunning);
        ActionCondition action;
        size_t done = 0;
        Eigen::Isometry2d T_start_ego = Eigen::Isometry2d::Identity();
        if (act) {
          executed_steps.push_back(act->T_prev_ego.translation());
          done = executed_steps.size();
          action = act->action;
          T_start_ego = act->T_start_ego;
          std::vector<Eigen::Vector2d> traj = executed_steps;
          traj.insert(traj.end(), act->action.trajectory.begin(), act->action.trajectory.end());
          action.trajectory = traj;
        }
        forecast::ForecastResult fr;
        const forecast::Horizon h{uint32_t(done + horizon), dt};
        const forecast::Status st =
            forecasting_.forecaster->forecast(history, action, h, history.back().grid, fr);
        if (!st.ok()) return Status::error("forecaster: " + st.message);
        std::vector<planner::ForecastLayer> layers;
        uint32_t n = 0;
        for (uint32_t j = 1; j <= horizon; ++j) {
          layers.push_back(planner::forecastLayerFromOccupancy(
              j * dt, fr.frame.grid, fr.frame.steps[done + j].occupancy, T_start_ego.inverse()));
          n += uint32_t(layers.back().voxels.size());
        }
        a.forecast_voxels.push_back(n);
        return planner::planningSceneFromLayers(planner::PlannerParams{}.grid, layers);
      };
      auto initial = forecast_scene(nullptr);
      if (!initial.ok()) {
        a.fail(ReplyStatus::kBadRequest, initial.status().message);
      } else {
        const planner::Planner planner = plannerFor(q.ego);
        planner::PlanInput pr;
        pr.ego = {speedOf(q.ego), q.ego.curvature, map_.egoAcceleration()};
        pr.command = commandOf(q.command);
        a.result = planner.rollout(*initial, pr, int(q.steps),
                                   [&](const planner::RolloutAction& act) { return forecast_scene(&act); });
        if (!a.result.status.ok()) a.fail(ReplyStatus::kBadRequest, a.result.status.message);
        a.planner = planner_name_;
        for (const planner::RolloutStep& s : a.result.steps)
          if (s.plan.scorer != planner.params().scorer) {
            a.planner =
                plannerLabel(planner_name_, planner.params().scorer, s.plan.scorer, s.plan.scorer_note);
            break;
          }
      }
    } catch (const std::exception& e) {
      a.fail(ReplyStatus::kBadRequest, e.what());
    }
  }
  settle(a, control);
  return a;
}

}  // namespace occ4d::server
