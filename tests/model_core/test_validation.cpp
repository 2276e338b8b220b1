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
        BadCase{"flow_1e30", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].flow.x() = 1e30f; },
                RejectReason::kFlowOutOfRange},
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
                [](ForecastFrame& f) {
                  f.steps[0].occupancy.voxels.resize(1001, f.steps[0].occupancy.voxels[0]);
                },
                RejectReason::kOversized},
        BadCase{"grid", [](ForecastFrame& f) { f.grid.dims.z() = 0; }, RejectReason::kBadGrid},
        BadCase{"dt", [](ForecastFrame& f) { f.dt = 0; }, RejectReason::kBadTimeStep},
        BadCase{"pose", [](ForecastFrame& f) { f.T_world_ego.linear() *= 2.0; }, RejectReason::kBadPose},
        // Issue 15: 2^30 x 2^30 x 16 overflowed int64 to 0 cells and passed; the resampler then
        // allocated 2^60 bytes.
        BadCase{"grid_cells_overflow",
                [](ForecastFrame& f) {
                  f.grid.dims = {1 << 30, 1 << 30, 16};
                  for (auto& s : f.steps) s.occupancy.voxels.clear();
                },
                RejectReason::kBadGrid},
        // 65535 x 65535 x 1 is a valid uint32 index space, but the resampler allocates per column.
        BadCase{"grid_columns",
                [](ForecastFrame& f) {
                  f.grid.dims = {65535, 65535, 1};
                },
                RejectReason::kBadGrid},
        BadCase{"grid_dim",
                [](ForecastFrame& f) {
                  f.grid.dims = {1, 1, 100000};
                },
                RejectReason::kBadGrid},
        BadCase{"tiny_voxel", [](ForecastFrame& f) { f.grid.voxel_size.x() = 1e-30f; },
                RejectReason::kBadGrid},
        BadCase{"far_origin", [](ForecastFrame& f) { f.grid.origin.z() = 1e30f; }, RejectReason::kBadGrid},
        BadCase{"duplicate_voxel",
                [](ForecastFrame& f) {
                  for (int k = 0; k < 49; ++k)
                    f.steps[1].occupancy.voxels.push_back(f.steps[1].occupancy.voxels[0]);
                },
                RejectReason::kDuplicateVoxel},
        BadCase{"stamp_1e18", [](ForecastFrame& f) { f.stamp = 1e18; }, RejectReason::kStampOutOfRange},
        BadCase{"stamp_1e30", [](ForecastFrame& f) { f.stamp = -1e30; }, RejectReason::kStampOutOfRange},
        BadCase{"horizon_past_range",
                [](ForecastFrame& f) {
                  f.stamp = 1e10 - 1;
                  f.dt = 9;
                },
                RejectReason::kStampOutOfRange},
        BadCase{"dt_huge", [](ForecastFrame& f) { f.dt = 1e9; }, RejectReason::kBadTimeStep},
        BadCase{"translation_1e30", [](ForecastFrame& f) { f.T_world_ego.translation().x() = 1e30; },
                RejectReason::kBadPose},
        BadCase{"source_id_10MB", [](ForecastFrame& f) { f.source_id.assign(10'000'000, 'a'); },
                RejectReason::kBadSourceId}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(Validation, GridCellCountSaturatesInsteadOfWrapping) {
  GridSpec g;
  g.dims = {1 << 30, 1 << 30, 16};
  EXPECT_EQ(g.numVoxels(), INT64_MAX);
  std::string why;
  why = g.isValid().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("uint32"), std::string::npos) << why;
}

TEST(Validation, VoxelSizeIsBoundedByTheMapResolution) {
  // Issue 15: one 100 m voxel in a 1 x 1 x 1 grid became 1.25e8 map voxel reports.
  ForecastFrame f = goodFrame();
  f.grid.dims = {1, 1, 1};
  f.grid.voxel_size = {100, 100, 100};
  for (auto& s : f.steps) s.occupancy.voxels = {{0, 4, 0.9f, Eigen::Vector3f::Zero()}};
  FrameLimits limits;
  EXPECT_TRUE(validateFrame(f, limits).ok()) << "without a map resolution the voxel size is not bounded";
  limits.map_resolution = 0.2;
  const Validation v = validateFrame(f, limits);
  EXPECT_EQ(v.reason, RejectReason::kBadGrid) << v.message;
  EXPECT_NE(v.message.find("map voxels"), std::string::npos) << v.message;
  f.grid.voxel_size = {0.8f, 0.8f, 0.8f};  // 4 map voxels: the largest accepted
  EXPECT_TRUE(validateFrame(f, limits).ok()) << validateFrame(f, limits).message;
}

TEST(Validation, MapReportsPerFrameAreBoundedBeforeResampling) {
  ForecastFrame f = goodFrame();  // coarse 0.512 x 0.512 x 0.5 grid: 3 x 3 x 3 map voxels at 0.2 m
  FrameLimits limits;
  limits.map_resolution = 0.2;
  limits.max_map_reports = 3 * 27;
  EXPECT_TRUE(validateFrame(f, limits).ok());
  limits.max_map_reports = 3 * 27 - 1;
  const Validation v = validateFrame(f, limits);
  EXPECT_EQ(v.reason, RejectReason::kOversized) << v.message;
  // The native fine grid costs one map report per voxel: a default-sized frame fits the default.
  FrameLimits defaults;
  defaults.map_resolution = 0.2;
  f.grid = GridSpec::fine();
  f.steps.resize(1);
  for (uint32_t j = 0; j < 1; ++j) {
    f.steps[j].j = j;
    f.steps[j].occupancy.voxels.clear();
    for (uint32_t i = 0; i < uint32_t(defaults.max_voxels_per_step); i += 1)
      f.steps[j].occupancy.voxels.push_back({i, 4, 0.9f, Eigen::Vector3f::Zero()});
  }
  EXPECT_TRUE(validateFrame(f, defaults).ok()) << validateFrame(f, defaults).message;
}

TEST(Validation, FlowIsBoundedPerComponentAndTheMessageQuotesIt) {
  ForecastFrame f = goodFrame();
  FrameLimits limits;
  f.steps[0].occupancy.voxels[0].flow = Eigen::Vector3f(100.0f, -100.0f, 0.0f);  // 200 m/s: legal
  EXPECT_TRUE(validateFrame(f, limits).ok());
  f.steps[0].occupancy.voxels[0].flow.y() = -100.5f;
  const Validation v = validateFrame(f, limits);
  EXPECT_EQ(v.reason, RejectReason::kFlowOutOfRange);
  EXPECT_NE(v.message.find("-100.5"), std::string::npos) << v.message;
  EXPECT_EQ(reasonName(v.reason), "flow_out_of_range");
}

TEST(Validation, NonUnitRotationIsNamedAsAQuaternionNorm) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() *= 4.0;  // what a quaternion (2, 0, 0, 0) converts to
  const Validation v = validatePose(T);
  EXPECT_EQ(v.reason, RejectReason::kBadPose);
  EXPECT_NE(v.message.find("norm 2"), std::string::npos) << v.message;
}

TEST(Validation, DuplicatesAreCheckedPerStepOnly) {
  ForecastFrame f = goodFrame();
  for (auto& s : f.steps)
    s.occupancy.voxels = {{7, 4, 0.9f, Eigen::Vector3f::Zero()}, {8, 4, 0.9f, Eigen::Vector3f::Zero()}};
  EXPECT_TRUE(validateFrame(f, {}).ok()) << "the same cell in two steps is two times, not a duplicate";
  f.steps[2].occupancy.voxels.push_back({7, 4, 0.5f, Eigen::Vector3f::Zero()});
  const Validation v = validateFrame(f, {});
  EXPECT_EQ(v.reason, RejectReason::kDuplicateVoxel);
  EXPECT_NE(v.message.find("step 2 voxel 2"), std::string::npos) << v.message;
}

TEST(Validation, ObservationsGetTheSameGridBounds) {
  // Issue 15: an observation with a 65535^2 grid made the forecaster allocate per cell.
  ObservedFrame o;
  o.grid.dims = {65535, 65535, 1};
  o.occupancy.voxels = {{0, 4, 0.9f, Eigen::Vector3f::Zero()}};
  EXPECT_EQ(validateObserved(o, {}).reason, RejectReason::kBadGrid);
  o.grid = GridSpec::coarse();
  o.stamp = 1e30;
  EXPECT_EQ(validateObserved(o, {}).reason, RejectReason::kStampOutOfRange);
  o.stamp = 1;
  o.occupancy.voxels.push_back(o.occupancy.voxels[0]);
  EXPECT_EQ(validateObserved(o, {}).reason, RejectReason::kDuplicateVoxel);
  o.occupancy.voxels.pop_back();
  EXPECT_TRUE(validateObserved(o, {}).ok());
}

TEST(Validation, PrintableIdBoundsAndEscapes) {
  EXPECT_EQ(printableId("lidar-1"), "lidar-1");
  // A newline or an escape sequence in an id must not forge log lines or drive the terminal.
  EXPECT_EQ(printableId("a\nb\x1b[2J\\"), "a\\x0ab\\x1b[2J\\x5c");
  // A 10 MB id on purpose: what a hostile sender may write.
  const std::string huge(10'000'000, 'x');  // NOLINT(bugprone-string-constructor)
  const std::string p = printableId(huge);
  EXPECT_LT(p.size(), 100u);
  EXPECT_NE(p.find("10000000 bytes"), std::string::npos) << p;
}

// One escaper, two styles: a source id in a log line (the default) and a failover id shown
// between '...' in a message (server/config's printableFailoverId); both outputs pinned here.
TEST(Validation, PrintableIdStyles) {
  const std::string hostile = "a\nb\x1b[31m'\\";
  EXPECT_EQ(printableId(hostile), "a\\x0ab\\x1b[31m'\\x5c");
  const PrintableIdStyle quoted{64, '\'', false};
  EXPECT_EQ(printableId(hostile, quoted), "a\\x0ab\\x1b[31m\\x27\\x5c");
  EXPECT_EQ(printableId("lidar-1", quoted), "lidar-1");
  // The cut: with the whole size by default, a bare "..." in the quoted style; none at the limit.
  const std::string long_id(100, 'x');
  EXPECT_EQ(printableId(long_id), std::string(64, 'x') + "...(100 bytes)");
  EXPECT_EQ(printableId(long_id, quoted), std::string(64, 'x') + "...");
  EXPECT_EQ(printableId(std::string(64, 'x'), quoted), std::string(64, 'x'));
  EXPECT_EQ(printableId(std::string(64, 'x')), std::string(64, 'x'));
  // Another quote character is escaped only when it is the one asked for.
  EXPECT_EQ(printableId("say \"hi\"", PrintableIdStyle{64, '"', true}), "say \\x22hi\\x22");
  EXPECT_EQ(printableId("say \"hi\""), "say \"hi\"");
}

TEST(Validation, EveryReasonHasAName) {
  for (size_t r = 1; r < size_t(RejectReason::kCount); ++r)
    EXPECT_NE(reasonName(RejectReason(r)), "invalid") << r;
}

// Issue 28: a message quotes the class the producer sent, not what it became on the wire.
TEST(Validation, ClassMessagesQuoteTheValueSent) {
  EXPECT_EQ(classLabelProblem(4), "");
  EXPECT_EQ(classLabelProblem(16), "");
  EXPECT_NE(classLabelProblem(0).find("class 0 (free)"), std::string::npos);
  EXPECT_NE(classLabelProblem(17).find("class 17 is not"), std::string::npos);
  EXPECT_NE(classLabelProblem(260).find("class 260 is not"), std::string::npos) << classLabelProblem(260);
  const std::string neg = classLabelProblem(-1);
  EXPECT_NE(neg.find("class -1 is not"), std::string::npos) << neg;
  EXPECT_EQ(neg.find("free"), std::string::npos) << neg;
  EXPECT_NE(classLabelProblem(int64_t(1) << 40).find("class 1099511627776"), std::string::npos);
  // The frame check says the same for a voxel's class.
  ForecastFrame f = goodFrame();
  f.steps[1].occupancy.voxels[0].cls = 17;
  const Validation v = validateFrame(f, {});
  EXPECT_EQ(v.reason, RejectReason::kUnknownClass);
  EXPECT_NE(v.message.find("step 1 voxel 0 (index 101): class 17 is not"), std::string::npos) << v.message;
}

// What a publisher checks: every content rule, none of the sizes the server's config decides.
TEST(Validation, ProducerLimitsLeaveConfiguredSizesToTheServer) {
  ForecastFrame f = goodFrame();
  while (f.steps.size() < 20) {
    ForecastStep s;
    s.j = uint32_t(f.steps.size());
    f.steps.push_back(s);
  }
  EXPECT_EQ(validateFrame(f, FrameLimits{}).reason, RejectReason::kOversized);  // the server's default
  EXPECT_TRUE(validateFrame(f, FrameLimits::forProducers()).ok());
  f.steps[3].occupancy.voxels.push_back({7, 4, 1.5f, Eigen::Vector3f::Zero()});
  EXPECT_EQ(validateFrame(f, FrameLimits::forProducers()).reason, RejectReason::kProbabilityRange);
  // A voxel of 20 map voxels is the server's to refuse (it knows its resolution).
  ForecastFrame coarse = goodFrame();
  coarse.grid.voxel_size = Eigen::Vector3f(4.0f, 4.0f, 4.0f);
  FrameLimits server;
  server.map_resolution = 0.2;
  EXPECT_EQ(validateFrame(coarse, server).reason, RejectReason::kBadGrid);
  EXPECT_TRUE(validateFrame(coarse, FrameLimits::forProducers()).ok());
}
