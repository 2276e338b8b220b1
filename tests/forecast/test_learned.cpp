// The learned forecaster (model/forecast/src/learned.cpp) with the model compiled in from
// model/learned/learned.onnx: a valid forecast frame, alignment of history frames through their
// poses, clear errors for a bad model or a request the network was not trained for, concurrent
// calls, and the post-processing (steps past the network's 4, flow linked to the step before,
// the kinematic fallback). The parity with the Python code is tests/learned/. Forecast quality
// is measured by the evaluation tools (model/learned/MODEL_CARD.md), not here.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <thread>

#include "occ4d/forecast/learned.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/model/validation.hpp"
#include "scene.hpp"

namespace occ4d::forecast {
namespace {

using L = LearnedLayout;
const double kDt = 0.5;

test::Box straightCar(double t) {
  test::Box b;
  b.centre_world = {8.0 * t + 6.0, 3.5};  // 8 m/s along +x
  return b;
}

Eigen::Isometry3d egoMoving(double t) { return test::planarPose(5.0 * t, 0.0, 0.0); }

// The forecaster, or nullptr with a test failure saying why it was not made.
std::unique_ptr<Forecaster> made(StatusOr<std::unique_ptr<Forecaster>> fc) {
  EXPECT_TRUE(fc.ok()) << fc.status().message;
  return fc.ok() ? std::move(fc).value() : nullptr;
}

std::unique_ptr<Forecaster> learned() { return made(makeForecaster("learned")); }

TEST(LearnedForecaster, IsRegisteredAndBuiltIn) {
  const auto names = forecasterNames();
  EXPECT_NE(std::find(names.begin(), names.end(), "learned"), names.end());
  EXPECT_GT(learnedModelBytes().size(), 10000u);
  auto fc = learned();
  ASSERT_TRUE(fc);
  EXPECT_EQ(fc->name(), "learned");
}

TEST(LearnedForecaster, MalformedModelGivesAClearError) {
  const auto empty = LearnedForecaster::create("");
  EXPECT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message.find("empty"), std::string::npos) << empty.status().message;
  const auto text = LearnedForecaster::create("this is not an ONNX file");
  EXPECT_FALSE(text.ok());
  EXPECT_NE(text.status().message.find("ONNX"), std::string::npos) << text.status().message;
  // A truncated model: the real bytes cut in half.
  const std::string_view bytes = learnedModelBytes();
  const auto truncated = LearnedForecaster::create(std::string(bytes.substr(0, bytes.size() / 2)));
  EXPECT_FALSE(truncated.ok());
  EXPECT_FALSE(truncated.status().message.empty());
}

TEST(LearnedForecaster, RegisteringAModelChecksItFirst) {
  // Bytes that are no model change nothing: "learned" still makes the built-in forecaster.
  const Status bad = registerLearnedModel("this is not an ONNX file");
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.message.find("ONNX"), std::string::npos) << bad.message;
  ASSERT_TRUE(learned());
  // A model that loads becomes the model of both names, with their parameters.
  ASSERT_TRUE(registerLearnedModel(std::string(learnedModelBytes())).ok());
  const auto with = learned();
  const auto alone = made(makeForecaster("learned-net"));
  const auto built_in = made(makeBuiltInLearnedForecaster());
  ASSERT_TRUE(with && alone && built_in);
  EXPECT_EQ(with->name(), "learned");
  EXPECT_EQ(alone->name(), "learned-net");
  const GridSpec g = GridSpec::coarse();
  const auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  ForecastResult a, b;
  ASSERT_TRUE(with->forecast(history, {}, Horizon{4, kDt}, g, a).ok());
  ASSERT_TRUE(built_in->forecast(history, {}, Horizon{4, kDt}, g, b).ok());
  for (size_t j = 0; j < a.frame.steps.size(); ++j)
    EXPECT_EQ(a.frame.steps[j].occupancy.voxels.size(), b.frame.steps[j].occupancy.voxels.size())
        << "step " << j;
}

TEST(LearnedForecaster, ForecastFrameIsValidWithUniqueVoxelsAndFlow) {
  auto fc = learned();
  ASSERT_TRUE(fc);
  const GridSpec g = GridSpec::coarse();
  const auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  ForecastResult r;
  const Status st = fc->forecast(history, {}, Horizon{4, kDt}, g, r);
  ASSERT_TRUE(st.ok()) << st.message;
  ASSERT_EQ(r.frame.steps.size(), 5u);
  ASSERT_EQ(r.T_world_ego_future.size(), 5u);
  EXPECT_EQ(r.frame.source_id, "learned");
  EXPECT_TRUE(r.frame.T_world_ego.isApprox(history.back().T_world_ego));
  const Validation v = validateFrame(r.frame, FrameLimits{});
  EXPECT_TRUE(v.ok()) << v.message;
  // j = 0 re-emits the present; static voxels stay at every step.
  EXPECT_EQ(r.frame.steps[0].occupancy.voxels.size(), history.back().occupancy.voxels.size());
  size_t present_static = 0;
  for (const auto& x : history.back().occupancy.voxels) present_static += isStaticClass(x.cls);
  for (const auto& s : r.frame.steps) {
    std::set<uint32_t> cells;
    size_t statics = 0;
    for (const auto& x : s.occupancy.voxels) {
      EXPECT_TRUE(cells.insert(x.index).second) << "voxel listed twice at step " << s.j;
      EXPECT_GE(x.probability, 0.0f);
      EXPECT_LE(x.probability, 1.0f);
      EXPECT_TRUE(x.flow.allFinite());
      statics += isStaticClass(x.cls);
    }
    EXPECT_EQ(statics, present_static) << "step " << s.j;
  }
}

TEST(LearnedForecaster, RequestsOutsideItsTrainingAreRefused) {
  auto fc = learned();
  ASSERT_TRUE(fc);
  const GridSpec g = GridSpec::coarse();
  const auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  ForecastResult r;
  Status st = fc->forecast(history, {}, Horizon{4, kDt}, GridSpec::fine(), r);
  EXPECT_NE(st.message.find("200x200x16"), std::string::npos) << st.message;
  st = fc->forecast(history, {}, Horizon{9, kDt}, g, r);
  EXPECT_NE(st.message.find("at most 8 steps"), std::string::npos) << st.message;
  // The planner's 6 steps (past the network's 4: TEST PastTheNetworksHorizonObjectsMoveOn).
  st = fc->forecast(history, {}, Horizon{6, kDt}, g, r);
  ASSERT_TRUE(st.ok()) << st.message;
  ASSERT_EQ(r.frame.steps.size(), 7u);
  st = fc->forecast(history, {}, Horizon{4, 0.25}, g, r);
  EXPECT_NE(st.message.find("dt = 0.5"), std::string::npos) << st.message;
  st = fc->forecast({}, {}, Horizon{4, kDt}, g, r);
  EXPECT_FALSE(st.ok());
  // Fewer steps and a single frame are fine.
  st = fc->forecast({history.back()}, {}, Horizon{2, kDt}, g, r);
  EXPECT_TRUE(st.ok()) << st.message;
  EXPECT_EQ(r.frame.steps.size(), 3u);
}

// Mean x, y of the movable voxels of a step (present ego frame) and how many there are.
std::pair<Eigen::Vector2d, size_t> movableCentre(const GridSpec& g, const ForecastStep& s) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  size_t n = 0;
  for (const auto& v : s.occupancy.voxels)
    if (isMovableClass(v.cls)) {
      sum += g.centerOfIndex(v.index).head<2>().cast<double>();
      ++n;
    }
  return {n ? Eigen::Vector2d(sum / double(n)) : sum, n};
}

TEST(LearnedForecaster, PastTheNetworksHorizonObjectsMoveOn) {
  // A car at 8 m/s along +x: steps 5 and 6 (the network predicts 4) move step 4's columns on by
  // the velocity of their mean flow, about 4 m per step, instead of repeating step 4.
  auto fc = learned();
  ASSERT_TRUE(fc);
  const GridSpec g = GridSpec::coarse();
  const auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  ForecastResult r;
  ASSERT_TRUE(fc->forecast(history, {}, Horizon{6, kDt}, g, r).ok());
  const auto [c3, n3] = movableCentre(g, r.frame.steps[3]);
  const auto [c4, n4] = movableCentre(g, r.frame.steps[4]);
  const auto [c5, n5] = movableCentre(g, r.frame.steps[5]);
  const auto [c6, n6] = movableCentre(g, r.frame.steps[6]);
  ASSERT_GT(n4, 10u);
  EXPECT_GT(n5, n4 / 2);
  EXPECT_GT(n6, n4 / 2);
  const double v = c4.x() - c3.x();  // the network's own last step
  EXPECT_GT(c5.x() - c4.x(), 2.0) << "network step 3 -> 4: " << v << " m";
  EXPECT_LT(c5.x() - c4.x(), 6.0);
  EXPECT_GT(c6.x() - c5.x(), 2.0);
  EXPECT_NEAR(c5.y(), c4.y(), 0.5);
}

TEST(LearnedForecaster, FlowLeadsToTheVoxelsOfThePreviousStep) {
  // Instances of a forecast are formed from its flow: a future voxel takes the id of the voxel
  // one step earlier at its position + flow (occ4d::metrics::predictInstances). With
  // link_radius, (nearly) every future movable voxel's flow lands on a movable voxel of the step
  // before. (The network's voxels: `learned-net`, without the kinematic fallback's own.)
  auto fc = made(makeForecaster("learned-net"));
  ASSERT_TRUE(fc);
  const GridSpec g = GridSpec::coarse();
  const auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  ForecastResult r;
  ASSERT_TRUE(fc->forecast(history, {}, Horizon{6, kDt}, g, r).ok());
  for (size_t j = 1; j < r.frame.steps.size(); ++j) {
    std::set<uint32_t> prev;
    for (const auto& v : r.frame.steps[j - 1].occupancy.voxels)
      if (isMovableClass(v.cls)) prev.insert(v.index);
    size_t n = 0, hit = 0;
    for (const auto& v : r.frame.steps[j].occupancy.voxels) {
      if (!isMovableClass(v.cls)) continue;
      ++n;
      const auto to = g.indexOf(g.centerOfIndex(v.index) + v.flow);
      hit += to && prev.count(*to);
    }
    ASSERT_GT(n, 10u) << "step " << j;
    // Step 1 points at the observed present, which sees the car's near side only (the network
    // completes it, and columns more than the radius from any observed one keep their flow).
    EXPECT_GT(double(hit) / double(n), j == 1 ? 0.75 : 0.95) << "step " << j << ": " << hit << " of " << n;
  }
}

// A second car the network may or may not pick up, far from straightCar.
test::Box farCar(double t) {
  test::Box b;
  b.centre_world = {-20.0 - 6.0 * t, -15.0};
  return b;
}

// Both cars forecast 6 steps by `learned-net`, by a forecaster that merges the kinematic
// forecaster's movers into the network's (`merged`) and by `kinematic`: what the merge tests
// compare, cell by cell.
struct MergeScene {
  GridSpec grid = GridSpec::coarse();
  ForecastResult net, merged, kin;
};

void forecastMergeScene(const std::unique_ptr<Forecaster>& merged, MergeScene& m) {
  const auto net = made(makeForecaster("learned-net"));
  const auto kin = made(makeForecaster("kinematic"));
  ASSERT_TRUE(net && merged && kin);
  EXPECT_EQ(net->name(), "learned-net");
  const auto history =
      test::makeHistory(m.grid, 3, kDt, egoMoving, {{straightCar, {}, true}, {farCar, {}, true}});
  ASSERT_TRUE(net->forecast(history, {}, Horizon{6, kDt}, m.grid, m.net).ok());
  ASSERT_TRUE(merged->forecast(history, {}, Horizon{6, kDt}, m.grid, m.merged).ok());
  ASSERT_TRUE(kin->forecast(history, {}, Horizon{6, kDt}, m.grid, m.kin).ok());
}

TEST(LearnedForecaster, KinematicFallbackAwayAddsMoversOnlyAwayFromTheNetworks) {
  // Without union_kinematic (and without persist_stationary): `learned-net` + the kinematic
  // forecaster's movable voxels more than fallback_radius columns from every movable column the
  // network emits at that step.
  LearnedParams away;
  away.union_kinematic = false;
  away.persist_stationary = false;
  MergeScene m;
  ASSERT_NO_FATAL_FAILURE(forecastMergeScene(made(makeBuiltInLearnedForecaster(away)), m));
  const GridSpec& g = m.grid;
  const ForecastResult &rn = m.net, &rb = m.merged, &rk = m.kin;
  const int r = LearnedParams{}.fallback_radius;
  for (size_t j = 1; j < rb.frame.steps.size(); ++j) {
    std::set<uint32_t> net_cells, kin_cells, net_cols;
    for (const auto& v : rn.frame.steps[j].occupancy.voxels) {
      net_cells.insert(v.index);
      if (isMovableClass(v.cls)) {
        const auto c = g.cellOfIndex(v.index);
        net_cols.insert(uint32_t(c.x() * L::kNy + c.y()));
      }
    }
    for (const auto& v : rk.frame.steps[j].occupancy.voxels)
      if (isMovableClass(v.cls)) kin_cells.insert(v.index);
    size_t added = 0;
    for (const auto& v : rb.frame.steps[j].occupancy.voxels) {
      if (net_cells.count(v.index)) continue;
      ++added;
      EXPECT_TRUE(isMovableClass(v.cls));
      EXPECT_TRUE(kin_cells.count(v.index))
          << "step " << j << ": an added voxel the kinematic forecaster has not";
      const auto c = g.cellOfIndex(v.index);
      for (int dx = -r; dx <= r; ++dx)
        for (int dy = -r; dy <= r; ++dy)
          EXPECT_FALSE(net_cols.count(uint32_t((c.x() + dx) * L::kNy + c.y() + dy))) << "step " << j;
    }
    EXPECT_EQ(rb.frame.steps[j].occupancy.voxels.size(), rn.frame.steps[j].occupancy.voxels.size() + added);
  }
}

TEST(LearnedForecaster, KinematicUnionHoldsEveryMoverOfBoth) {
  // `learned` (union_kinematic): at every future step each cell of `learned-net` is listed with
  // its class, each movable cell of the kinematic forecaster is listed too (unless the network
  // holds it static), a movable voxel both hold has at least either probability, and nothing
  // else is added.
  MergeScene m;
  ASSERT_NO_FATAL_FAILURE(forecastMergeScene(learned(), m));
  const ForecastResult &rn = m.net, &rb = m.merged, &rk = m.kin;
  size_t shared = 0, kin_only = 0;
  for (size_t j = 1; j < rb.frame.steps.size(); ++j) {
    std::map<uint32_t, VoxelReport> out;
    for (const auto& v : rb.frame.steps[j].occupancy.voxels) out[v.index] = v;
    std::map<uint32_t, const VoxelReport*> from_net, from_kin;
    for (const auto& v : rn.frame.steps[j].occupancy.voxels) from_net[v.index] = &v;
    for (const auto& v : rk.frame.steps[j].occupancy.voxels)
      if (isMovableClass(v.cls)) from_kin[v.index] = &v;
    for (const auto& [index, v] : from_net) {
      ASSERT_TRUE(out.count(index)) << "step " << j << ": a voxel of the network is missing";
      EXPECT_EQ(out[index].cls, v->cls);
      EXPECT_GE(out[index].probability, v->probability);
    }
    for (const auto& [index, v] : from_kin) {
      const auto n = from_net.find(index);
      if (n != from_net.end() && !isMovableClass(n->second->cls)) continue;  // static wins the cell
      ASSERT_TRUE(out.count(index)) << "step " << j << ": a kinematic mover is missing";
      EXPECT_GE(out[index].probability, v->probability) << "step " << j;
      (n != from_net.end() ? shared : kin_only) += 1;
    }
    for (const auto& [index, v] : out)
      EXPECT_TRUE(from_net.count(index) || from_kin.count(index)) << "step " << j << ": a voxel neither has";
  }
  // The scene exercises both cases: movers both forecasts hold, and movers only kinematic holds.
  EXPECT_GT(shared, 0u);
  EXPECT_GT(kin_only, 0u);
}

TEST(LearnedForecaster, PresentIsTheKinematicForecastersPresent) {
  // present_from_kinematic: `learned` starts from the same present as the kinematic forecaster
  // (which carries a tracked mover through a frame that missed it); `learned-net` repeats the
  // observation.
  // The far car is behind something now: hidden in the present frame, whose observed-cell mask
  // leaves its cells unobserved; the kinematic forecaster keeps it there at step 0.
  const GridSpec g = GridSpec::coarse();
  auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}, {farCar, {2}, true}});
  ObservedFrame& present = history.back();
  present.occupancy.observed_mask.assign(size_t((g.numVoxels() + 7) / 8), 0xff);
  const Eigen::Vector3d far_now = present.T_world_ego.inverse() * farCar(0.0).centre3();
  for (int64_t i = 0; i < g.numVoxels(); ++i)
    if ((g.centerOfIndex(uint32_t(i)).head<2>().cast<double>() - far_now.head<2>()).norm() < 4.0)
      present.occupancy.observed_mask[size_t(i >> 3)] &= uint8_t(~(1u << (i & 7)));
  const auto net = made(makeForecaster("learned-net"));
  const auto both = learned();
  const auto kin = made(makeForecaster("kinematic"));
  ASSERT_TRUE(net && both && kin);
  auto cells = [](const OccupancyGrid& o) {
    std::map<uint32_t, uint8_t> m;
    for (const auto& v : o.voxels) m[v.index] = v.cls;
    return m;
  };
  ForecastResult rn, rb, rk;
  ASSERT_TRUE(net->forecast(history, {}, Horizon{4, kDt}, g, rn).ok());
  ASSERT_TRUE(both->forecast(history, {}, Horizon{4, kDt}, g, rb).ok());
  ASSERT_TRUE(kin->forecast(history, {}, Horizon{4, kDt}, g, rk).ok());
  EXPECT_EQ(cells(rb.frame.steps[0].occupancy), cells(rk.frame.steps[0].occupancy));
  EXPECT_EQ(cells(rn.frame.steps[0].occupancy), cells(present.occupancy));
  // ...and the two presents differ by the car carried through the frame that missed it.
  EXPECT_GT(cells(rb.frame.steps[0].occupancy).size(), cells(present.occupancy).size());
}

TEST(LearnedForecaster, PredictedColumnsTakeTheLayersOfTheObservedObject) {
  // A parked object whose body is raised off the ground (layers 10-13, like the arm of a
  // construction vehicle; the simulator's objects all start at layer 6-7, and the network's
  // top / bottom outputs say so). With object_heights (the default) every predicted movable
  // column near it spans the layers observed over that object, not the network's guess.
  const GridSpec g = GridSpec::coarse();
  auto raised = [](double) {
    test::Box b;
    b.cls = 5;  // construction vehicle
    b.centre_world = {10.0, 6.0};
    b.size = {5.0, 2.4, 1.9};
    b.z_min = 0.05;
    return b;
  };
  const auto history =
      test::makeHistory(g, 3, kDt, [](double) { return test::planarPose(0, 0, 0); }, {{raised, {}, true}});
  int lo = L::kNz, hi = -1;
  for (const auto& v : history.back().occupancy.voxels)
    if (isMovableClass(v.cls))
      lo = std::min(lo, g.cellOfIndex(v.index).z()), hi = std::max(hi, g.cellOfIndex(v.index).z());
  ASSERT_EQ(lo, 10);
  ASSERT_EQ(hi, 13);
  LearnedParams net_heights;
  net_heights.fallback_radius = 0;
  net_heights.object_heights = false;
  LearnedParams obj_heights;
  obj_heights.fallback_radius = 0;
  const auto with_net = made(makeBuiltInLearnedForecaster(net_heights));
  const auto with_obj = made(makeBuiltInLearnedForecaster(obj_heights));
  ASSERT_TRUE(with_net && with_obj);
  ForecastResult rn, ro;
  ASSERT_TRUE(with_net->forecast(history, {}, Horizon{4, kDt}, g, rn).ok());
  ASSERT_TRUE(with_obj->forecast(history, {}, Horizon{4, kDt}, g, ro).ok());
  int net_lowest = L::kNz;
  for (size_t j = 1; j <= 4; ++j) {
    std::map<int, std::set<int>> layers;  // column -> layers
    for (const auto& v : ro.frame.steps[j].occupancy.voxels)
      if (isMovableClass(v.cls)) {
        const auto c = g.cellOfIndex(v.index);
        layers[c.x() * L::kNy + c.y()].insert(c.z());
      }
    ASSERT_GT(layers.size(), 5u) << "step " << j;
    for (const auto& [col, zs] : layers) {
      EXPECT_EQ(*zs.begin(), lo) << "step " << j << " column " << col;
      EXPECT_EQ(*zs.rbegin(), hi) << "step " << j << " column " << col;
      EXPECT_EQ(zs.size(), size_t(hi - lo + 1)) << "step " << j << " column " << col;
    }
    for (const auto& v : rn.frame.steps[j].occupancy.voxels)
      if (isMovableClass(v.cls)) net_lowest = std::min(net_lowest, g.cellOfIndex(v.index).z());
  }
  // The network's own layers reach below the raised body (what the option is for).
  EXPECT_LT(net_lowest, lo);
}

TEST(LearnedForecaster, ProbabilitiesUndoThePositiveWeightOfTraining) {
  // The training's cross-entropy weighs movable columns by 10, which moves its optimum to the
  // calibrated logit + ln 10; the voxels carry sigmoid(logit - logit_offset). The same network
  // with logit_offset 0 gives the raw probability: each voxel both list has p' = p / (p + 10 (1 - p)),
  // and the corrected forecast lists no column the raw one does not.
  const GridSpec g = GridSpec::coarse();
  const auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  LearnedParams raw, cal;
  raw.fallback_radius = cal.fallback_radius = 0;
  raw.logit_offset = 0.0f;
  EXPECT_NEAR(cal.logit_offset, std::log(10.0f), 1e-5f);
  const auto fr = made(makeBuiltInLearnedForecaster(raw));
  const auto fcal = made(makeBuiltInLearnedForecaster(cal));
  ASSERT_TRUE(fr && fcal);
  ForecastResult rr, rc;
  ASSERT_TRUE(fr->forecast(history, {}, Horizon{4, kDt}, g, rr).ok());
  ASSERT_TRUE(fcal->forecast(history, {}, Horizon{4, kDt}, g, rc).ok());
  for (size_t j = 1; j <= 4; ++j) {
    std::map<int, float> raw_p;  // column -> probability
    for (const auto& v : rr.frame.steps[j].occupancy.voxels)
      if (isMovableClass(v.cls))
        raw_p[g.cellOfIndex(v.index).x() * L::kNy + g.cellOfIndex(v.index).y()] = v.probability;
    size_t n = 0;
    for (const auto& v : rc.frame.steps[j].occupancy.voxels) {
      if (!isMovableClass(v.cls)) continue;
      const auto it = raw_p.find(g.cellOfIndex(v.index).x() * L::kNy + g.cellOfIndex(v.index).y());
      ASSERT_NE(it, raw_p.end()) << "step " << j;
      const float p = it->second;
      EXPECT_NEAR(v.probability, p / (p + 10.0f * (1.0f - p)), 1e-4f) << "step " << j;
      ++n;
    }
    EXPECT_GT(n, 0u) << "step " << j;
    EXPECT_LE(n, rr.frame.steps[j].occupancy.voxels.size());
  }
}

TEST(LearnedForecaster, ParkedObjectsPersist) {
  // persist_stationary: what the kinematic forecaster keeps in place (a parked car) stays, at
  // every step, with at least its probability, in `learned`; `learned-net` is the network alone.
  const GridSpec g = GridSpec::coarse();
  auto parked = [](double) {
    test::Box b;
    b.centre_world = {12.0, -6.0};
    return b;
  };
  const auto history =
      test::makeHistory(g, 3, kDt, [](double) { return test::planarPose(0, 0, 0); }, {{parked, {}, true}});
  std::set<uint32_t> present;
  for (const auto& v : history.back().occupancy.voxels)
    if (isMovableClass(v.cls)) present.insert(v.index);
  ASSERT_GT(present.size(), 20u);
  auto fc = learned();
  ASSERT_TRUE(fc);
  ForecastResult r;
  ASSERT_TRUE(fc->forecast(history, {}, Horizon{6, kDt}, g, r).ok());
  for (size_t j = 1; j < r.frame.steps.size(); ++j) {
    size_t kept = 0;
    for (const auto& v : r.frame.steps[j].occupancy.voxels)
      if (isMovableClass(v.cls) && present.count(v.index) && v.probability >= 0.5f) ++kept;
    EXPECT_EQ(kept, present.size()) << "step " << j;
  }
}

TEST(LearnedForecaster, HistoryIsAlignedToThePresentThroughPoses) {
  // The same world seen from a moving ego (each frame in its own ego frame) and re-expressed in
  // the present ego frame: the movable columns of the encoded past frames agree.
  const GridSpec g = GridSpec::coarse();
  const auto moving = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  const auto fixed =
      test::makeHistory(g, 3, kDt, [](double) { return egoMoving(0.0); }, {{straightCar, {}, true}});
  std::vector<float> a, b;
  encodeLearnedInput(moving, {}, a);
  encodeLearnedInput(fixed, {}, b);
  const size_t cols = size_t(L::kNx) * L::kNy;
  for (int k = 0; k < L::kFrames; ++k) {
    const float* pa = a.data() + size_t(k) * L::kPerFrame * cols;
    const float* pb = b.data() + size_t(k) * L::kPerFrame * cols;
    size_t inter = 0, uni = 0;
    double flow_err = 0.0;
    for (size_t c = 0; c < cols; ++c) {
      inter += pa[c] > 0.5f && pb[c] > 0.5f;
      uni += pa[c] > 0.5f || pb[c] > 0.5f;
      if (pa[c] > 0.5f && pb[c] > 0.5f)
        flow_err = std::max(flow_err, double(std::abs(pa[3 * cols + c] - pb[3 * cols + c])));
    }
    ASSERT_GT(uni, 20u);
    EXPECT_GT(double(inter) / double(uni), 0.7) << "frame " << k;
    EXPECT_LT(flow_err * L::kFlowScale, 0.6) << "frame " << k;  // metres; one voxel of rasterisation
  }
}

TEST(LearnedForecaster, ConcurrentForecastsAgree) {
  auto fc = learned();
  ASSERT_TRUE(fc);
  const GridSpec g = GridSpec::coarse();
  const auto history = test::makeHistory(g, 3, kDt, egoMoving, {{straightCar, {}, true}});
  ForecastResult r1, r2, r3;
  ASSERT_TRUE(fc->forecast(history, {}, Horizon{4, kDt}, g, r1).ok());
  std::thread t([&] { EXPECT_TRUE(fc->forecast(history, {}, Horizon{4, kDt}, g, r2).ok()); });
  EXPECT_TRUE(fc->forecast(history, {}, Horizon{4, kDt}, g, r3).ok());
  t.join();
  for (size_t j = 0; j < r1.frame.steps.size(); ++j) {
    EXPECT_EQ(r1.frame.steps[j].occupancy.voxels.size(), r2.frame.steps[j].occupancy.voxels.size());
    EXPECT_EQ(r1.frame.steps[j].occupancy.voxels.size(), r3.frame.steps[j].occupancy.voxels.size());
  }
}

}  // namespace
}  // namespace occ4d::forecast
