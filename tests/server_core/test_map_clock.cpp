// MapClock: which source's clock is the map's present, and the stamp checks every frame passes
// (docs/PROTOCOL.md "Time rule"). The server's clock is passed in, so handover and jump times are
// exact here; tests/robustness/test_time_sources.cpp runs the same rule in a server process.

#include <gtest/gtest.h>

#include "occ4d/server/map_clock.hpp"

using namespace occ4d;
using namespace occ4d::server;
using namespace std::chrono_literals;

namespace {

ForecastFrame frameOf(const std::string& source, double stamp, uint64_t seq = 0) {
  ForecastFrame f;
  f.source_id = source;
  f.sequence = seq;
  f.stamp = stamp;
  f.dt = 0.5;
  f.steps.resize(5);
  for (uint32_t j = 0; j < 5; ++j) f.steps[j].j = j;
  return f;
}

/// Admits like the server: the present is the newest stamp of the frames that moved it.
struct Feed {
  MapClock clock{ClockRules{}};
  std::optional<double> present;
  MapClock::WallTime now = MapClock::WallTime{} + 1000s;

  TimeVerdict send(const std::string& source, double stamp, std::optional<FrameClock> role = std::nullopt) {
    TimeVerdict v = clock.admit(frameOf(source, stamp), present, now, role);
    if (v.verdict.ok()) {
      if (v.clock == FrameClock::kMovesPresent && (!present || stamp > *present)) present = stamp;
      clock.markFused(now);
    }
    return v;
  }
};

}  // namespace

TEST(MapClock, TheFirstSourceHeardIsTheClockAndOthersFollowIt) {
  Feed feed;
  EXPECT_EQ(feed.send("a", 1.0).clock, FrameClock::kMovesPresent);
  EXPECT_EQ(feed.clock.clockSource(), "a");
  const TimeVerdict b = feed.send("b", 10.9);  // inside the lead: fused, but follows
  EXPECT_TRUE(b.verdict.ok()) << b.verdict.message;
  EXPECT_EQ(b.clock, FrameClock::kFollowsPresent);
  EXPECT_DOUBLE_EQ(*feed.present, 1.0);
  // Its next frame is measured against the present, not against its own last stamp.
  const TimeVerdict b2 = feed.send("b", 20.8);
  EXPECT_EQ(b2.verdict.reason, RejectReason::kStampTooFarAhead);
  EXPECT_NE(b2.verdict.message.find("clock source 'a'"), std::string::npos) << b2.verdict.message;
  // The clock source goes on; nothing of b made its frames stale.
  for (double t = 1.5; t < 5.0; t += 0.5) {
    const TimeVerdict a = feed.send("a", t);
    EXPECT_TRUE(a.verdict.ok()) << t << ": " << a.verdict.message;
    EXPECT_EQ(a.clock, FrameClock::kMovesPresent);
  }
  EXPECT_DOUBLE_EQ(*feed.present, 4.5);
}

TEST(MapClock, StaleAndBackwardsAreJudgedAgainstThePresentAndTheSource) {
  Feed feed;
  ASSERT_TRUE(feed.send("a", 100.0).verdict.ok());
  // Every step (up to 102 s) older than present - history_s = 98 s: stale, whoever sends it.
  EXPECT_EQ(feed.send("b", 95.0).verdict.reason, RejectReason::kStale);
  EXPECT_EQ(feed.send("a", 95.0).verdict.reason, RejectReason::kTimeBackwards);
  EXPECT_TRUE(feed.send("b", 97.0).verdict.ok());  // its last steps are still kept
  EXPECT_EQ(feed.send("b", 96.5).verdict.reason, RejectReason::kTimeBackwards);
}

TEST(MapClock, TheRolePassesOnOnlyAfterTheClockSourceWasSilentForTheHandoverTime) {
  Feed feed;
  ASSERT_TRUE(feed.send("a", 1.0).verdict.ok());
  feed.now += 4900ms;
  EXPECT_EQ(feed.send("b", 2.0).clock, FrameClock::kFollowsPresent);
  feed.now += 200ms;  // 5.1 s since a was heard (b's frames do not count)
  const TimeVerdict b = feed.send("b", 2.5);
  EXPECT_EQ(b.clock, FrameClock::kMovesPresent);
  EXPECT_EQ(feed.clock.clockSource(), "b");
  EXPECT_DOUBLE_EQ(*feed.present, 2.5);
  // a is back: now it follows b.
  EXPECT_EQ(feed.send("a", 3.0).clock, FrameClock::kFollowsPresent);
}

TEST(MapClock, OnlyTheClockSourceMayJumpAndOnlyAfterNothingWasFusedForAMinute) {
  Feed feed;
  ASSERT_TRUE(feed.send("a", 1.0).verdict.ok());
  EXPECT_EQ(feed.send("a", 50.0).verdict.reason, RejectReason::kStampTooFarAhead);
  feed.now += 61s;
  // After a minute of silence the first source heard takes the role, and may jump.
  const TimeVerdict b = feed.send("b", 5000.0);
  EXPECT_TRUE(b.verdict.ok()) << b.verdict.message;
  EXPECT_EQ(b.clock, FrameClock::kMovesPresent);
  EXPECT_DOUBLE_EQ(*feed.present, 5000.0);
}

TEST(MapClock, AForcedRoleKeepsTheStampChecks) {
  Feed feed;
  ASSERT_TRUE(feed.send("a", 1.0).verdict.ok());
  EXPECT_EQ(feed.send("b", 2.0, FrameClock::kMovesPresent).clock, FrameClock::kMovesPresent);
  EXPECT_EQ(feed.clock.clockSource(), "b");
  EXPECT_EQ(feed.send("c", 30.0, FrameClock::kMovesPresent).verdict.reason, RejectReason::kStampTooFarAhead);
  EXPECT_EQ(feed.send("b", 1.5, FrameClock::kFollowsPresent).verdict.reason, RejectReason::kTimeBackwards);
}

TEST(MapClock, AtMostMaxSourcesAreRemembered) {
  ClockRules rules;
  rules.max_sources = 8;
  MapClock clock(rules);
  const MapClock::WallTime now{};
  for (int i = 0; i < 100; ++i) {
    const TimeVerdict v = clock.admit(frameOf("s" + std::to_string(i), 1.0, 7), 1.0, now);
    ASSERT_TRUE(v.verdict.ok()) << v.verdict.message;
    EXPECT_LE(clock.sourceCount(), 8u);
  }
  ASSERT_NE(clock.lastSequence("s99"), nullptr);
  EXPECT_EQ(*clock.lastSequence("s99"), 7u);
  EXPECT_EQ(clock.lastSequence("s0"), nullptr);  // the least recently heard was forgotten
}
