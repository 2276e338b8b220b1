#include "occ4d/forecast/forecaster.hpp"

#include <cmath>
#include <map>
#include <mutex>
#include <sstream>

#include "occ4d/forecast/kinematic.hpp"
#include "occ4d/forecast/learned.hpp"
#include "occ4d/model/validation.hpp"

namespace occ4d::forecast {

Status checkRequest(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                    const Horizon& horizon, const GridSpec& grid) {
  if (history.empty()) return Status::error("history is empty: need at least the present frame");
  if (horizon.steps == 0 || horizon.steps > 64)
    return Status::error("horizon.steps must be in 1..64, got " + std::to_string(horizon.steps));
  if (!(horizon.dt > 0.0) || !std::isfinite(horizon.dt))
    return Status::error("horizon.dt must be finite and > 0");
  if (const Status st = grid.isValid(); !st.ok()) return Status::error("output grid: " + st.message);
  FrameLimits unlimited;
  unlimited.max_voxels_per_step = size_t(-1);
  unlimited.max_total_voxels = size_t(-1);
  for (size_t k = 0; k < history.size(); ++k) {
    // The present is re-emitted, so all of it is checked. Older frames were the present of an
    // earlier call (the server checks every frame it receives); here only their grid, pose and
    // stamp are checked, and instance extraction skips voxels it cannot use.
    const ObservedFrame& f = history[k];
    const std::string at = "history[" + std::to_string(k) + "]: ";
    if (k + 1 == history.size()) {
      const Validation v = validateObserved(f, unlimited);
      if (!v.ok()) return Status::error(at + v.message);
    } else {
      if (const Status st = f.grid.isValid(); !st.ok()) return Status::error(at + "grid: " + st.message);
      if (!std::isfinite(f.stamp)) return Status::error(at + "stamp is not finite");
      const Validation v = validatePose(f.T_world_ego);
      if (!v.ok()) return Status::error(at + v.message);
    }
    if (k > 0 && !(history[k].stamp > history[k - 1].stamp))
      return Status::error("history stamps must increase strictly (oldest first); history[" +
                           std::to_string(k) + "] is not after history[" + std::to_string(k - 1) + "]");
  }
  if (action.velocity && !action.velocity->allFinite()) return Status::error("action velocity is not finite");
  if (action.curvature && !std::isfinite(*action.curvature))
    return Status::error("action curvature is not finite");
  for (const auto& d : action.trajectory)
    if (!d.allFinite()) return Status::error("action trajectory has a non-finite step");
  return {};
}

namespace {

struct Registry {
  std::mutex mutex;
  std::map<std::string, ForecasterFactory, std::less<>> factories;
  Registry() {
    // Built in explicitly (not by static registrars, which a static library's linker may drop).
    factories["kinematic"] = []() -> StatusOr<std::unique_ptr<Forecaster>> {
      return std::unique_ptr<Forecaster>(std::make_unique<KinematicForecaster>());
    };
    factories["static"] = []() -> StatusOr<std::unique_ptr<Forecaster>> {
      return std::unique_ptr<Forecaster>(std::make_unique<StaticForecaster>());
    };
    factories["learned"] = [] { return makeBuiltInLearnedForecaster(); };
    factories["learned-net"] = [] { return makeBuiltInLearnedForecaster(learnedNetParams()); };
  }
};

Registry& registry() {
  static Registry r;
  return r;
}

}  // namespace

void registerForecaster(const std::string& name, ForecasterFactory factory) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.factories[name] = std::move(factory);
}

StatusOr<std::unique_ptr<Forecaster>> makeForecaster(std::string_view name) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  auto it = r.factories.find(name);
  if (it == r.factories.end()) {
    std::ostringstream s;
    s << "no forecaster '" << name << "'; known:";
    for (const auto& [n, f] : r.factories) s << " " << n;
    return Status::error(s.str());
  }
  auto made = it->second();
  if (made.ok() && !*made)
    return Status::error("the factory of forecaster '" + std::string(name) + "' made none");
  return made;
}

std::vector<std::string> forecasterNames() {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  std::vector<std::string> names;
  for (const auto& [n, f] : r.factories) names.push_back(n);
  return names;
}

}  // namespace occ4d::forecast
