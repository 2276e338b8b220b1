// The server plans on the same BEV layers as occ4d-plan-eval: both turn forecast layers into the
// planner's BEV with planner::planningSceneFromLayers. A forecast frame fused into a server whose
// map keeps it unchanged (the frame's own voxel size, no horizon decay, probabilities inside the
// log-odds clamp) must give the plan that plan-eval's path gives on the frame itself.

#include <gtest/gtest.h>

#include <memory>
#include <ostream>
#include <string>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/planner/planner.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "process.hpp"
#include "test_domains.hpp"

using namespace occ4d;
using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {
constexpr int kDomainPlanPaths = occ4d::testing::domains::kPlanPaths;
constexpr int kDomainPlanPathsLearned = occ4d::testing::domains::kPlanPathsLearned;
}  // namespace

// Each planner on its own server and domain (ctest runs the cases side by side); the server is
// given its planner explicitly and the local path applies the same profile, as occ4d-plan-eval
// --planner does.
struct PlannerCase {
  const char* name;
  int domain;
};

// ctest names carry the printed parameter: the name, not the struct's bytes.
void PrintTo(const PlannerCase& c, std::ostream* os) { *os << c.name; }

class PlanPaths : public ::testing::TestWithParam<PlannerCase> {};

TEST_P(PlanPaths, ServerPlanEqualsPlanEvalOnTheSameLayers) {
  const PlannerCase param = GetParam();
  const int domain = param.domain;
  const auto profile = planner::plannerProfileFromName(param.name);
  ASSERT_TRUE(profile) << param.name;
  const GridSpec grid = GridSpec::coarse();
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level", "warn", "--set",
                       "map.resolution=" + std::to_string(grid.voxel_size.x()), "--set",
                       "fusion.horizon_decay=1", "--set", std::string("planner=") + param.name});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  client::Options o;
  o.domain_id = domain;
  o.timeout = 5000ms;
  client::FramePublisher pub(o);
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Client c(o);

  ForecastFrame frame = scene::BoxScene::demo().forecast(0.0, 6, 0.5, grid, "itest", 0);
  // Probabilities the fused map holds exactly: logit(0.9) = 2.2 and logit(0.12) = -2.0 lie inside
  // the default clamp [-2, 3.5].
  for (ForecastStep& s : frame.steps) {
    s.occupancy.free_probability = 0.12f;
    for (VoxelReport& v : s.occupancy.voxels) v.probability = 0.9f;
  }
  pub.publish(frame);
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (c.status().frames_fused < 1) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused";
    std::this_thread::sleep_for(20ms);
  }
  client::PlanRequest request;
  request.command = client::PlanCommand::kForward;
  request.ego.speed = 5.0;
  request.horizon_steps = 6;
  const client::PlanAnswer served = c.plan(request);

  // occ4d-plan-eval's path on the frame's own steps 1..6.
  std::vector<planner::ForecastLayer> layers;
  for (uint32_t j = 1; j <= 6; ++j)
    layers.push_back(planner::forecastLayerFromOccupancy(j * frame.dt, frame.grid, frame.steps[j].occupancy));
  planner::PlannerParams params;  // the server's planner and the default ego size
  planner::applyPlannerProfile(*profile, &params);
  const planner::Planner planner(params);
  const planner::PlanningScene scene = planner::planningSceneFromLayers(planner.params().grid, layers);
  planner::PlanInput pr;
  pr.ego = {5.0, 0.0};
  pr.command = Command::kForward;
  const planner::PlanResult local = planner.plan(scene, pr);
  ASSERT_TRUE(local.status.ok()) << local.status.message;
  EXPECT_EQ(local.scorer, params.scorer) << local.scorer_note;
  EXPECT_EQ(served.planner, param.name) << "the reply names the planner that ranked the candidates";

  EXPECT_EQ(served.best.candidate_index, local.best.candidate_index);
  EXPECT_NEAR(served.best.cost.total, local.best.cost.total(),
              1e-3 * (1.0 + std::abs(local.best.cost.total())));
  EXPECT_NEAR(served.best.cost.safety, local.best.cost.safety,
              1e-3 * (1.0 + std::abs(local.best.cost.safety)));
  EXPECT_NEAR(served.best.cost.headway, local.best.cost.headway,
              1e-3 * (1.0 + std::abs(local.best.cost.headway)));
  ASSERT_EQ(served.best.waypoints.size(), local.best.trajectory.waypoints.size());
  for (size_t i = 0; i < served.best.waypoints.size(); ++i) {
    EXPECT_NEAR(served.best.waypoints[i].x, local.best.trajectory.waypoints[i].p_ego.x(), 1e-6) << i;
    EXPECT_NEAR(served.best.waypoints[i].y, local.best.trajectory.waypoints[i].p_ego.y(), 1e-6) << i;
    EXPECT_EQ(served.best.waypoints[i].collision, local.best.waypoints[i].collision) << i;
  }
  // The scene is not trivial: the lead car is on some candidates' way.
  const planner::CheckResult through = planner.check(scene, [&] {
    planner::CheckInput cr;
    planner::Trajectory t;
    for (int j = 1; j <= 6; ++j)
      t.waypoints.push_back({0.5 * j, Eigen::Vector2d(20.0 + 4.0 * j, 0.0), 0.0, 8.0});
    cr.trajectories.push_back(t);
    return cr;
  }());
  ASSERT_TRUE(through.status.ok()) << through.status.message;
  EXPECT_TRUE(through.evaluations[0].first_collision_t.has_value());
}

INSTANTIATE_TEST_SUITE_P(Planners, PlanPaths,
                         ::testing::Values(PlannerCase{"ego-speed", kDomainPlanPaths},
                                           PlannerCase{"learned", kDomainPlanPathsLearned}),
                         [](const ::testing::TestParamInfo<PlannerCase>& info) {
                           return info.param.domain == kDomainPlanPaths ? std::string("EgoSpeed")
                                                                        : std::string("Learned");
                         });
