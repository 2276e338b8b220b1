#include <gtest/gtest.h>

#include <limits>

#include "occ4d/model/validation.hpp"

using namespace occ4d;

namespace {
ForecastFrame goodFrame() {
  ForecastFrame f;
  f.source_id = "test";
  f.grid = GridSpec::coarse();
  for (uint32_t j = 0; j < 3; ++j) {
    ForecastStep s;
    s.j = j;
    s.occupancy.voxels.push_back({100u + j, 4, 0.9f, Eigen::Vector3f(0.1f, 0, 0)});
    f.steps.push_back(s);
  }
  return f;
}
}  // namespace

TEST(Validation, AcceptsAGoodFrame) { EXPECT_TRUE(validateFrame(goodFrame(), {}).ok()); }

struct BadCase {
  const char* name;
  void (*mutate)(ForecastFrame&);
  RejectReason reason;
};

class BadFrame : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadFrame, IsRejectedWithItsReasonAndAMessage) {
  ForecastFrame f = goodFrame();
  GetParam().mutate(f);
  const Validation v = validateFrame(f, FrameLimits{4, 1000, 2000});
  EXPECT_EQ(v.reason, GetParam().reason) << v.message;
  EXPECT_FALSE(v.message.empty());
}

const float kNaN = std::numeric_limits<float>::quiet_NaN();

INSTANTIATE_TEST_SUITE_P(
    EachClass, BadFrame,
    ::testing::Values(
        BadCase{"index", [](ForecastFrame& f) { f.steps[1].occupancy.voxels[0].index = 200 * 200 * 16; },
                RejectReason::kIndexOutOfGrid},
        BadCase{"nan_prob", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].probability = kNaN; },
                RejectReason::kNonFinite},
        BadCase{"inf_flow", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].flow.y() = INFINITY; },
                RejectReason::kNonFinite},
        BadCase{"nan_pose", [](ForecastFrame& f) { f.T_world_ego.translation().x() = double(kNaN); },
                RejectReason::kNonFinite},
        BadCase{"prob_range", [](ForecastFrame& f) { f.steps[2].occupancy.voxels[0].probability = 1.5f; },
                RejectReason::kProbabilityRange},
        BadCase{"free_prob", [](ForecastFrame& f) { f.steps[2].occupancy.free_probability = -0.1f; },
                RejectReason::kProbabilityRange},
        BadCase{"class", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].cls = 17; },
                RejectReason::kUnknownClass},
        BadCase{"class_free", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].cls = 0; },
                RejectReason::kUnknownClass},
        BadCase{"step_order", [](ForecastFrame& f) { f.steps[1].j = 2; }, RejectReason::kSizeMismatch},
        BadCase{"no_steps", [](ForecastFrame& f) { f.steps.clear(); }, RejectReason::kSizeMismatch},
        BadCase{"too_many_steps", [](ForecastFrame& f) { f.steps.resize(5); }, RejectReason::kOversized},
        BadCase{"too_many_voxels",
                [](ForecastFrame& f) { f.steps[0].occupancy.voxels.resize(1001, f.steps[0].occupancy.voxels[0]); },
                RejectReason::kOversized},
        BadCase{"grid", [](ForecastFrame& f) { f.grid.dims.z() = 0; }, RejectReason::kBadGrid},
        BadCase{"dt", [](ForecastFrame& f) { f.dt = 0; }, RejectReason::kBadTimeStep},
        BadCase{"pose", [](ForecastFrame& f) { f.T_world_ego.linear() *= 2.0; }, RejectReason::kBadPose}),
    [](const auto& info) { return std::string(info.param.name); });
