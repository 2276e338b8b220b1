// ReplyStatus: the one set of reply statuses, its text, and what an unknown wire value means;
// Status, the result that says ok or why not.

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "occ4d/model/planning_defaults.hpp"
#include "occ4d/model/reply_status.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d {
namespace {

TEST(ReplyStatus, EveryStatusHasItsTextAndWireValue) {
  const std::pair<ReplyStatus, const char*> all[] = {{ReplyStatus::kOk, "ok"},
                                                     {ReplyStatus::kBadRequest, "bad request"},
                                                     {ReplyStatus::kServerError, "server error"},
                                                     {ReplyStatus::kNotReady, "not ready"},
                                                     {ReplyStatus::kCancelled, "cancelled"}};
  int32_t wire = 0;
  for (const auto& [status, text] : all) {
    EXPECT_EQ(replyStatusName(status), text);
    EXPECT_EQ(int32_t(status), wire) << text << ": the IDL's ReplyStatus order";
    EXPECT_EQ(replyStatusFromWire(wire), status);
    ++wire;
  }
  // A value no server sends (a newer or a hostile peer) is a server error, never ok.
  EXPECT_EQ(replyStatusFromWire(5), ReplyStatus::kServerError);
  EXPECT_EQ(replyStatusFromWire(-1), ReplyStatus::kServerError);
}

TEST(PlanningDefaults, TheNuScenesEgoAndTheReferenceWeights) {
  EXPECT_DOUBLE_EQ(kEgoLength, 4.084);
  EXPECT_DOUBLE_EQ(kEgoWidth, 1.85);
  EXPECT_DOUBLE_EQ(ReferenceCostWeights::volume, 100.0);
}

}  // namespace
}  // namespace occ4d

TEST(Status, OkOnlyWithoutAMessageAndAnEmptyReasonStillFails) {
  EXPECT_TRUE(occ4d::Status().ok());
  EXPECT_TRUE(occ4d::Status::success().ok());
  const occ4d::Status failed = occ4d::Status::error("layer 2 has no cells");
  EXPECT_FALSE(failed.ok());
  EXPECT_EQ(failed.message, "layer 2 has no cells");
  // A caller that builds its reason and ends up with none must not report success.
  EXPECT_FALSE(occ4d::Status::error("").ok());
}

TEST(StatusOr, HoldsAValueOrTheFailedStatus) {
  const occ4d::StatusOr<std::string> good = std::string("cloud");
  ASSERT_TRUE(good.ok());
  EXPECT_TRUE(good.status().ok());
  EXPECT_EQ(good.value(), "cloud");
  EXPECT_EQ(*good, "cloud");
  EXPECT_EQ(good->size(), 5u);

  const occ4d::StatusOr<std::string> bad = occ4d::Status::error("no such file");
  EXPECT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message, "no such file");

  // The value moves out of a temporary.
  occ4d::StatusOr<std::vector<int>> v = std::vector<int>{1, 2, 3};
  const std::vector<int> taken = *std::move(v);
  EXPECT_EQ(taken.size(), 3u);
}

TEST(StatusOr, AFailedOneThrowsInsteadOfReadingAValueItDoesNotHave) {
  occ4d::StatusOr<int> bad = occ4d::Status::error("layer 2 has no cells");
  EXPECT_THROW((void)bad.value(), std::logic_error);
  EXPECT_THROW((void)*bad, std::logic_error);
  try {
    (void)bad.value();
  } catch (const std::logic_error& e) {
    EXPECT_EQ(std::string(e.what()), "StatusOr::value() on a failed result: layer 2 has no cells");
  }
}

TEST(StatusOr, BuiltFromAnOkStatusIsAnErrorNotAnEmptySuccess) {
  const occ4d::StatusOr<int> wrong = occ4d::Status::success();
  EXPECT_FALSE(wrong.ok());
  EXPECT_EQ(wrong.status().message, "StatusOr built from an ok Status without a value");
  EXPECT_THROW((void)wrong.value(), std::logic_error);
}
