// DDS sample -> model frame conversion of what a hostile peer can put in the IDL's fields:
// the model must see the fault (so validation names it), never a silently repaired frame.

#include <gtest/gtest.h>

#include "occ4d/model/validation.hpp"
#include "occ4d/transport/convert.hpp"
#include "raw_frames.hpp"

using namespace occ4d;

namespace {
hostile::RawForecast oneVoxelFrame() {
  hostile::RawForecast r;
  for (uint32_t j = 0; j < 3; ++j) r.steps.push_back({j, 0.1f, {{100 + j, 4, 0.9f, 0, 0, 0}}});
  return r;
}
Validation convertAndValidate(hostile::RawForecast& r) {
  FrameLimits limits;
  limits.map_resolution = 0.2;
  return validateFrame(transport::toModel(*r.sample()), limits);
}
}  // namespace

TEST(FrameConversion, AGoodRawFramePasses) {
  auto r = oneVoxelFrame();
  EXPECT_TRUE(convertAndValidate(r).ok()) << convertAndValidate(r).message;
}

TEST(FrameConversion, NonUnitQuaternionsAreRefusedNotNormalised) {
  // Issue 15: (2, 0, 0, 0) was normalised to the identity, so bad_pose never fired.
  for (const occ4d_msgs_Pose q :
       {occ4d_msgs_Pose{0, 0, 0, 2, 0, 0, 0}, occ4d_msgs_Pose{0, 0, 0, 1, 1, 0, 0},
        occ4d_msgs_Pose{0, 0, 0, 0.5, 0, 0, 0}, occ4d_msgs_Pose{0, 0, 0, 0, 0, 0, 1.01}}) {
    auto r = oneVoxelFrame();
    r.pose = q;
    const Validation v = convertAndValidate(r);
    EXPECT_EQ(v.reason, RejectReason::kBadPose) << q.qw << " " << q.qx << ": " << v.message;
    EXPECT_NE(v.message.find("quaternion has norm"), std::string::npos) << v.message;
  }
  // A float-normalised quaternion is a rotation.
  auto r = oneVoxelFrame();
  const float s = 1.0f / std::sqrt(2.0f);
  r.pose = {0, 0, 0, double(s), 0, 0, double(s)};
  EXPECT_TRUE(convertAndValidate(r).ok()) << convertAndValidate(r).message;
}

TEST(FrameConversion, ZeroOrNonFiniteQuaternionIsNonFinite) {
  for (const occ4d_msgs_Pose q :
       {occ4d_msgs_Pose{0, 0, 0, 0, 0, 0, 0}, occ4d_msgs_Pose{0, 0, 0, NAN, 0, 0, 0},
        occ4d_msgs_Pose{0, 0, 0, INFINITY, 0, 0, 0}}) {
    auto r = oneVoxelFrame();
    r.pose = q;
    EXPECT_EQ(convertAndValidate(r).reason, RejectReason::kNonFinite);
  }
}

TEST(FrameConversion, HugeTranslationIsOutsideTheMap) {
  auto r = oneVoxelFrame();
  r.pose.x = 1e30;
  FrameLimits limits;
  limits.map_resolution = 0.2;
  limits.max_abs_position = 32767 * 0.2;
  EXPECT_EQ(validateFrame(transport::toModel(*r.sample()), limits).reason, RejectReason::kBadPose);
}

TEST(FrameConversion, HugeDimsStayHugeAndAreRefused) {
  for (const auto& dims : std::vector<std::array<uint32_t, 3>>{
           {1u << 30, 1u << 30, 16}, {65535, 65535, 1}, {0xFFFFFFFFu, 0xFFFFFFFFu, 0xFFFFFFFFu}, {0, 1, 1}}) {
    auto r = oneVoxelFrame();
    r.grid.nx = dims[0];
    r.grid.ny = dims[1];
    r.grid.nz = dims[2];
    for (auto& s : r.steps) s.voxels.clear();
    EXPECT_EQ(convertAndValidate(r).reason, RejectReason::kBadGrid)
        << dims[0] << "x" << dims[1] << "x" << dims[2];
  }
}
