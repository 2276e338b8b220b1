// The fast cost (summed-area tables, per-row intervals, bounding-box early outs) against the
// brute-force reference (reference_cost.hpp) on random maps.
//
// Tolerance: 1e-9 absolute per waypoint term. Both sum the same cells of the same quantised
// values (the fast tables are exact integers), so they differ only by the order of double
// additions (~1e-13). Collision flags must be identical; clearances agree to 1e-12 m (same formula).
// The maps are random but seeded, so the test is deterministic.

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <tuple>

#include "occ4d/planner/planner.hpp"
#include "occ4d/planner/synthetic.hpp"
#include "reference_cost.hpp"

namespace occ4d::planner {
namespace {

// Random blobs (cars, walls) of random probability on random driveable patches, plus sparse
// speckle, so both the early outs and the row sums are exercised.
PlanningScene randomScene(uint64_t seed, int layers, const BevGrid& grid = {}) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  PlanningScene s;
  s.grid = grid;
  const Eigen::Vector2d lo = grid.origin, span = grid.resolution * grid.dims.cast<double>();
  auto anywhere = [&] { return Eigen::Vector2d(lo.x() + U(rng) * span.x(), lo.y() + U(rng) * span.y()); };
  for (int j = 1; j <= layers; ++j) {
    BevLayer l = BevLayer::empty(grid, 0.5 * j);
    for (int k = 0; k < 25; ++k)
      paintRectangle(l.driveable_prob, grid, anywhere(), U(rng) * M_PI, 5 + 40 * U(rng), 3 + 20 * U(rng),
                     float(U(rng)));
    for (int k = 0; k < 40; ++k)
      paintRectangle(l.movable_prob, grid, anywhere(), U(rng) * M_PI, 0.5 + 5 * U(rng), 0.5 + 2.5 * U(rng),
                     float(U(rng)));
    for (int k = 0; k < 300; ++k) {
      const int ix = int(U(rng) * grid.dims.x()), iy = int(U(rng) * grid.dims.y());
      l.movable_prob(ix, iy) = float(U(rng));
      l.occupied_prob(ix, iy) = float(U(rng));
    }
    // Every other layer has patches of known ground (tri-state road term); the rest are all known.
    if (j % 2 == 0) {
      l.known_prob = BevArray::Zero(grid.dims.x(), grid.dims.y());
      for (int k = 0; k < 30; ++k)
        paintRectangle(l.known_prob, grid, anywhere(), U(rng) * M_PI, 5 + 40 * U(rng), 3 + 20 * U(rng),
                       float(U(rng)));
    }
    s.layers.push_back(std::move(l));
  }
  return s;
}

void expectSameTerms(const WaypointEvaluation& fast, const WaypointEvaluation& ref,
                     const std::string& where) {
  EXPECT_NEAR(fast.safety, ref.safety, 1e-9) << where;
  EXPECT_NEAR(fast.headway, ref.headway, 1e-9) << where;
  EXPECT_NEAR(fast.road, ref.road, 1e-9) << where;
  EXPECT_NEAR(fast.volume, ref.volume, 1e-9) << where;
  EXPECT_EQ(fast.collision, ref.collision) << where;
  EXPECT_NEAR(fast.clearance, ref.clearance, 1e-12) << where;
}

class FastEqualsReference : public ::testing::TestWithParam<double> {};

TEST_P(FastEqualsReference, PerWaypointOnRandomMapsAndPoses) {
  PlannerParams p;
  p.term_clamp = 1e9;  // no clamp, so that a difference cannot hide behind it
  p.footprint_forward_offset = GetParam();
  p.collision_penalty = 37.0;  // outside the clamp too: a footprint over an obstacle cell pays it once
  const CostWeights w{1, 1, 1, 1, 1, 1};
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int nonzero_safety = 0, nonzero_road = 0, nonzero_headway = 0, collisions = 0;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    const PlanningScene scene = randomScene(seed, 3);
    const auto maps = CostMaps::build(scene, p);
    ASSERT_TRUE(maps.ok()) << maps.status().message;
    for (int k = 0; k < 400; ++k) {
      // Poses across and beyond the grid (+-60 m), every heading, incl. exact axis headings.
      const double heading = k % 10 == 0 ? (k / 10 % 4) * M_PI / 2 : (U(rng) * 2 - 1) * M_PI;
      const Waypoint wp{0.5, {-60 + 120 * U(rng), -60 + 120 * U(rng)}, heading, 0.0};
      const double speed = 15 * U(rng);
      const size_t j = k % 3;
      WaypointEvaluation fast;
      maps->waypointTerms(j, wp, speed, w, p, &fast);
      maps->collisionAndClearance(j, wp, p, &fast);
      const WaypointEvaluation ref = reference::waypointTerms(scene.grid, scene.layers[j], wp, speed, w, p);
      expectSameTerms(fast, ref, "seed " + std::to_string(seed) + " pose " + std::to_string(k));
      nonzero_safety += ref.safety > 0;
      nonzero_road += ref.road > 0;
      nonzero_headway += ref.headway > 0;
      collisions += ref.collision;
    }
  }
  // The random maps must actually exercise every term.
  EXPECT_GT(nonzero_safety, 300);
  EXPECT_GT(nonzero_road, 800);
  EXPECT_GT(nonzero_headway, 50);
  EXPECT_GT(collisions, 50);
}

INSTANTIATE_TEST_SUITE_P(FootprintOffsets, FastEqualsReference, ::testing::Values(0.0, 0.5));

TEST(FastEqualsReference, OddGridAndResolution) {
  // A non-square grid at 0.4 m with an off-centre origin.
  BevGrid g;
  g.origin = {-20.3, -35.1};
  g.resolution = 0.4;
  g.dims = {123, 171};
  const PlanningScene scene = randomScene(7, 2, g);
  PlannerParams p;
  p.term_clamp = 1e9;
  const CostWeights w{1, 1, 1, 1, 1, 1};
  const auto maps = CostMaps::build(scene, p);
  ASSERT_TRUE(maps.ok()) << maps.status().message;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int k = 0; k < 300; ++k) {
    const Waypoint wp{0.5, {-25 + 55 * U(rng), -40 + 75 * U(rng)}, (U(rng) * 2 - 1) * M_PI, 0.0};
    const double speed = 10 * U(rng);
    WaypointEvaluation fast;
    maps->waypointTerms(k % 2, wp, speed, w, p, &fast);
    maps->collisionAndClearance(k % 2, wp, p, &fast);
    expectSameTerms(fast, reference::waypointTerms(g, scene.layers[k % 2], wp, speed, w, p),
                    "pose " + std::to_string(k));
  }
}

TEST(FastEqualsReference, PlannerArgminIsTheReferenceArgmin) {
  // Whole plans with the reference weights and clamps: the planner's best total must be the
  // minimum of the brute-force totals over every candidate of the command's third.
  const Planner planner;
  const SyntheticScene syn = makeSyntheticScene({});
  for (Command cmd : {Command::kLeft, Command::kForward, Command::kRight}) {
    PlanInput req;
    req.ego = {8.0, 0.0};
    req.command = cmd;
    const PlanResult r = planner.plan(syn.scene, req);
    ASSERT_TRUE(r.status.ok()) << r.status.message;
    const auto cands =
        sampleCandidates(req.ego, {0.5, 1.0, 1.5, 2.0, 2.5, 3.0}, planner.params(), planner.params().seed);
    const auto [b, e] = commandRange(cands.size(), cmd);
    double best = std::numeric_limits<double>::infinity();
    for (size_t i = b; i < e; ++i)
      best = std::min(best, reference::totalCost(syn.scene, cands[i].trajectory, planner.params().weights,
                                                 planner.params(), Eigen::Vector2d(req.ego.speed, 0.0)));
    EXPECT_NEAR(r.best.cost.total(), best, 1e-9) << commandName(cmd);
    EXPECT_NEAR(reference::totalCost(syn.scene, r.best.trajectory, planner.params().weights, planner.params(),
                                     Eigen::Vector2d(req.ego.speed, 0.0)),
                best, 1e-9);
  }
}

TEST(FastEqualsReference, BranchAndBoundKeepsTheExhaustiveTopK) {
  // The planner prunes candidates by a lower bound; its best + alternatives must be the k + 1
  // smallest totals of costing every candidate of the range.
  // Dense scenes (20 agents) and sparse ones (6), with and without the collision penalty: in the
  // dense ones every good candidate passes close to an agent and the bound prunes little.
  const std::vector<double> times = {0.5, 1.0, 1.5, 2.0, 2.5, 3.0};
  const std::vector<size_t> layer_of = {0, 1, 2, 3, 4, 5};
  size_t costed = 0, evaluated = 0;
  for (auto [seed, agents, penalty] :
       {std::tuple{1u, 20, 0.0}, std::tuple{2u, 20, 1000.0}, std::tuple{3u, 20, 1000.0},
        std::tuple{4u, 6, 1000.0}, std::tuple{5u, 6, 0.0}}) {
    PlannerParams params;
    params.collision_penalty = penalty;
    const Planner planner(params);
    SyntheticSceneSpec spec;
    spec.seed = seed;
    spec.num_agents = agents;
    const SyntheticScene syn = makeSyntheticScene(spec);
    const auto maps = planner.prepare(syn.scene);
    ASSERT_TRUE(maps.ok());
    for (double v0 : {2.0, 9.0}) {
      for (std::optional<Command> cmd : {std::optional<Command>(), std::optional<Command>(Command::kLeft)}) {
        for (double progress : {0.5, 0.0}) {
          PlanInput req;
          req.ego = {v0, 0.0};
          req.command = cmd;
          req.weights = planner.params().weights;
          req.weights->progress = progress;
          const PlanResult r = planner.plan(*maps, req);
          ASSERT_TRUE(r.status.ok()) << r.status.message;
          costed += r.candidates_costed;
          evaluated += r.candidates_evaluated;
          const auto cands = sampleCandidates(req.ego, times, planner.params(), planner.params().seed);
          const auto [b, e] = commandRange(cands.size(), cmd);
          std::vector<double> all;
          for (size_t i = b; i < e; ++i)
            all.push_back(evaluateTrajectory(*maps, cands[i].trajectory, layer_of, *req.weights,
                                             planner.params(), std::nullopt, false, Eigen::Vector2d(v0, 0.0))
                              .cost.total());
          std::sort(all.begin(), all.end());
          ASSERT_EQ(r.alternatives.size(), size_t(planner.params().top_k));
          EXPECT_NEAR(r.best.cost.total(), all[0], 1e-9);
          for (size_t a = 0; a < r.alternatives.size(); ++a)
            EXPECT_NEAR(r.alternatives[a].cost.total(), all[a + 1], 1e-9) << "alternative " << a;
        }
      }
    }
  }
  EXPECT_LT(costed, evaluated);  // the bound does prune on these scenes
}

}  // namespace
}  // namespace occ4d::planner
