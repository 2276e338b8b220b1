// occ4d status | query | box | flow

#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <thread>

#include "commands.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::cli {

namespace {

struct TimeFlags {
  double t = 0.0;
  bool absolute = false;
  bool ego = false;
  client::QueryTime when() const { return {t, !absolute, ego}; }
};

void addTimeFlags(CLI::App* cmd, TimeFlags& tf) {
  cmd->add_option("-t,--t", tf.t, "time: seconds after the newest forecast (default 0 = now)");
  cmd->add_flag("--abs", tf.absolute, "--t is an absolute stamp instead of relative");
  cmd->add_flag("--ego", tf.ego, "points are in the newest ego frame instead of the world frame");
}

std::vector<Eigen::Vector3d> triples(const std::vector<double>& v) {
  std::vector<Eigen::Vector3d> out;
  for (size_t i = 0; i + 2 < v.size(); i += 3) out.emplace_back(v[i], v[i + 1], v[i + 2]);
  return out;
}

nlohmann::json vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

std::string timeLabel(const TimeFlags& tf) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), tf.absolute ? "t = %.2f s" : "t = now %+.2f s", tf.t);
  return buf;
}

// Waits until the server fused `wait_fused` frames and reached `wait_stamp`, within `wait_s`.
client::ServerStatus statusWhenReady(client::Client& c, uint64_t wait_fused, double wait_stamp,
                                     double wait_s) {
  client::ServerStatus s = c.status();
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
  while (s.frames_fused < wait_fused || s.newest_stamp < wait_stamp - 1e-6) {
    if (std::chrono::steady_clock::now() > deadline)
      throw std::runtime_error("server fused " + std::to_string(s.frames_fused) + " frames up to stamp " +
                               std::to_string(s.newest_stamp) +
                               " s; not what --wait-fused/--wait-stamp asked within " +
                               std::to_string(wait_s) + " s");
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    s = c.status();
  }
  return s;
}

nlohmann::json statusJson(const client::ServerStatus& s) {
  nlohmann::json j;
  j["version"] = s.version;
  j["uptime_s"] = s.uptime_s;
  j["newest_stamp"] = s.newest_stamp;
  j["ego_position"] = vec(s.newest_T_world_ego.translation());
  j["layer_dt"] = s.layer_dt;
  j["resolution"] = s.resolution;
  j["frames_fused"] = s.frames_fused;
  j["frames_rejected"] = s.frames_rejected;
  j["observations_received"] = s.observations_received;
  j["queries_served"] = s.queries_served;
  j["cancelled_queued"] = s.cancelled_queued;
  j["cancelled_running"] = s.cancelled_running;
  j["requests_refused"] = s.requests_refused;
  j["bad_client_ids"] = s.bad_client_ids;
  j["worker_failures"] = s.worker_failures;
  j["cancels_refused"] = s.cancels_refused;
  j["planning_queued"] = s.planning_queued;
  j["planning_running"] = s.planning_running;
  j["heartbeats_ignored"] = s.heartbeats_ignored;
  j["queries_queued"] = s.queries_queued;
  j["queries_running"] = s.queries_running;
  j["fuse_ms_last"] = s.fuse_ms_last;
  j["fuse_ms_mean"] = s.fuse_ms_mean;
  j["forecast_ms_last"] = s.forecast_ms_last;
  j["rejected"] = s.rejected;
  j["layers"] = nlohmann::json::array();
  for (const auto& l : s.layers)
    j["layers"].push_back({{"key", l.key}, {"t", l.t}, {"voxels", l.voxels}, {"coverages", l.coverages}});
  return j;
}

void printStatus(const client::ServerStatus& s) {
  std::printf("%s, up %.1f s\n", s.version.c_str(), s.uptime_s);
  std::printf("newest stamp %.2f s, ego at (%.2f, %.2f, %.2f); layers every %.2f s at %.3f m\n",
              s.newest_stamp, s.newest_T_world_ego.translation().x(), s.newest_T_world_ego.translation().y(),
              s.newest_T_world_ego.translation().z(), s.layer_dt, s.resolution);
  std::printf(
      "frames fused %llu (last %.2f ms, mean %.2f ms), rejected %llu, observations %llu, queries %llu, "
      "cancelled plans %llu queued + %llu running\n",
      (unsigned long long)s.frames_fused, s.fuse_ms_last, s.fuse_ms_mean,
      (unsigned long long)s.frames_rejected, (unsigned long long)s.observations_received,
      (unsigned long long)s.queries_served, (unsigned long long)s.cancelled_queued,
      (unsigned long long)s.cancelled_running);
  std::printf(
      "requests refused %llu, dropped for a bad client id %llu, failed in a worker %llu, cancels refused "
      "%llu; planning %u queued, %u running; queries %u queued, %u running\n",
      (unsigned long long)s.requests_refused, (unsigned long long)s.bad_client_ids,
      (unsigned long long)s.worker_failures, (unsigned long long)s.cancels_refused, s.planning_queued,
      s.planning_running, s.queries_queued, s.queries_running);
  for (const auto& [reason, n] : s.rejected)
    if (n) std::printf("  rejected %-26s %llu\n", reason.c_str(), (unsigned long long)n);
  for (const auto& [reason, n] : s.heartbeats_ignored)
    if (n) std::printf("  failover heartbeats ignored, %-14s %llu\n", reason.c_str(), (unsigned long long)n);
  for (const auto& l : s.layers)
    std::printf("  layer %6lld  t = %8.2f s  %8llu voxels  %u coverages\n", (long long)l.key, l.t,
                (unsigned long long)l.voxels, l.coverages);
}

void registerStatus(CLI::App& app, GlobalOptions& g) {
  auto* status = app.add_subcommand("status", "server health: frames fused and rejected, layers, latency");
  auto wait_fused = std::make_shared<uint64_t>(0);
  auto wait_s = std::make_shared<double>(30.0);
  auto wait_stamp = std::make_shared<double>(-1e300);
  status->add_option("--wait-stamp", *wait_stamp, "first wait until the newest fused stamp reaches this (s)");
  status->add_option("--wait-fused", *wait_fused, "first wait until the server has fused this many frames");
  status->add_option("--wait-timeout", *wait_s, "give up waiting after this many seconds");
  status->callback([&g, wait_fused, wait_s, wait_stamp] {
    withClient(g, [&](client::Client& c) {
      const client::ServerStatus s = statusWhenReady(c, *wait_fused, *wait_stamp, *wait_s);
      if (g.json)
        std::cout << statusJson(s).dump(2) << "\n";
      else
        printStatus(s);
    });
  });
}

void printOccupancy(const std::vector<Eigen::Vector3d>& pts,
                    const std::vector<client::OccupancyAnswer>& answers, bool json, const TimeFlags& when) {
  if (json) {
    nlohmann::json j = nlohmann::json::array();
    for (size_t i = 0; i < pts.size(); ++i)
      j.push_back({{"point", vec(pts[i])},
                   {"state", client::stateName(answers[i].state)},
                   {"probability", answers[i].probability},
                   {"class", std::string(className(answers[i].cls))},
                   {"class_id", answers[i].cls}});
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("%s\n", timeLabel(when).c_str());
  for (size_t i = 0; i < pts.size(); ++i) {
    const auto& a = answers[i];
    std::printf("(%8.2f, %8.2f, %6.2f)  %-8s", pts[i].x(), pts[i].y(), pts[i].z(),
                client::stateName(a.state));
    if (a.state != client::State::kUnknown) std::printf("  p=%.2f", a.probability);
    if (a.state == client::State::kOccupied) std::printf("  %s", std::string(className(a.cls)).c_str());
    std::printf("\n");
  }
}

void registerQuery(CLI::App& app, GlobalOptions& g) {
  auto* query = app.add_subcommand(
      "query", "occupancy at points: occupied (with probability and class), free or unknown");
  auto qpoints = std::make_shared<std::vector<double>>();
  auto qtime = std::make_shared<TimeFlags>();
  query->add_option("xyz", *qpoints, "X Y Z [X Y Z ...] (m)")->required()->expected(3, -1);
  addTimeFlags(query, *qtime);
  query->callback([&g, qpoints, qtime] {
    if (qpoints->size() % 3) {
      std::cerr << "occ4d query: give points as X Y Z triples (" << qpoints->size() << " numbers given)\n";
      g.exit_code = 2;
      return;
    }
    withClient(g, [&](client::Client& c) {
      const auto pts = triples(*qpoints);
      printOccupancy(pts, c.occupancy(pts, qtime->when()), g.json, *qtime);
    });
  });
}

void printBox(const client::BoxAnswer& ans, bool json, const TimeFlags& when) {
  if (json) {
    nlohmann::json j;
    j["t_abs"] = ans.t_abs;
    j["voxel_size"] = ans.voxel_size;
    j["truncated"] = ans.truncated;
    j["voxels"] = nlohmann::json::array();
    for (const auto& x : ans.voxels)
      j["voxels"].push_back({{"center", vec(x.center)},
                             {"probability", x.probability},
                             {"class_id", x.cls},
                             {"class", std::string(className(x.cls))}});
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::map<int, int> per_class;
  for (const auto& x : ans.voxels) ++per_class[x.cls];
  std::printf("%s (abs %.2f): %zu occupied voxels of %.3f m%s\n", timeLabel(when).c_str(), ans.t_abs,
              ans.voxels.size(), ans.voxel_size, ans.truncated ? " (truncated)" : "");
  for (const auto& [cls, n] : per_class) std::printf("  %-22s %d\n", std::string(className(cls)).c_str(), n);
}

void registerBox(CLI::App& app, GlobalOptions& g) {
  auto* box = app.add_subcommand("box", "occupied voxels inside an axis-aligned box (world frame)");
  auto bcorners = std::make_shared<std::vector<double>>();
  auto btime = std::make_shared<TimeFlags>();
  auto bmax = std::make_shared<uint32_t>(100000);
  box->add_option("corners", *bcorners, "XMIN YMIN ZMIN XMAX YMAX ZMAX (m)")->required()->expected(6);
  box->add_option("--max-voxels", *bmax, "at most this many voxels in the answer");
  box->add_option("-t,--t", btime->t, "time: seconds after the newest forecast");
  box->add_flag("--abs", btime->absolute, "--t is an absolute stamp");
  box->callback([&g, bcorners, btime, bmax] {
    withClient(g, [&](client::Client& c) {
      const auto& v = *bcorners;
      printBox(c.box({v[0], v[1], v[2]}, {v[3], v[4], v[5]}, btime->when(), *bmax), g.json, *btime);
    });
  });
}

void printFlow(const std::vector<Eigen::Vector3d>& pts, const std::vector<client::FlowAnswer>& answers,
               bool json, const TimeFlags& when, double follow) {
  if (json) {
    nlohmann::json j = nlohmann::json::array();
    for (size_t i = 0; i < pts.size(); ++i) {
      const auto& a = answers[i];
      nlohmann::json e = {{"point", vec(pts[i])},
                          {"state", client::stateName(a.state)},
                          {"class_id", a.cls},
                          {"class", std::string(className(a.cls))},
                          {"probability", a.probability},
                          {"flow", vec(a.flow)},
                          {"velocity", vec(a.velocity)},
                          {"future_valid", a.future_valid}};
      if (a.future_valid) e["future_position"] = vec(a.future_position);
      j.push_back(e);
    }
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("%s\n", timeLabel(when).c_str());
  for (size_t i = 0; i < pts.size(); ++i) {
    const auto& a = answers[i];
    std::printf("(%8.2f, %8.2f, %6.2f)  %-8s", pts[i].x(), pts[i].y(), pts[i].z(),
                client::stateName(a.state));
    if (a.state == client::State::kOccupied) {
      std::printf("  %s  flow (%.2f, %.2f, %.2f) m  velocity (%.2f, %.2f) m/s",
                  std::string(className(a.cls)).c_str(), a.flow.x(), a.flow.y(), a.flow.z(), a.velocity.x(),
                  a.velocity.y());
      if (a.future_valid && follow > 0)
        std::printf("\n    in %.1f s: at (%.2f, %.2f, %.2f)", follow, a.future_position.x(),
                    a.future_position.y(), a.future_position.z());
    }
    std::printf("\n");
  }
}

void registerFlow(CLI::App& app, GlobalOptions& g) {
  auto* flow =
      app.add_subcommand("flow", "backward flow at points, and where each point's object will be later");
  auto fpoints = std::make_shared<std::vector<double>>();
  auto ftime = std::make_shared<TimeFlags>();
  auto follow = std::make_shared<double>(1.0);
  flow->add_option("xyz", *fpoints, "X Y Z [X Y Z ...] (m)")->required()->expected(3, -1);
  addTimeFlags(flow, *ftime);
  flow->add_option("--follow", *follow, "follow each object this many seconds along the flow (0 = don't)");
  flow->callback([&g, fpoints, ftime, follow] {
    if (fpoints->size() % 3) {
      std::cerr << "occ4d flow: give points as X Y Z triples\n";
      g.exit_code = 2;
      return;
    }
    withClient(g, [&](client::Client& c) {
      const auto pts = triples(*fpoints);
      printFlow(pts, c.flow(pts, ftime->when(), *follow), g.json, *ftime, *follow);
    });
  });
}

}  // namespace

void registerQueryCommands(CLI::App& app, GlobalOptions& g) {
  registerStatus(app, g);
  registerQuery(app, g);
  registerBox(app, g);
  registerFlow(app, g);
}

}  // namespace occ4d::cli
