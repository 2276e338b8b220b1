// occ4d-forecast-eval: runs a forecaster (model/forecast) on the observed history of simulated
// sequences and writes its predictions in the sequence format, so that occ4d-eval scores them
// against the ground truth; with --score it also scores them here (occ4d_evaluation).
//
//   occ4d-sim -o /tmp/set -n 50 --seed 7
//   occ4d-forecast-eval --gt /tmp/set -m kinematic -m static -o /tmp/pred --score
//   occ4d-eval -g /tmp/set -p /tmp/pred/kinematic -p /tmp/pred/static
//
// Input per sequence: the observed frames t = -h..0 (what perception reports: occlusion, dropout,
// flow noise) and, as the action condition, the ego's ground-truth per-step displacements (as in
// Drive-OccWorld's action-conditioned rows). Output: frames t = 0..f in the present ego frame:
//   semantics  = forecast voxels with P >= --threshold (fine-grained task),
//   segmentation/flow = movable voxels with P >= --threshold, with their P (VPQ's NMS uses it).

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <memory>

#include "evaluation.hpp"
#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/forecast/instances.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/sim/sequence.hpp"
#include "occ4d/sim/sequence_io.hpp"
#include "occ4d/tools/learned_model_file.hpp"

namespace fs = std::filesystem;
using namespace occ4d;

namespace {

struct Options {
  float threshold = 0.5f;
  bool use_action = true;
  bool inflate = false;
};

sim::SequenceData toPrediction(const sim::SequenceData& gt, const forecast::ForecastResult& r,
                               const Options& opt) {
  sim::SequenceData p;
  p.name = gt.name;
  p.seed = gt.seed;
  p.index = gt.index;
  p.layout = gt.layout;
  p.grid = gt.grid;
  p.dt = gt.dt;
  p.history = gt.history;
  p.future = gt.future;
  p.T_world_present = gt.T_world_present;
  p.command = gt.command;
  p.observation = gt.observation;
  const Eigen::Isometry3d T_present_world = gt.T_world_present.inverse();
  for (const ForecastStep& step : r.frame.steps) {
    sim::FrameData f;
    f.t = int(step.j);
    f.stamp = step.j * gt.dt;
    f.T_world_ego = step.j < r.T_world_ego_future.size() ? r.T_world_ego_future[step.j] : gt.T_world_present;
    f.has_instances = false;
    std::vector<const VoxelReport*> kept;
    for (const VoxelReport& v : step.occupancy.voxels)
      if (v.probability >= opt.threshold) kept.push_back(&v);
    std::sort(kept.begin(), kept.end(),
              [](const VoxelReport* a, const VoxelReport* b) { return a->index < b->index; });
    for (const VoxelReport* v : kept) {
      f.semantics.push_back({v->index, v->cls});
      if (!isMovableClass(v->cls) || opt.inflate) continue;
      f.movable.push_back({v->index, v->cls, 0u, v->flow});
      f.movable_probability.push_back(v->probability);
    }
    if (opt.inflate) {
      // The inflated GMO task labels every voxel inside an object's box; fill each predicted
      // instance's oriented box (the same post-processing for every method).
      ObservedFrame occupied;
      occupied.grid = gt.grid;
      for (const VoxelReport* v : kept)
        if (isMovableClass(v->cls)) occupied.occupancy.voxels.push_back(*v);
      std::vector<VoxelReport> boxes = forecast::fillInstanceBoxes(occupied, {});
      std::sort(boxes.begin(), boxes.end(),
                [](const VoxelReport& a, const VoxelReport& b) { return a.index < b.index; });
      for (const VoxelReport& v : boxes) {
        f.movable.push_back({v.index, v.cls, 0u, v.flow});
        f.movable_probability.push_back(v.probability);
      }
    }
    p.frames.push_back(std::move(f));
  }
  // The ego positions the action implies, for the file format (not a planner's output).
  for (size_t j = 1; j < r.T_world_ego_future.size(); ++j) {
    const Eigen::Isometry3d T = T_present_world * r.T_world_ego_future[j];
    p.ego_trajectory.push_back(T.translation().head<2>());
    p.ego_yaw.push_back(std::atan2(T.linear()(1, 0), T.linear()(0, 0)));
  }
  p.planned_trajectory = p.ego_trajectory;
  p.actions = gt.actions;
  return p;
}

StatusOr<sim::SequenceData> runOne(const forecast::Forecaster& fc, const sim::SequenceData& gt,
                                   const Options& opt) {
  std::vector<ObservedFrame> history;
  for (int t = -gt.history; t <= 0; ++t) history.push_back(sim::toObservedFrame(gt, t));
  ActionCondition action;
  if (opt.use_action)
    for (const sim::EgoAction& a : gt.actions) action.trajectory.push_back(a.delta);
  forecast::ForecastResult r;
  const forecast::Status st =
      fc.forecast(history, action, forecast::Horizon{uint32_t(gt.future), gt.dt}, gt.grid, r);
  if (!st.ok()) return Status::error(gt.name + ": " + st.message);
  return toPrediction(gt, r, opt);
}

// The forecasters named by `methods` (after --learned-model, if given); empty after saying why not.
std::vector<std::unique_ptr<forecast::Forecaster>> makeForecasters(const std::vector<std::string>& methods,
                                                                   const std::string& learned_model) {
  if (!learned_model.empty()) {
    if (const Status st = tools::installLearnedModelFile(learned_model); !st.ok()) {
      std::cerr << "occ4d-forecast-eval: --learned-model " << learned_model << ": " << st.message << "\n";
      return {};
    }
  }
  std::vector<std::unique_ptr<forecast::Forecaster>> forecasters;
  for (const std::string& m : methods) {
    auto fc = forecast::makeForecaster(m);
    if (!fc.ok()) {
      std::cerr << "occ4d-forecast-eval: " << fc.status().message << "\n";
      return {};
    }
    forecasters.push_back(std::move(fc).value());
  }
  return forecasters;
}

void printScores(const std::vector<eval::MethodEvaluation>& evals, int count, const std::string& grid_name,
                 int future) {
  auto pct = [](double v) {
    return std::isnan(v) ? std::string("-") : std::to_string(100.0 * v).substr(0, 5);
  };
  std::printf("%d sequences, %s grid, f = %d\n", count, grid_name.c_str(), future);
  std::printf("%-20s | %-26s | %7s | %-26s | %-26s\n", "", "inflated GMO (IoU %)", "", "fine GMO (IoU %)",
              "fine GMO+GSO mean (IoU %)");
  std::printf("%-20s | %8s %8s %8s | %7s | %8s %8s %8s | %8s %8s %8s\n", "method", "mIoU_c", "mIoU_f",
              "~mIoU_f", "VPQ_f", "IoU_c", "IoU_f", "~IoU_f", "mIoU_c", "mIoU_f", "~mIoU_f");
  for (const auto& e : evals) {
    const eval::MethodReport r = e.report();
    std::printf("%-20s | %8s %8s %8s | %7s | %8s %8s %8s | %8s %8s %8s\n", r.name.c_str(),
                pct(r.inflated.miou_present).c_str(), pct(r.inflated.miou_future).c_str(),
                pct(r.inflated.miou_future_weighted).c_str(), pct(r.vpq).c_str(),
                pct(r.fine_gmo_gso.iou_present[1]).c_str(), pct(r.fine_gmo_gso.iou_future[1]).c_str(),
                pct(r.fine_gmo_gso.iou_weighted[1]).c_str(), pct(r.fine_gmo_gso.miou_present).c_str(),
                pct(r.fine_gmo_gso.miou_future).c_str(), pct(r.fine_gmo_gso.miou_future_weighted).c_str());
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"occ4d-forecast-eval: a forecaster's predictions on a simulated set, in the sequence format"};
  std::string gt_dir, out_dir, grid_name = "coarse";
  std::vector<std::string> methods;
  int generate = 0;
  uint64_t seed = 1;
  bool score = false, no_action = false, perfect_observation = false;
  Options opt;
  app.add_option("-g,--gt", gt_dir, "ground-truth set written by occ4d-sim");
  app.add_option("--generate", generate,
                 "instead of --gt: generate this many sequences in memory (occ4d_sim)")
      ->check(CLI::Range(1, 100000));
  app.add_option("--seed", seed, "seed of a generated set")->capture_default_str();
  app.add_option("--grid", grid_name, "grid of a generated set: coarse or fine")
      ->check(CLI::IsMember({"coarse", "fine"}))
      ->capture_default_str();
  app.add_flag("--no-observation-noise", perfect_observation,
               "generated set: observations are the ground truth (no occlusion, dropout, noise)");
  std::string sensor = "voxel";
  app.add_option(
         "--sensor", sensor,
         "generated set: the observation's sensor, as occ4d-sim --sensor (voxel, nuscenes32, pandar64, "
         "nuscenes32-rays, pandar64-rays)")
      ->check(CLI::IsMember(sim::sensorNames()))
      ->capture_default_str();
  std::string traffic = "default";
  app.add_option("--traffic", traffic,
                 "generated set: traffic mix, as occ4d-sim --traffic (default, real-span)")
      ->check(CLI::IsMember({"default", "real-span"}))
      ->capture_default_str();
  app.add_option("-m,--method", methods, "forecaster(s) by name (default: kinematic and static)");
  std::string learned_model;
  app.add_option("--learned-model", learned_model,
                 "ONNX model (e.g. one model/learned/train.py wrote) for -m learned / learned-net, "
                 "instead of the built-in one");
  app.add_option("-o,--out", out_dir, "write predictions to OUT/<method>/<sequence>/");
  app.add_option("--threshold", opt.threshold, "P(occupied) at which a forecast voxel counts as occupied")
      ->capture_default_str();
  app.add_flag("--inflate", opt.inflate,
               "segmentation = each predicted instance's box filled (Cam4DOcc inflated GMO)");
  app.add_flag("--no-action", no_action,
               "forecast without the ground-truth ego displacements as action condition");
  app.add_flag("--score", score, "score here with occ4d_evaluation (mIoU_c, mIoU_f, weighted mIoU_f, VPQ_f)");
  CLI11_PARSE(app, argc, argv);
  opt.use_action = !no_action;
  if (methods.empty()) methods = {"kinematic", "static"};
  if (gt_dir.empty() == (generate == 0)) {
    std::cerr << "occ4d-forecast-eval: give exactly one of --gt DIR or --generate N\n";
    return 2;
  }
  if (out_dir.empty() && !score) {
    std::cerr << "occ4d-forecast-eval: nothing to do: give --out DIR and/or --score\n";
    return 2;
  }
  const std::vector<std::unique_ptr<forecast::Forecaster>> forecasters =
      makeForecasters(methods, learned_model);
  if (forecasters.empty()) return 2;

  std::vector<std::string> names;
  if (!gt_dir.empty()) {
    StatusOr<std::vector<std::string>> listed = sim::listSequences(gt_dir);
    if (!listed.ok()) {
      std::cerr << "occ4d-forecast-eval: no sequences in " << gt_dir << ": " << listed.status().message
                << "\n";
      return 1;
    }
    names = *std::move(listed);
  }
  const int count = gt_dir.empty() ? generate : int(names.size());
  sim::SequenceParams params;
  params.grid = grid_name == "fine" ? GridSpec::fine() : GridSpec::coarse();
  if (perfect_observation) params.observation.enabled = false;
  params.observation.sensor = *sim::sensorFromName(sensor);
  params.scene.traffic = *sim::trafficFromName(traffic);

  std::vector<eval::MethodEvaluation> evals;
  for (const std::string& m : methods) evals.emplace_back(m);
  evals.emplace_back("static(gt present)");  // occ4d-eval's built-in floor: ground truth, not observations
  evals.emplace_back("oracle");
  for (int i = 0; i < count; ++i) {
    sim::SequenceData gt;
    if (gt_dir.empty()) {
      gt = sim::generateSequence(params, seed, uint64_t(i));
    } else {
      StatusOr<sim::SequenceData> read = sim::readSequence((fs::path(gt_dir) / names[size_t(i)]).string());
      if (!read.ok()) {
        std::cerr << "occ4d-forecast-eval: " << read.status().message << "\n";
        return 1;
      }
      gt = *std::move(read);
    }
    for (size_t k = 0; k < forecasters.size(); ++k) {
      StatusOr<sim::SequenceData> predicted = runOne(*forecasters[k], gt, opt);
      if (!predicted.ok()) {
        std::cerr << "occ4d-forecast-eval: " << methods[k] << ": " << predicted.status().message << "\n";
        return 1;
      }
      const sim::SequenceData pred = *std::move(predicted);
      if (!out_dir.empty()) {
        if (const Status st = sim::writeSequence(pred, (fs::path(out_dir) / methods[k] / gt.name).string());
            !st.ok()) {
          std::cerr << "occ4d-forecast-eval: " << st.message << "\n";
          return 1;
        }
      }
      if (score) {
        if (const Status st = evals[k].add(gt, pred); !st.ok()) {
          std::cerr << "occ4d-forecast-eval: scoring " << methods[k] << ": " << st.message << "\n";
          return 1;
        }
      }
    }
    if (score) {
      const size_t n = forecasters.size();
      Status st = evals[n].add(gt, eval::makeBaseline(gt, eval::Baseline::kStatic));
      if (st.ok()) st = evals[n + 1].add(gt, eval::makeBaseline(gt, eval::Baseline::kOracle));
      if (!st.ok()) {
        std::cerr << "occ4d-forecast-eval: scoring baselines: " << st.message << "\n";
        return 1;
      }
    }
    std::fprintf(stderr, "\rocc4d-forecast-eval: %d/%d", i + 1, count);
  }
  std::fprintf(stderr, "\n");
  if (score) printScores(evals, count, grid_name, params.future);
  return 0;
}
