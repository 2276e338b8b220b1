#pragma once
// Ego-centric future windows (Drive-OccWorld's action control figures): each forecast step
// expressed in the ego frame the action implies for that step, instead of the present ego frame.

#include <vector>

#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::forecast {

/// Step j of `result` as seen from T_world_ego_future[j], on `grid` (centred on the future ego):
/// stamp = t0 + j * dt, flow rotated into that frame. Resampled by forward mapping with
/// sub-voxel samples (no holes under rotation; overlaps keep the most probable voxel). Cells
/// outside the present forecast's grid stay unlisted (unknown to this forecast).
std::vector<ObservedFrame> egoWindows(const ForecastResult& result, const GridSpec& grid);

/// One step only.
ObservedFrame egoWindow(const ForecastResult& result, uint32_t j, const GridSpec& grid);

}  // namespace occ4d::forecast
