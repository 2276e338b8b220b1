#pragma once
// The built-in scene of `occ4d-render --demo`: a street with traffic over a few future layers,
// candidate trajectories and a cost map, so renders can be made (and docs/render_example.png
// regenerated) without a running server.

#include <vector>

#include "occ4d/model/layer_cloud.hpp"
#include "occ4d/render/render.hpp"

namespace occ4d::render::demo {

/// Future layer j (t = 0.5·j s) of the street; cars move by their flow each step.
LayerCloud streetLayer(int step);

/// Ego pose, candidate trajectories, the chosen one and a cost map for layer `step`, written
/// into `options` (which keeps its view settings).
void addPlanning(const LayerCloud& layer, int step, RenderOptions& options);

}  // namespace occ4d::render::demo
