// client::FramePublisher against a real occ4d-server (issue 28): a frame published right after
// construction is delivered (publish waits for a server's reader), without a server publish
// throws instead of dropping the frame, and a frame the server would refuse is refused in the
// publisher with the server's own reason, never sent.

#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "process.hpp"
#include "test_domains.hpp"

using namespace occ4d;
using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {

client::Options options(int domain, std::chrono::milliseconds timeout = 30000ms) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = timeout;
  return o;
}

void waitFused(client::Client& c, uint64_t n) {
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (c.status().frames_fused < n) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "the server fused fewer than " << n << " frames";
    std::this_thread::sleep_for(20ms);
  }
}

std::string refusal(client::FramePublisher& pub, const ForecastFrame& f, client::Error::Kind* kind) {
  try {
    pub.publish(f);
  } catch (const client::Error& e) {
    *kind = e.kind();
    return e.what();
  }
  return "";
}

}  // namespace

TEST(FramePublisher, DeliversAFramePublishedRightAfterConstruction) {
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(occ4d::testing::domains::kPublisher),
                       "--log-level", "warn", "--set", "forecaster=none"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  const scene::BoxScene scene = scene::BoxScene::demo();
  // The first DDS entity of this process (a Client made before it would have discovered the
  // server for it: Cyclone shares discovery within a process), and no waitForServer: publish
  // itself waits for the server's reader instead of losing the frame.
  // The frames are made first: the time making them takes would be time for discovery.
  const ForecastFrame forecast = scene.forecast(1.0, 4, 0.5, GridSpec::coarse(), "early", 0);
  const ObservedFrame observation = scene.observe(1.0, GridSpec::coarse());
  client::FramePublisher pub(options(occ4d::testing::domains::kPublisher));
  pub.publish(forecast);
  pub.publish(observation, "early-eyes", 0);
  client::Client c(options(occ4d::testing::domains::kPublisher));
  waitFused(c, 1);
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (c.status().observations_received < 1) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "the observation was lost";
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(c.status().frames_rejected, 0u);
}

TEST(FramePublisher, RefusesWhatTheServerWouldRefuseWithItsReason) {
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(occ4d::testing::domains::kPublisher),
                       "--log-level", "warn", "--set", "forecaster=none"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  client::Client c(options(occ4d::testing::domains::kPublisher));
  client::FramePublisher pub(options(occ4d::testing::domains::kPublisher));
  const scene::BoxScene scene = scene::BoxScene::demo();
  const ForecastFrame good = scene.forecast(1.0, 4, 0.5, GridSpec::coarse(), "checked", 1);
  ASSERT_GT(good.steps[0].occupancy.voxels.size(), 3u);

  struct Bad {
    const char* reason;
    const char* quote;  ///< what the message must say of the value sent
    void (*mutate)(ForecastFrame&);
  };
  const Bad bad[] = {
      {"unknown_class", "class 17 is not", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[1].cls = 17; }},
      {"unknown_class", "class 0 (free)", [](ForecastFrame& f) { f.steps[1].occupancy.voxels[0].cls = 0; }},
      {"probability_out_of_range", "probability 1.5 is outside",
       [](ForecastFrame& f) { f.steps[2].occupancy.voxels[0].probability = 1.5f; }},
      {"non_finite", "NaN",
       [](ForecastFrame& f) { f.steps[0].occupancy.voxels[2].flow.y() = std::nanf(""); }},
      {"duplicate_voxel", "listed more than once",
       [](ForecastFrame& f) { f.steps[0].occupancy.voxels[1].index = f.steps[0].occupancy.voxels[0].index; }},
      {"size_mismatch", "no steps", [](ForecastFrame& f) { f.steps.clear(); }},
      {"size_mismatch", "observed_mask has 3 bytes",
       [](ForecastFrame& f) { f.steps[0].occupancy.observed_mask.assign(3, 0xff); }},
      {"index_out_of_grid", "outside the grid",
       [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].index = 200 * 200 * 16; }},
  };
  for (const Bad& b : bad) {
    ForecastFrame f = good;
    b.mutate(f);
    client::Error::Kind kind{};
    const std::string why = refusal(pub, f, &kind);
    EXPECT_EQ(kind, client::Error::Kind::kBadRequest) << b.reason << ": " << why;
    EXPECT_NE(why.find(std::string("refuse it as ") + b.reason), std::string::npos) << why;
    EXPECT_NE(why.find(b.quote), std::string::npos) << why;
  }
  // None of them was sent: the good frame behind them (same writer, in order) is fused, and
  // the server refused nothing.
  pub.publish(good);
  waitFused(c, 1);
  const client::ServerStatus st = c.status();
  EXPECT_EQ(st.frames_rejected, 0u);
  EXPECT_EQ(st.frames_fused, 1u);
  // A 20-step frame is the server's to judge (limits.max_steps is its config): sent, and refused
  // there as oversized by this server's default of 16.
  ForecastFrame long_frame = scene.forecast(1.5, 19, 0.5, GridSpec::coarse(), "checked", 2);
  ASSERT_EQ(long_frame.steps.size(), 20u);
  pub.publish(long_frame);
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (c.status().rejected["oversized"] < 1) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "the 20-step frame did not reach the server";
    std::this_thread::sleep_for(20ms);
  }
}

TEST(FramePublisher, WithoutAServerPublishThrowsNoServer) {
  client::FramePublisher pub(options(occ4d::testing::domains::kPublisherNoServer, 300ms));
  const ForecastFrame f = scene::BoxScene::demo().forecast(1.0, 2, 0.5, GridSpec::coarse(), "alone", 0);
  client::Error::Kind kind{};
  const std::string why = refusal(pub, f, &kind);
  EXPECT_EQ(kind, client::Error::Kind::kNoServer) << why;
  EXPECT_NE(why.find("forecast frame 0 not sent"), std::string::npos) << why;
  EXPECT_NE(why.find("domain " + std::to_string(occ4d::testing::domains::kPublisherNoServer)),
            std::string::npos)
      << why;
}

// What only the server can refuse (time order per source, a stamp too far ahead) reaches the
// producer as a verdict with the reason and the value sent, and the publisher counts it
// (issue 28 item 1: such a refusal showed only in the server's log and status).
TEST(FramePublisher, TheServersRefusalsReachTheProducerWithTheirReason) {
  const int domain = occ4d::testing::domains::kPublisherVerdicts;
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level", "warn", "--set",
                       "forecaster=none"});
  ASSERT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  const scene::BoxScene scene = scene::BoxScene::demo();
  client::FramePublisher pub(options(domain));
  pub.publish(scene.forecast(5.0, 4, 0.5, GridSpec::coarse(), "world-model", 0));
  pub.publish(scene.forecast(4.0, 4, 0.5, GridSpec::coarse(), "world-model", 1));  // time goes back
  pub.publish(scene.observe(6.0, GridSpec::coarse()), "eyes", 7);

  const auto first = pub.verdict("world-model", 0, 60s);
  ASSERT_TRUE(first) << "no verdict on the first frame\n" << server.output();
  EXPECT_TRUE(first->accepted) << first->reason << ": " << first->message;
  const auto second = pub.verdict("world-model", 1, 60s);
  ASSERT_TRUE(second) << "no verdict on the second frame\n" << server.output();
  EXPECT_FALSE(second->accepted);
  EXPECT_EQ(second->reason, "time_backwards");
  EXPECT_NE(second->message.find("4"), std::string::npos) << second->message;  // the stamp sent
  const auto seen = pub.verdict("eyes", 7, 60s, true);
  ASSERT_TRUE(seen) << "no verdict on the observation";
  EXPECT_TRUE(seen->accepted) << seen->reason << ": " << seen->message;
  // A frame never sent has no verdict, and another kind with the same number is another frame.
  EXPECT_FALSE(pub.verdict("world-model", 2, 200ms));
  EXPECT_FALSE(pub.verdict("world-model", 0, 200ms, true));

  const client::FramePublisher::Verdicts counts = pub.verdicts();
  EXPECT_EQ(counts.accepted, 2u);
  EXPECT_EQ(counts.refused, 1u);
  EXPECT_NE(counts.last_refusal.find("forecast frame 1 of 'world-model': time_backwards"), std::string::npos)
      << counts.last_refusal;
}
