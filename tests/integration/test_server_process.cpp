// occ4d-server as a process: frames in over DDS, queries from many client processes at once,
// bad input refused without touching the map, clean shutdown on SIGINT.

#include <gtest/gtest.h>

#include <functional>
#include <future>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "process.hpp"
#include "test_domains.hpp"
#include "unchecked_frames.hpp"

using namespace occ4d;
using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {

// Each test has its own DDS domain (tests/integration/test_domains.hpp) so that ctest -j cannot cross them.
constexpr int kDomainBadInput = occ4d::testing::domains::kBadInput;
constexpr int kDomainManyClients = occ4d::testing::domains::kManyClients;
constexpr int kDomainShutdown = occ4d::testing::domains::kShutdown;
constexpr int kDomainBadQuery = occ4d::testing::domains::kBadQuery;
constexpr int kDomainPlanning = occ4d::testing::domains::kPlanning;
constexpr int kDomainCancel = occ4d::testing::domains::kCancel;
constexpr int kDomainSampler = occ4d::testing::domains::kSampler;
constexpr int kDomainShutdownBusy = occ4d::testing::domains::kShutdownBusy;
constexpr int kDomainRestartInFlight = occ4d::testing::domains::kRestartInFlight;

std::unique_ptr<ChildProcess> startServer(int domain, std::vector<std::string> extra = {},
                                          const std::string& log_level = "warn") {
  std::vector<std::string> argv = {OCC4D_SERVER_EXE, "--domain", std::to_string(domain), "--log-level",
                                   log_level};
  argv.insert(argv.end(), extra.begin(), extra.end());
  auto p = std::make_unique<ChildProcess>(argv);
  EXPECT_TRUE(p->waitForOutput("ready", 120s)) << p->output();
  return p;
}

client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  // A margin, not a speed claim: under AddressSanitizer a plan took longer than 5 s here.
  o.timeout = 30000ms;
  return o;
}

/// Publishes the demo scene's oracle forecast at t0 and waits until the server has fused it.
template <class Publisher>
void publishAndWait(Publisher& pub, client::Client& c, const ForecastFrame& f, uint64_t fused_before) {
  pub.publish(f);
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (c.status().frames_fused <= fused_before) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame never fused";
    std::this_thread::sleep_for(20ms);
  }
}

uint64_t waitRejected(client::Client& c, const std::string& reason, uint64_t before) {
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  for (;;) {
    const auto s = c.status();
    const uint64_t n = s.rejected.count(reason) ? s.rejected.at(reason) : 0;
    if (n > before || std::chrono::steady_clock::now() > deadline) return n;
    std::this_thread::sleep_for(20ms);
  }
}

}  // namespace

TEST(ServerProcess, BadFramesAreRejectedPerReasonAndLeaveTheMapUntouched) {
  auto server = startServer(kDomainBadInput, {"--set", "limits.max_voxels_per_step=60000"});
  // Not client::FramePublisher: it refuses these frames itself (tests/integration/test_publisher.cpp).
  occ4d::testing::UncheckedFrameWriter pub(kDomainBadInput);
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Client c(options(kDomainBadInput));
  const scene::BoxScene scene = scene::BoxScene::demo();
  const GridSpec grid = GridSpec::coarse();
  const ForecastFrame good = scene.forecast(1.0, 4, 0.5, grid, "world-model", 1);
  publishAndWait(pub, c, good, 0);

  // Probe points: the lead car now and in 1 s, free space beside it, and outside every grid.
  const std::vector<Eigen::Vector3d> probes = {{scene.boxes[0].centerAt(1.0).x(), 0, -1},
                                               {scene.boxes[0].centerAt(2.0).x(), 0, -1},
                                               {scene.boxes[0].centerAt(1.0).x() + 5, 0, -1},
                                               {300, 0, 0}};
  auto snapshot = [&] {
    std::vector<client::OccupancyAnswer> all;
    for (double t : {0.0, 0.5, 1.0, 2.0}) {
      auto a = c.occupancy(probes, {t, true, false});
      all.insert(all.end(), a.begin(), a.end());
    }
    return all;
  };
  const auto before = snapshot();
  ASSERT_EQ(before[0].state, client::State::kOccupied);
  ASSERT_EQ(before[2].state, client::State::kFree);
  ASSERT_EQ(before[3].state, client::State::kUnknown);

  struct Bad {
    std::string reason;
    std::function<void(ForecastFrame&)> mutate;
  };
  const std::vector<Bad> bad = {
      {"size_mismatch", [](ForecastFrame& f) { f.steps[2].j = 7; }},
      {"index_out_of_grid",
       [](ForecastFrame& f) { f.steps[1].occupancy.voxels[3].index = 200 * 200 * 16 + 5; }},
      {"non_finite", [](ForecastFrame& f) { f.T_world_ego.translation().y() = std::nan(""); }},
      {"non_finite", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].flow.x() = INFINITY; }},
      {"non_finite", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[0].probability = std::nanf(""); }},
      {"probability_out_of_range",
       [](ForecastFrame& f) { f.steps[3].occupancy.voxels[9].probability = 1.2f; }},
      {"unknown_class", [](ForecastFrame& f) { f.steps[0].occupancy.voxels[2].cls = 42; }},
      {"time_backwards", [](ForecastFrame& f) { f.stamp = 0.5; }},
      {"oversized",
       [](ForecastFrame& f) { f.steps[0].occupancy.voxels.resize(60001, f.steps[0].occupancy.voxels[0]); }},
      {"bad_grid", [](ForecastFrame& f) { f.grid.voxel_size.y() = -0.5f; }},
  };
  for (const Bad& b : bad) {
    ForecastFrame f = scene.forecast(1.5, 4, 0.5, grid, "world-model", 2);
    // The frame covers every probe, so even a partial fusion of it would move their probabilities.
    b.mutate(f);
    const auto st = c.status();
    const uint64_t n_before = st.rejected.count(b.reason) ? st.rejected.at(b.reason) : 0;
    pub.publish(f);
    EXPECT_EQ(waitRejected(c, b.reason, n_before), n_before + 1) << b.reason;
  }
  const auto after = snapshot();
  ASSERT_EQ(after.size(), before.size());
  for (size_t i = 0; i < before.size(); ++i) {
    EXPECT_EQ(after[i].state, before[i].state) << "probe " << i;
    EXPECT_FLOAT_EQ(after[i].probability, before[i].probability) << "probe " << i;
  }
  const auto st = c.status();
  EXPECT_EQ(st.frames_fused, 1u);
  EXPECT_EQ(st.frames_rejected, bad.size());
  // Still serving, and still fusing good frames.
  publishAndWait(pub, c, scene.forecast(1.5, 4, 0.5, grid, "world-model", 3), 1);
  server->signal(SIGINT);
  EXPECT_EQ(server->wait(10s), 0) << server->output();
  EXPECT_NE(server->output().find("rejected forecast frame"), std::string::npos) << "reasons are logged";
}

TEST(ServerProcess, MalformedQueriesGetAnErrorReply) {
  auto server = startServer(kDomainBadQuery);
  client::Client c(options(kDomainBadQuery));
  try {
    c.occupancy({{1, 2, std::nan("")}}, {});
    FAIL() << "NaN point accepted";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::kBadRequest);
    EXPECT_NE(std::string(e.what()).find("NaN"), std::string::npos) << e.what();
  }
  try {
    c.box({0, 0, 0}, {-1, 1, 1}, {});
    FAIL() << "inverted box accepted";
  } catch (const client::Error& e) {
    EXPECT_NE(std::string(e.what()).find("min_corner"), std::string::npos) << e.what();
  }
  try {
    c.flow({{0, 0, 0}}, {}, 1e9);
    FAIL() << "absurd follow_dt accepted";
  } catch (const client::Error& e) {
    EXPECT_NE(std::string(e.what()).find("follow_dt"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(c.status());  // and the server keeps serving
}

// 32 occ4d CLI processes query at once; each asks a pattern of points unique to it, so an answer
// delivered to the wrong client would show the wrong pattern.
TEST(ServerProcess, ThirtyTwoClientProcessesAtOnceEachGetTheirOwnCorrectAnswers) {
  auto server = startServer(kDomainManyClients);
  client::FramePublisher pub(options(kDomainManyClients));
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Client c(options(kDomainManyClients));
  const scene::BoxScene scene = scene::BoxScene::demo();
  publishAndWait(pub, c, scene.forecast(0.0, 6, 0.5, GridSpec::coarse(), "oracle", 0), 0);

  // The parked truck occupies x in [-19, -11], y in [-6.25, -3.75]; z = -1 is inside it.
  auto point = [](int client, int bit) {
    const bool inside = (client >> bit) & 1;
    return Eigen::Vector3d(-18.0 + 1.5 * bit, inside ? -5.0 : 5.5, -1.0);
  };
  constexpr int kClients = 32, kBits = 5;
  std::vector<std::unique_ptr<ChildProcess>> clients;
  for (int i = 0; i < kClients; ++i) {
    std::vector<std::string> argv = {OCC4D_CLI_EXE,  "--json", "--domain", std::to_string(kDomainManyClients),
                                     "--timeout-ms", "30000",  "query"};
    for (int b = 0; b < kBits; ++b)
      for (int a = 0; a < 3; ++a) argv.push_back(std::to_string(point(i, b)[a]));
    clients.push_back(std::make_unique<ChildProcess>(argv));
  }
  int correct = 0;
  for (int i = 0; i < kClients; ++i) {
    const int rc = clients[size_t(i)]->wait(60s);
    ASSERT_EQ(rc, 0) << "client " << i << ": " << clients[size_t(i)]->output();
    const auto j = nlohmann::json::parse(clients[size_t(i)]->output());
    ASSERT_EQ(j.size(), size_t(kBits));
    bool all = true;
    for (int b = 0; b < kBits; ++b) {
      const bool inside = (i >> b) & 1;
      const auto& e = j[size_t(b)];
      EXPECT_NEAR(e["point"][0].get<double>(), point(i, b).x(), 1e-9);
      EXPECT_NEAR(e["point"][1].get<double>(), point(i, b).y(), 1e-9);
      EXPECT_EQ(e["state"], inside ? "occupied" : "free") << "client " << i << " bit " << b;
      if (inside) {
        EXPECT_EQ(e["class"], "truck");
      }
      all = all && e["state"] == (inside ? "occupied" : "free");
    }
    correct += all;
  }
  EXPECT_EQ(correct, kClients);
  EXPECT_GE(c.status().queries_served, uint64_t(kClients));
}

TEST(ServerProcess, StopsCleanlyOnSigintAndSigterm) {
  for (int sig : {SIGINT, SIGTERM}) {
    auto server = startServer(kDomainShutdown, {}, "info");
    {
      client::Client c(options(kDomainShutdown));
      EXPECT_EQ(c.status().frames_fused, 0u);
    }
    server->signal(sig);
    EXPECT_EQ(server->wait(10s), 0) << server->output();
    EXPECT_NE(server->output().find("stopped"), std::string::npos) << server->output();
  }
}

// A call sent after its server was SIGKILLed (its reader still matched until the lease ends) is
// answered by the server started in its place while the caller waits: the request stays in the
// client's writer history as long as the call's timeout. With the fixed 2 s lifespan of before,
// the request expired before the successor was up and the call waited out its 30 s.
TEST(ServerProcess, ACallInFlightWhenItsServerIsKilledIsAnsweredByTheRestartedServer) {
  auto first = startServer(kDomainRestartInFlight);
  client::Client c(options(kDomainRestartInFlight));
  EXPECT_EQ(c.status().frames_fused, 0u);
  first->signal(SIGKILL);
  ASSERT_EQ(first->wait(10s), -SIGKILL);
  const auto t_call = std::chrono::steady_clock::now();
  auto call = std::async(std::launch::async, [&c] { return c.status(); });
  // Longer than the shortest lifespan, so that only a request kept for its caller can be answered.
  std::this_thread::sleep_for(3s);
  ASSERT_EQ(call.wait_for(0s), std::future_status::timeout) << "answered with no server running";
  auto successor = startServer(kDomainRestartInFlight);
  try {
    const auto status = call.get();
    EXPECT_EQ(status.frames_fused, 0u);
  } catch (const client::Error& e) {
    ADD_FAILURE() << "the call in flight was not answered by the restarted server: " << e.what() << "\n"
                  << successor->output();
  }
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_call).count();
  EXPECT_LT(waited, 30.0);
  RecordProperty("seconds_from_call_to_answer", std::to_string(waited));
}

// Planning over DDS: before anything is fused, plan, check and rollout answer "not ready" (as
// export does); check names the time a trajectory runs through the lead car; a request the
// planner cannot take gets a reason and the server keeps planning; the shared cost maps follow
// the map (a trajectory that was free collides once a frame puts a car on it).
TEST(ServerProcess, PlanAndCheckFollowTheFusedMap) {
  auto server = startServer(kDomainPlanning);
  client::FramePublisher pub(options(kDomainPlanning));
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Client c(options(kDomainPlanning));
  const GridSpec grid = GridSpec::coarse();
  scene::BoxScene demo = scene::BoxScene::demo();

  auto expectNotReady = [](auto&& call, const char* what) {
    try {
      call();
      ADD_FAILURE() << what << " answered on an empty map";
    } catch (const client::Error& e) {
      EXPECT_EQ(e.kind(), client::Error::Kind::kNotReady) << what << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find("not ready"), std::string::npos) << e.what();
    }
  };
  expectNotReady([&] { c.plan({}); }, "plan");
  expectNotReady([&] { c.check({{client::PlanWaypoint{0.5, 1.0, 0.0, 0.0, 2.0, false, 0.0}}}); }, "check");
  expectNotReady([&] { c.rollout({}, client::PlanCommand::kForward, 1); }, "rollout");
  publishAndWait(pub, c, demo.forecast(0.0, 6, 0.5, grid, "itest", 0), 0);

  auto waypointsAt = [](auto position) {
    std::vector<client::PlanWaypoint> w;
    for (int j = 1; j <= 6; ++j) {
      client::PlanWaypoint p;
      p.t = 0.5 * j;
      const Eigen::Vector2d xy = position(p.t);
      p.x = xy.x();
      p.y = xy.y();
      w.push_back(p);
    }
    return w;
  };
  // Ego frame of t = 0 is the world frame. The lead car's centre: (20 + 8 t, 0).
  const auto through_car = waypointsAt([](double t) { return Eigen::Vector2d(20.0 + 8.0 * t, 0.0); });
  const auto beside = waypointsAt([](double) { return Eigen::Vector2d(12.5, -8.0); });
  auto checked = c.check({through_car, beside}).results;
  ASSERT_EQ(checked.size(), 2u);
  ASSERT_TRUE(checked[0].first_collision_t.has_value());
  EXPECT_DOUBLE_EQ(*checked[0].first_collision_t, 0.5);
  for (const auto& w : checked[0].waypoints) EXPECT_TRUE(w.collision) << "t " << w.t;
  EXPECT_FALSE(checked[1].first_collision_t.has_value());

  // A waypoint with NaN is refused with a reason; planning goes on.
  auto bad = beside;
  bad[2].x = std::nan("");
  try {
    c.check({bad});
    ADD_FAILURE() << "a NaN waypoint was accepted";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::kBadRequest);
    EXPECT_NE(std::string(e.what()).find("NaN"), std::string::npos) << e.what();
  }
  client::PlanRequest request;
  request.command = client::PlanCommand::kForward;
  request.ego.speed = 5.0;
  const client::PlanAnswer plan = c.plan(request);
  EXPECT_EQ(plan.best.waypoints.size(), 6u);
  EXPECT_FALSE(plan.best.first_collision_t.has_value());

  // Next frame (t = 0.5, ego at x = 2.5): a stopped car at world (15, -8), which is (12.5, -8) in
  // the new ego frame, exactly where `beside` stays.
  scene::BoxScene with_car = demo;
  with_car.boxes.push_back({"stopped_car", 4, {15.0, -8.0}, {0.0, 0.0}, {4.4, 1.9, 1.6}, -1.9});
  publishAndWait(pub, c, with_car.forecast(0.5, 6, 0.5, grid, "itest", 1), 1);
  checked = c.check({beside}).results;
  ASSERT_EQ(checked.size(), 1u);
  ASSERT_TRUE(checked[0].first_collision_t.has_value())
      << "planning still sees the map before the last frame";
  EXPECT_DOUBLE_EQ(*checked[0].first_collision_t, 0.5);
}

// plan_sampler=ego-speed reaches the planner: every returned trajectory starts at the ego's
// speed and changes it by a in [-3, 2] m/s^2 (the reference sampler's best plan here starts at a
// drawn speed, up to 15 m/s, and accelerates by up to 7 m/s^2).
TEST(ServerProcess, ConfiguredSamplerProfileShapesThePlans) {
  auto server = startServer(kDomainSampler, {"--set", "plan_sampler=ego-speed"});
  client::FramePublisher pub(options(kDomainSampler));
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Client c(options(kDomainSampler));
  publishAndWait(pub, c, scene::BoxScene::demo().forecast(0.0, 6, 0.5, GridSpec::coarse(), "itest", 0), 0);
  client::PlanRequest request;
  request.ego.speed = 5.0;
  request.top_k = 10;
  const client::PlanAnswer plan = c.plan(request);
  std::vector<const client::EvaluatedTrajectory*> all{&plan.best};
  for (const auto& a : plan.alternatives) all.push_back(&a);
  ASSERT_EQ(all.size(), 11u);
  for (const client::EvaluatedTrajectory* t : all) {
    ASSERT_EQ(t->waypoints.size(), 6u);
    for (const auto& w : t->waypoints) {
      EXPECT_GE(w.speed, std::max(0.0, 5.0 - 3.0 * w.t) - 1e-6) << "t " << w.t;
      EXPECT_LE(w.speed, 5.0 + 2.0 * w.t + 1e-6) << "t " << w.t;
    }
  }
}

// A client may cancel planning work it no longer waits for. The server has one planning worker
// (the default): a long rollout A runs, rollout B waits behind it. Cancelling B drops it before
// it runs; cancelling A stops it before its next step; both are answered as cancelled, counted
// in status, and the server goes on planning. A call that times out is cancelled the same way.
TEST(ServerProcess, PlanningRequestsCanBeCancelledQueuedOrRunning) {
  auto server = startServer(kDomainCancel, {"--set", "plan_threads=1"});
  client::FramePublisher pub(options(kDomainCancel));
  ASSERT_TRUE(pub.waitForServer(10s));
  // Waits below are on events (the server's counts of queued and running planning requests),
  // not on this machine's speed; the timeouts are only a bound for a wedged server.
  client::Options patient = options(kDomainCancel);
  patient.timeout = 120000ms;
  client::Client a(patient), b(patient);
  const GridSpec grid = GridSpec::fine();  // 512x512x40: rollouts long enough to be caught running
  const scene::BoxScene demo = scene::BoxScene::demo();
  for (int i = 0; i < 6; ++i) pub.publish(demo.observe(0.5 * i, grid), "itest", uint64_t(i));
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (a.status().newest_stamp < 2.5 - 1e-9) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline)
        << "the server never forecast from the observations";
    std::this_thread::sleep_for(20ms);
  }
  auto cancelled = [&] {  // (dropped before running, cancelled while running)
    const client::ServerStatus s = a.status();
    return std::pair(s.cancelled_queued, s.cancelled_running);
  };
  client::EgoInput ego;
  ego.speed = 5.0;

  // Warm-up. A new client's first sample on a topic can reach the server after a later one on
  // another topic (the server's reader may not know the writer yet; the sample then waits for a
  // heartbeat). The timing below needs a's and b's rollout and cancel samples to arrive in the
  // order they are sent, so each client sends both once first. The plain rollouts after them
  // return when every earlier planning job is done, so the counts are settled.
  client::CancelToken already_cancelled;
  already_cancelled.cancel();
  for (client::Client* c : {&a, &b}) {
    EXPECT_THROW(c->rollout(ego, client::PlanCommand::kForward, 1, 6, &already_cancelled), client::Error);
    EXPECT_EQ(c->rollout(ego, client::PlanCommand::kForward, 1, 6).steps.size(), 1u);
  }
  const auto before = cancelled();

  // An uncancelled 20-step rollout, for the length of the cancelled ones' work.
  const auto t_full = std::chrono::steady_clock::now();
  const client::RolloutAnswer full = a.rollout(ego, client::PlanCommand::kForward, 20, 6);
  ASSERT_EQ(full.steps.size(), 20u);
  // The cancels below come 50 ms after A starts; A must still be running then.
  const auto full_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - t_full);
  ASSERT_GT(full_ms.count(), 150) << "a 20-step rollout took " << full_ms.count()
                                  << " ms: too fast for this test's timing";

  // Runs a 20-step rollout on `c` that `token` is to cancel; leaves the cancel's message in *out.
  auto cancelledRollout = [&](client::Client& c, const client::CancelToken& token, std::string* out) {
    try {
      c.rollout(ego, client::PlanCommand::kForward, 20, 6, &token);
      *out = "the rollout was not cancelled";
    } catch (const client::Error& e) {
      *out = e.kind() == client::Error::Kind::kCancelled ? e.what() : std::string("wrong error: ") + e.what();
    }
  };
  // Waits until the server reports `queued` planning requests waiting and `running` running.
  auto waitForPlanning = [&](uint32_t queued, uint32_t running, const char* what) {
    const auto until = std::chrono::steady_clock::now() + 60s;
    for (;;) {
      const client::ServerStatus s = a.status();
      if (s.planning_queued == queued && s.planning_running == running) return true;
      if (std::chrono::steady_clock::now() > until) {
        ADD_FAILURE() << what << ": (queued, running) = (" << s.planning_queued << ", " << s.planning_running
                      << ")";
        return false;
      }
      std::this_thread::sleep_for(2ms);
    }
  };
  client::CancelToken cancel_a, cancel_b;
  std::string error_a, error_b;
  waitForPlanning(0, 0, "earlier planning work never left the server");
  std::thread thread_a(cancelledRollout, std::ref(a), std::cref(cancel_a), &error_a);
  waitForPlanning(0, 1, "rollout A never started");  // A runs on the one planning worker
  std::thread thread_b(cancelledRollout, std::ref(b), std::cref(cancel_b), &error_b);
  waitForPlanning(1, 1, "rollout B never queued behind A");
  cancel_b.cancel();
  thread_b.join();
  cancel_a.cancel();
  thread_a.join();
  EXPECT_NE(error_b.find("dropped it before it ran"), std::string::npos) << error_b;
  EXPECT_NE(error_a.find("stops it (it was running)"), std::string::npos) << error_a;

  // Both jobs answer as cancelled (A after the step it was in).
  const auto count_deadline = std::chrono::steady_clock::now() + 20s;
  auto waitForCancelled = [&](uint64_t total, const char* what) {
    while (cancelled().first + cancelled().second < total) {
      ASSERT_LT(std::chrono::steady_clock::now(), count_deadline)
          << what << "; (queued, running) = (" << cancelled().first << ", " << cancelled().second << ")";
      std::this_thread::sleep_for(20ms);
    }
  };
  waitForCancelled(before.first + before.second + 2, "the cancelled requests were never answered");
  EXPECT_EQ(cancelled(), std::pair(before.first + 1, before.second + 1)) << "(queued, running)";

  // A call that times out asks the server to drop its work the same way (dropped while running,
  // or before it ran if the cancel overtakes this new client's first request).
  client::Options hasty = options(kDomainCancel);
  hasty.timeout = 50ms;
  hasty.connect_timeout = 60000ms;
  client::Client c(hasty);
  try {
    c.rollout(ego, client::PlanCommand::kForward, 20, 6);
    ADD_FAILURE() << "a 20-step rollout answered within 50 ms";
  } catch (const client::Error& e) {
    EXPECT_EQ(e.kind(), client::Error::Kind::kTimeout) << e.what();
    EXPECT_NE(std::string(e.what()).find("asked the server to drop it"), std::string::npos) << e.what();
  }
  waitForCancelled(before.first + before.second + 3, "the timed-out rollout was never cancelled");

  // The server plans on.
  const client::RolloutAnswer again = b.rollout(ego, client::PlanCommand::kForward, 20, 6);
  EXPECT_EQ(again.steps.size(), 20u);
  client::PlanRequest request;
  request.command = client::PlanCommand::kForward;
  EXPECT_EQ(a.plan(request).best.waypoints.size(), 4u);  // the server's forecasts reach 4 steps
}

// SIGTERM while busy: queued requests are answered "shutting down" at once instead of being run
// (before, three queued 20 k-point flows with follow 10 s kept the server 55 s after SIGTERM).
// It also found a client bug: the "shutting down" replies, written just before the server
// exits, were taken after the server's writers and readers had gone, so the client could no
// longer see that they came from the server and dropped them (the calls timed out after 120 s).
// The client now remembers which participants are servers while they are matched.
TEST(ServerProcess, SigtermAnswersQueuedWorkInsteadOfRunningIt) {
  // The point-seconds bound is raised so that each flow keeps the one worker busy for many
  // seconds even on a fast machine: the three behind it must still be queued at SIGTERM.
  auto server =
      startServer(kDomainShutdownBusy,
                  {"--set", "query_threads=1", "--set", "requests.max_flow_point_seconds=1000000"}, "info");
  client::FramePublisher pub(options(kDomainShutdownBusy));
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Options patient = options(kDomainShutdownBusy);
  patient.timeout = 120000ms;
  client::Client probe(patient);
  const scene::BoxScene scene = scene::BoxScene::demo();
  publishAndWait(pub, probe, scene.forecast(0.0, 6, 0.5, GridSpec::coarse(), "oracle", 0), 0);
  // Flows of 10 000 points followed 10 s, each many seconds of the one query worker.
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 10000; ++i) points.emplace_back(20.0 + 0.002 * i, 0.0, -1.0);
  constexpr int kRequests = 4;
  std::vector<std::unique_ptr<client::Client>> clients;
  for (int i = 0; i < kRequests; ++i) clients.push_back(std::make_unique<client::Client>(patient));
  std::vector<std::string> outcome(kRequests);
  const uint64_t served_before = probe.status().queries_served;
  std::vector<std::thread> threads;
  for (int i = 0; i < kRequests; ++i)
    threads.emplace_back([&, i] {
      try {
        clients[size_t(i)]->flow(points, {}, 10.0);
        outcome[size_t(i)] = "answered";
      } catch (const client::Error& e) {
        outcome[size_t(i)] = e.what();
      }
    });
  // SIGTERM once the server says one flow runs and the other three wait for the worker (status is
  // answered on the dispatch thread, beside the busy worker: `probe`'s reply writer matched while
  // it waited for the frame). Before, a fixed 3 s sleep hoped for that on a loaded machine.
  // (No ASSERT here: the flow threads must be joined whatever happens.)
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  client::ServerStatus load;
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      load = probe.status();
    } catch (const client::Error& e) {
      ADD_FAILURE() << "status while the flows wait: " << e.what();
      break;
    }
    if (load.queries_running == 1 && load.queries_queued == uint32_t(kRequests - 1)) break;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(load.queries_running, 1u) << server->outputSoFar();
  EXPECT_EQ(load.queries_queued, uint32_t(kRequests - 1)) << "the flows were never all seen at the server";
  // Answered beside the busy worker, not after the first flow (status queued behind it said so).
  EXPECT_EQ(load.queries_served, served_before) << "status waited for a query worker";
  const auto t_term = std::chrono::steady_clock::now();
  server->signal(SIGTERM);
  for (auto& t : threads) t.join();
  int shut = 0;
  for (const auto& o : outcome) shut += o.find("shutting down") != std::string::npos;
  EXPECT_GE(shut, 1) << "no queued request was answered 'shutting down': " << outcome[0] << " | "
                     << outcome[1] << " | " << outcome[2] << " | " << outcome[3];
  EXPECT_EQ(server->wait(120s), 0) << server->output();
  // At most the request that was running when SIGTERM came is finished first.
  const double s_after = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_term).count();
  RecordProperty("seconds_from_sigterm_to_exit", std::to_string(s_after));
}
