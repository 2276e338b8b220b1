#pragma once
// The world-model interface (docs/DESIGN.md "World model"): history of observed frames + an action
// condition -> future occupancy, class and backward centripetal flow, plus the ego's future poses
// that the action implies. Implementations are registered by name ("kinematic", "static") so a
// server config can pick one; a learned forecaster plugs in behind the same interface.

#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "occ4d/model/action.hpp"
#include "occ4d/model/frame.hpp"
#include "occ4d/model/grid.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d::forecast {

/// How far and how finely to forecast: steps j = 1..steps at j * dt after the present.
struct Horizon {
  uint32_t steps = 4;  ///< f (Cam4DOcc / Drive-OccWorld: 4 future frames at 0.5 s = 2 s)
  double dt = 0.5;     ///< s between steps (nuScenes keyframes)
};

/// What a forecaster knows about one instance it moved (for inspection, tests and the planner).
struct InstanceForecast {
  int id = 0;
  int cls = 0;
  Eigen::Vector3d centre_ego = Eigen::Vector3d::Zero();    ///< at the present, present ego frame
  Eigen::Vector2d velocity_ego = Eigen::Vector2d::Zero();  ///< m/s, present ego frame
  double yaw_rate = 0.0;                                   ///< rad/s, + = left
  int observed_frames = 0;                                 ///< history frames in which the instance was found
  bool seen_at_present = true;                      ///< false: occluded now, carried from an earlier frame
  std::vector<Eigen::Vector3d> future_centres_ego;  ///< j = 0..f, present ego frame
};

/// A forecast and the ego motion it assumes.
struct ForecastResult {
  /// stamp and T_world_ego of the present (last history) frame; steps j = 0..f all in that
  /// present ego frame (j = 0 is the present observation re-emitted) -- what the server fuses.
  ForecastFrame frame;
  /// T_world_ego at each step j = 0..f implied by the action condition ([0] = present pose).
  std::vector<Eigen::Isometry3d> T_world_ego_future;
  std::vector<InstanceForecast> instances;  ///< empty for forecasters without instances
};

/// ok() or a message saying what was wrong with the request (occ4d::Status).
using Status = occ4d::Status;

class Forecaster {
 public:
  virtual ~Forecaster() = default;
  virtual std::string_view name() const = 0;
  /// `history`: h+1 observed frames, oldest first, strictly increasing stamps; the last one is the
  /// present. Each frame may have its own grid. `grid` is the output grid (present ego frame).
  /// Must be callable concurrently from several threads on one instance.
  virtual Status forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                          const Horizon& horizon, const GridSpec& grid, ForecastResult& out) const = 0;
};

/// Checks what every forecaster needs: a non-empty history with increasing finite stamps, valid
/// grids and poses, a sane horizon and a valid output grid. ok() or the first problem found.
Status checkRequest(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                    const Horizon& horizon, const GridSpec& grid);

// ---- factory ---------------------------------------------------------------------------------

/// Makes a forecaster, or says why it cannot (e.g. a model that does not load).
using ForecasterFactory = std::function<StatusOr<std::unique_ptr<Forecaster>>()>;

/// Registers (or replaces) a factory under `name`. "kinematic" and "static" are built in.
void registerForecaster(const std::string& name, ForecasterFactory factory);
/// A new forecaster with default parameters (never null), or why not: an unknown name (the
/// message names the known ones) or its factory's failure.
StatusOr<std::unique_ptr<Forecaster>> makeForecaster(std::string_view name);
/// Registered names, sorted.
std::vector<std::string> forecasterNames();

}  // namespace occ4d::forecast
