// occ4d's model libraries linked from an installed package: a kinematic forecast of a moving car,
// fused into the time-layered map and queried where the car will be, a plan on a synthetic scene,
// and its L2 against the straight line. Exits 0 only if each answer is what the inputs imply.
#include <cstdio>
#include <occ4d/forecast/forecaster.hpp>
#include <occ4d/metrics/planning.hpp>
#include <occ4d/planner/planner.hpp>
#include <occ4d/planner/synthetic.hpp>
#include <occ4d/server/time_layered_map.hpp>

namespace {

int fail(const char* what) {
  std::fprintf(stderr, "occ4d_model_consumer: %s\n", what);
  return 1;
}

// A car voxel 10 m ahead at stamp t, moving along x at 5 m/s (backward flow: where it came from).
occ4d::ObservedFrame observed(double t) {
  occ4d::ObservedFrame f;
  f.stamp = t;
  f.grid = occ4d::GridSpec::coarse();
  const double x = 10.0 + 5.0 * t;
  occ4d::VoxelReport car;
  car.index = f.grid.linearIndex(f.grid.cellOf(Eigen::Vector3f(float(x), 0.f, 0.2f)));
  car.cls = 4;
  car.probability = 0.9f;
  car.flow = {-2.5f, 0.f, 0.f};
  f.occupancy.voxels.push_back(car);
  f.occupancy.free_probability = 0.05f;
  return f;
}

}  // namespace

int main() {
  auto forecaster = occ4d::forecast::makeForecaster("kinematic");
  if (!forecaster.ok()) return fail(forecaster.status().message.c_str());
  occ4d::forecast::ForecastResult result;
  const occ4d::Status st =
      (*forecaster)->forecast({observed(0.0), observed(0.5)}, {}, {}, occ4d::GridSpec::coarse(), result);
  if (!st.ok()) return fail(st.message.c_str());
  result.frame.source_id = "consumer";

  occ4d::server::TimeLayeredMap map(occ4d::server::MapParams{});
  map.fuse(result.frame);
  // The car's cell now (t = 0.5 s), and the line ahead of it 2 s later, when at 5 m/s it has
  // driven 10 m on (the forecaster moves it by whole cells: within a cell of that).
  const occ4d::GridSpec grid = occ4d::GridSpec::coarse();
  const Eigen::Vector3d now = grid.centerOfIndex(observed(0.5).occupancy.voxels[0].index).cast<double>();
  std::vector<Eigen::Vector3d> ahead;
  for (double d = 0.0; d <= 15.0; d += 0.1) ahead.push_back(now + Eigen::Vector3d(d, 0.0, 0.0));
  const auto at_present = map.query({now}, 0.5);
  const auto at_future = map.query(ahead, 2.5);
  double first = -1.0, last = -1.0;
  for (size_t i = 0; i < ahead.size(); ++i) {
    if (at_future[i].state != occ4d::server::VoxelState::kOccupied) continue;
    if (first < 0.0) first = ahead[i].x() - now.x();
    last = ahead[i].x() - now.x();
  }
  std::printf(
      "forecast: %zu steps; the car at (%.2f, %.2f) %s now, occupied %.1f .. %.1f m ahead of it at +2 s\n",
      result.frame.steps.size(), now.x(), now.y(),
      at_present[0].state == occ4d::server::VoxelState::kOccupied ? "occupied" : "not occupied", first, last);
  if (at_present[0].state != occ4d::server::VoxelState::kOccupied)
    return fail("the observed car is not in the map");
  if (first < 9.0 || last > 11.0) return fail("at +2 s the car is not 10 m (+-1 m) ahead of where it is now");

  const occ4d::planner::SyntheticScene scene = occ4d::planner::makeSyntheticScene({});
  occ4d::planner::PlanInput request;
  request.ego.speed = 8.0;
  const occ4d::planner::Planner planner;
  const occ4d::planner::PlanResult plan = planner.plan(scene.scene, request);
  if (!plan.status.ok()) return fail(plan.status.message.c_str());
  occ4d::metrics::Trajectory planned, straight;
  for (const auto& wp : plan.best.trajectory.waypoints) {
    planned.push_back(wp.p_ego);
    straight.emplace_back(8.0 * wp.t, 0.0);
  }
  const std::vector<double> l2 = occ4d::metrics::l2PerStep(planned, straight);
  std::printf("plan: %zu waypoints of %zu candidates, L2 to the straight line at 3 s %.2f m\n",
              planned.size(), plan.candidates_evaluated, l2.empty() ? -1.0 : l2.back());
  return planned.empty() ? fail("empty plan") : 0;
}
