// occ4d plan | check | rollout

#include <csignal>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "occ4d/model/planning_defaults.hpp"

namespace occ4d::cli {

namespace {

struct PlanFlags {
  std::string command = "none";
  double speed = -1.0, curvature = 0.0, length = 0.0, width = 0.0;
  uint32_t horizon = 0, top_k = 3, steps = 6;
  std::string weights;
};

client::PlanCommand commandOf(const std::string& s) {
  if (s == "left") return client::PlanCommand::kLeft;
  if (s == "forward") return client::PlanCommand::kForward;
  if (s == "right") return client::PlanCommand::kRight;
  return client::PlanCommand::kNone;
}

std::string metres(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

void addEgoFlags(CLI::App* cmd, PlanFlags& f) {
  cmd->add_option("--speed", f.speed, "ego speed v0 (m/s); default: from the server's newest poses");
  cmd->add_option("--curvature", f.curvature, "ego curvature (1/m, + = left)");
  cmd->add_option("--ego-length", f.length, "ego footprint length (m); default " + metres(kEgoLength));
  cmd->add_option("--ego-width", f.width, "ego footprint width (m); default " + metres(kEgoWidth));
}

client::EgoInput egoOf(const PlanFlags& f) { return {f.speed, f.curvature, f.length, f.width}; }

/// "safety=1,road=5" over the reference weights.
client::CostWeights parseWeights(const std::string& text) {
  client::CostWeights w;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    const auto eq = item.find('=');
    if (eq == std::string::npos)
      throw std::runtime_error("--weights: '" + item + "' must look like term=value");
    const std::string k = item.substr(0, eq);
    if (!client::setCostWeight(w, k, std::stod(item.substr(eq + 1))))
      throw std::runtime_error("--weights: unknown term '" + k + "' (" + client::costWeightNameList() + ")");
  }
  return w;
}

nlohmann::json toJson(const client::EvaluatedTrajectory& e) {
  nlohmann::json j;
  j["cost"] = {{"safety", e.cost.safety}, {"headway", e.cost.headway}, {"road", e.cost.road},
               {"volume", e.cost.volume}, {"comfort", e.cost.comfort}, {"progress", e.cost.progress},
               {"total", e.cost.total}};
  j["first_collision_t"] =
      e.first_collision_t ? nlohmann::json(*e.first_collision_t) : nlohmann::json(nullptr);
  j["candidate_index"] = e.candidate_index;
  j["waypoints"] = nlohmann::json::array();
  for (const auto& w : e.waypoints)
    j["waypoints"].push_back({{"t", w.t},
                              {"x", w.x},
                              {"y", w.y},
                              {"heading", w.heading},
                              {"speed", w.speed},
                              {"collision", w.collision},
                              {"clearance", w.clearance}});
  return j;
}

void printTrajectory(const char* label, const client::EvaluatedTrajectory& e, bool waypoints) {
  double min_clear = 1e9;
  for (const auto& w : e.waypoints) min_clear = std::min(min_clear, w.clearance);
  std::printf(
      "%s total %.2f (safety %.2f, headway %.2f, road %.2f, volume %.2f, comfort %.2f, progress %.2f)", label,
      e.cost.total, e.cost.safety, e.cost.headway, e.cost.road, e.cost.volume, e.cost.comfort,
      e.cost.progress);
  if (e.first_collision_t)
    std::printf("  COLLISION at t = %.1f s\n", *e.first_collision_t);
  else
    std::printf("  no collision, min clearance %.2f m\n", e.waypoints.empty() ? 0.0 : min_clear);
  if (!waypoints) return;
  for (const auto& w : e.waypoints)
    std::printf("    t=%.1f  (%7.2f, %6.2f)  heading %+.3f  v %.1f m/s  clearance %.2f m%s\n", w.t, w.x, w.y,
                w.heading, w.speed, w.clearance, w.collision ? "  collision" : "");
}

/// The reply's planner name; a server older than the field sends none.
std::string plannerText(const std::string& planner) {
  return planner.empty() ? "(not named by the server)" : planner;
}

}  // namespace

client::CancelToken& interruptToken() {
  static client::CancelToken token;
  static const bool installed = [] {
    struct sigaction sa {};
    sa.sa_handler = [](int) { token.cancel(); };  // only an atomic store: async-signal-safe
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    return true;
  }();
  (void)installed;
  return token;
}

namespace {

void printPlanAnswer(const client::PlanAnswer& a, const std::string& command, bool json) {
  if (json) {
    nlohmann::json j;
    j["t0"] = a.t0;
    j["best"] = toJson(a.best);
    j["alternatives"] = nlohmann::json::array();
    for (const auto& alt : a.alternatives) j["alternatives"].push_back(toJson(alt));
    j["candidates_sampled"] = a.candidates_sampled;
    j["candidates_evaluated"] = a.candidates_evaluated;
    j["plan_ms"] = a.plan_ms;
    j["planner"] = a.planner;
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf(
      "plan from t = %.2f s (ego frame at ego (%.2f, %.2f)), command %s: %u of %u candidates, %.1f ms, "
      "planner %s\n",
      a.t0, a.T_world_ego.translation().x(), a.T_world_ego.translation().y(), command.c_str(),
      a.candidates_evaluated, a.candidates_sampled, a.plan_ms, plannerText(a.planner).c_str());
  printTrajectory("best:", a.best, true);
  for (size_t i = 0; i < a.alternatives.size(); ++i)
    printTrajectory(("alt " + std::to_string(i + 1) + ":").c_str(), a.alternatives[i], false);
}

/// occ4d plan: the best trajectory over the forecast layers and the next --top-k.
void addPlanCommand(CLI::App& app, GlobalOptions& g) {
  auto* plan =
      app.add_subcommand("plan", "the safest of 1800 sampled trajectories over the forecast future layers");
  auto pf = std::make_shared<PlanFlags>();
  plan->add_option("--command", pf->command, "left, forward, right, or none (all candidates)")
      ->check(CLI::IsMember({"left", "forward", "right", "none"}));
  addEgoFlags(plan, *pf);
  plan->add_option("--horizon", pf->horizon,
                   "future layers to plan over (default: every fused future layer, up to 6 = 3 s)");
  plan->add_option("--top-k", pf->top_k, "alternatives to return besides the best");
  plan->add_option("--weights", pf->weights, "override cost weights, e.g. safety=2,road=5");
  plan->callback([&g, pf] {
    withClient(g, [&](client::Client& c) {
      client::PlanRequest r;
      r.ego = egoOf(*pf);
      r.command = commandOf(pf->command);
      r.horizon_steps = pf->horizon;
      r.top_k = pf->top_k;
      if (!pf->weights.empty()) r.weights = parseWeights(pf->weights);
      printPlanAnswer(c.plan(r, &interruptToken()), pf->command, g.json);
    });
  });
}

/// The trajectories of a check file: an array of trajectories (or {"trajectories": [...]}), each
/// an array of waypoints with t, x, y and optional heading and speed. Throws on a bad file.
std::vector<std::vector<client::PlanWaypoint>> readTrajectories(const std::string& file) {
  std::vector<std::vector<client::PlanWaypoint>> trajectories;
  std::ifstream in(file);
  const auto j = nlohmann::json::parse(in);
  const auto& list = j.is_object() ? j.at("trajectories") : j;
  for (const auto& t : list) {
    std::vector<client::PlanWaypoint> w;
    for (const auto& p : t)
      w.push_back({p.at("t").get<double>(), p.at("x").get<double>(), p.at("y").get<double>(),
                   p.value("heading", 0.0), p.value("speed", 0.0), false, 0.0});
    trajectories.push_back(std::move(w));
  }
  return trajectories;
}

void printCheckAnswer(const client::CheckAnswer& a, bool json) {
  const auto& results = a.results;
  const bool scored = a.learned_scores.size() == results.size();
  if (json) {
    // Still an array, one object per trajectory (as before), each with the planner and its
    // learned score (null when the learned scorer did not score it).
    nlohmann::json j = nlohmann::json::array();
    for (size_t i = 0; i < results.size(); ++i) {
      nlohmann::json r = toJson(results[i]);
      r["planner"] = a.planner;
      r["learned_score"] = scored ? nlohmann::json(a.learned_scores[i]) : nlohmann::json(nullptr);
      j.push_back(std::move(r));
    }
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("checked %zu trajectories, planner %s\n", results.size(), plannerText(a.planner).c_str());
  for (size_t i = 0; i < results.size(); ++i) {
    std::string label = "trajectory " + std::to_string(i);
    if (scored) {
      char score[48];
      std::snprintf(score, sizeof score, " (learned score %.3f)", a.learned_scores[i]);
      label += score;
    }
    printTrajectory((label + ":").c_str(), results[i], true);
  }
}

/// occ4d check FILE: the cost and collisions of given trajectories.
void addCheckCommand(CLI::App& app, GlobalOptions& g) {
  auto* check = app.add_subcommand("check", "cost and collisions of trajectories from a JSON file");
  auto file = std::make_shared<std::string>();
  auto cf = std::make_shared<PlanFlags>();
  check
      ->add_option("file", *file,
                   "JSON: [[{\"t\":0.5,\"x\":..,\"y\":..,\"heading\":..}, ...], ...] in the newest ego frame")
      ->required()
      ->check(CLI::ExistingFile);
  addEgoFlags(check, *cf);
  check->callback([&g, file, cf] {
    std::vector<std::vector<client::PlanWaypoint>> trajectories;
    try {
      trajectories = readTrajectories(*file);
    } catch (const std::exception& e) {
      std::cerr << "occ4d check: cannot read " << *file << ": " << e.what() << "\n";
      g.exit_code = 2;
      return;
    }
    withClient(g, [&](client::Client& c) {
      printCheckAnswer(c.check(trajectories, egoOf(*cf), &interruptToken()), g.json);
    });
  });
}

void printRolloutAnswer(const client::RolloutAnswer& a, bool json) {
  if (json) {
    nlohmann::json j;
    j["steps"] = nlohmann::json::array();
    for (const auto& s : a.steps)
      j["steps"].push_back({{"t", s.t},
                            {"pose", {s.x, s.y, s.yaw}},
                            {"forecast_voxels", s.forecast_voxels},
                            {"plan", toJson(s.plan)}});
    j["executed"] = nlohmann::json::array();
    for (const auto& w : a.executed)
      j["executed"].push_back({{"t", w.t}, {"x", w.x}, {"y", w.y}, {"heading", w.heading}});
    j["planner"] = a.planner;
    std::cout << j.dump(2) << "\n";
    return;
  }
  std::printf("rollout of %zu steps, planner %s\n", a.steps.size(), plannerText(a.planner).c_str());
  for (const auto& s : a.steps) {
    std::printf("step t=%.1f s from (%.2f, %.2f) yaw %+.3f, forecast of %u voxels: ", s.t, s.x, s.y, s.yaw,
                s.forecast_voxels);
    printTrajectory("", s.plan, false);
  }
  std::printf("executed:");
  for (const auto& w : a.executed) std::printf(" (%.1f s: %.2f, %.2f)", w.t, w.x, w.y);
  std::printf("\n");
}

/// occ4d rollout: plan, forecast on the plan, plan again, --steps times.
void addRolloutCommand(CLI::App& app, GlobalOptions& g) {
  auto* rollout = app.add_subcommand(
      "rollout", "continuous forecasting and planning: plan, forecast on the plan, plan again");
  auto rf = std::make_shared<PlanFlags>();
  rollout->add_option("--steps", rf->steps, "plan-forecast cycles (0.5 s each)")->check(CLI::Range(1, 20));
  rollout->add_option("--command", rf->command, "left, forward, right, or none")
      ->check(CLI::IsMember({"left", "forward", "right", "none"}));
  rollout->add_option("--horizon", rf->horizon, "future steps each forecast covers (default 4)");
  addEgoFlags(rollout, *rf);
  rollout->callback([&g, rf] {
    if (g.timeout_ms < 30000) g.timeout_ms = 30000;  // a rollout runs the forecaster N times
    withClient(g, [&](client::Client& c) {
      printRolloutAnswer(
          c.rollout(egoOf(*rf), commandOf(rf->command), rf->steps, rf->horizon, &interruptToken()), g.json);
    });
  });
}

}  // namespace

void registerExtraCommands(CLI::App& app, GlobalOptions& g) {
  addPlanCommand(app, g);
  addCheckCommand(app, g);
  addRolloutCommand(app, g);
}

}  // namespace occ4d::cli
