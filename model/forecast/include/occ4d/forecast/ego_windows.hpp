#pragma once
// Ego-centric future windows (Drive-OccWorld's action control figures): each forecast step
// expressed in the ego frame the action implies for that step, instead of the present ego frame.

#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::forecast {

/// Step j of `result` as seen from T_world_ego_future[j], on `grid` (centred on the future ego):
/// stamp = t0 + j * dt, flow rotated into that frame. Nearest-neighbour resampling by inverse
/// mapping, so rotated windows have no holes. Cells outside the present forecast stay unlisted.
std::vector<ObservedFrame> egoWindows(const ForecastResult& result, const GridSpec& grid);

/// One step only.
ObservedFrame egoWindow(const ForecastResult& result, uint32_t j, const GridSpec& grid);

}  // namespace occ4d::forecast
