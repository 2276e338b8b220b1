// occ4d-eval: scores forecasts against ground truth with the paper's metrics and prints tables laid
// out like Drive-OccWorld's Table 1 (inflated / fine-grained GMO, VPQ_f), Table 2 (GMO and GSO)
// and Table 4 (planning L2 and collision, NoAvg and TemAvg). Built-in baselines: static, oracle.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "evaluation.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/sim/progress.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using nlohmann::ordered_json;

namespace {

struct Method {
  std::string name;
  std::string dir;  // empty for a baseline
  eval::Baseline baseline = eval::Baseline::kStatic;
};

std::string pct(double v) {
  if (std::isnan(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof(b), "%.1f", 100.0 * v);
  return b;
}
std::string num(double v, const char* fmt = "%.2f") {
  if (std::isnan(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof(b), fmt, v);
  return b;
}
ordered_json jnum(double v) { return std::isnan(v) ? ordered_json(nullptr) : ordered_json(v); }

void printRow(std::ostream& os, const std::vector<std::string>& cells, const std::vector<int>& widths) {
  for (size_t i = 0; i < cells.size(); ++i) {
    const int w = widths[std::min(i, widths.size() - 1)];
    std::string c = cells[i];
    if (int(c.size()) < w)
      c = (i == 0 ? c + std::string(size_t(w) - c.size(), ' ') : std::string(size_t(w) - c.size(), ' ') + c);
    os << c << (i + 1 < cells.size() ? "  " : "\n");
  }
}

std::string horizonLabel(const eval::MethodReport& r) {
  std::ostringstream s;
  s << r.future_steps * r.dt;
  return s.str() + " s";
}

void printTables(std::ostream& os, const std::vector<eval::MethodReport>& reports) {
  if (reports.empty()) return;
  const std::string h = horizonLabel(reports[0]);
  size_t name_w = 6;
  for (const auto& r : reports) name_w = std::max(name_w, r.name.size());
  const int nw = int(name_w);

  os << "Table 1 - Inflated GMO and flow forecasting | Fine-grained GMO forecasting (IoU %, VPQ %)\n";
  printRow(os,
           {"Method", "mIoU_c", "mIoU_f(" + h + ")", "~mIoU_f", "VPQ_f", "|", "mIoU_c", "mIoU_f(" + h + ")",
            "~mIoU_f"},
           {nw, 7, 13, 8, 6, 1, 7, 13, 8});
  for (const auto& r : reports)
    printRow(os,
             {r.name, pct(r.inflated.miou_present), pct(r.inflated.miou_future),
              pct(r.inflated.miou_future_weighted), pct(r.vpq), "|", pct(r.fine_gmo_gso.iou_present[1]),
              pct(r.fine_gmo_gso.iou_future[1]), pct(r.fine_gmo_gso.iou_weighted[1])},
             {nw, 7, 13, 8, 6, 1, 7, 13, 8});
  os << "\nTable 2 - Fine-grained GMO and GSO forecasting (IoU %)\n";
  printRow(os, {"Method", "c:GMO", "c:GSO", "c:mean", "|", "f:GMO", "f:GSO", "f:mean", "|", "~f:GMO"},
           {nw, 6, 6, 6, 1, 6, 6, 6, 1, 6});
  for (const auto& r : reports)
    printRow(os,
             {r.name, pct(r.fine_gmo_gso.iou_present[1]), pct(r.fine_gmo_gso.iou_present[2]),
              pct(r.fine_gmo_gso.miou_present), "|", pct(r.fine_gmo_gso.iou_future[1]),
              pct(r.fine_gmo_gso.iou_future[2]), pct(r.fine_gmo_gso.miou_future), "|",
              pct(r.fine_gmo_gso.iou_weighted[1])},
             {nw, 6, 6, 6, 1, 6, 6, 6, 1, 6});
  os << "  (c: present t=0; f: future steps pooled up to " << h << "; ~f: weighted mIoU_f, eq. 3)\n";
  for (const char* proto : {"NoAvg", "TemAvg"}) {
    const bool tem = std::string(proto) == "TemAvg";
    os << "\nTable 4 - Planning, " << proto << " protocol (L2 m, collision %)\n";
    printRow(os, {"Method", "L2 1s", "2s", "3s", "Avg", "|", "Col 1s", "2s", "3s", "Avg"},
             {nw, 6, 5, 5, 5, 1, 6, 5, 5, 5});
    for (const auto& r : reports) {
      const auto& l2 = tem ? r.planning.l2_temavg : r.planning.l2_noavg;
      const auto& co = tem ? r.planning.collision_temavg : r.planning.collision_noavg;
      printRow(os,
               {r.name, num(l2.at1), num(l2.at2), num(l2.at3), num(l2.average()), "|", num(100 * co.at1),
                num(100 * co.at2), num(100 * co.at3), num(100 * co.average())},
               {nw, 6, 5, 5, 5, 1, 6, 5, 5, 5});
    }
  }
  os << "\n";
  for (const auto& r : reports)
    os << r.name << ": " << r.sequences << " sequences; VPQ over " << r.vpq_samples << " (" << r.vpq_skipped
       << " without instances), TP " << r.vpq_totals.tp << " FP " << r.vpq_totals.fp << " FN "
       << r.vpq_totals.fn
       << "; collision steps excluded (ground truth collides): " << r.planning.excluded_steps << "\n";
}

ordered_json scoresJson(const metrics::OccupancyScores& s, const std::vector<std::string>& names) {
  ordered_json j;
  j["miou_c"] = jnum(s.miou_present);
  j["miou_f"] = jnum(s.miou_future);
  j["miou_f_weighted"] = jnum(s.miou_future_weighted);
  ordered_json per = ordered_json::object();
  for (size_t c = 1; c < names.size() && c < s.iou_present.size(); ++c)
    per[names[c]] = {{"iou_c", jnum(s.iou_present[c])},
                     {"iou_f", jnum(s.iou_future[c])},
                     {"iou_f_weighted", jnum(s.iou_weighted[c])}};
  j["per_class"] = per;
  ordered_json steps = ordered_json::array();
  for (double v : s.miou_per_step) steps.push_back(jnum(v));
  j["miou_per_step"] = steps;
  return j;
}

ordered_json horizonJson(const metrics::HorizonValues& h) {
  return {{"1s", jnum(h.at1)}, {"2s", jnum(h.at2)}, {"3s", jnum(h.at3)}, {"avg", jnum(h.average())}};
}

ordered_json reportJson(const eval::MethodReport& r) {
  std::vector<std::string> sem_names;
  for (int c = 0; c < kNumClasses; ++c) sem_names.emplace_back(className(c));
  ordered_json j;
  j["method"] = r.name;
  j["sequences"] = r.sequences;
  j["future_steps"] = r.future_steps;
  j["dt"] = r.dt;
  j["inflated_gmo"] = scoresJson(r.inflated, {"free", "gmo"});
  j["inflated_gmo"]["vpq_f"] = jnum(r.vpq);
  j["inflated_gmo"]["vpq_samples"] = r.vpq_samples;
  j["inflated_gmo"]["vpq_tp"] = r.vpq_totals.tp;
  j["inflated_gmo"]["vpq_fp"] = r.vpq_totals.fp;
  j["inflated_gmo"]["vpq_fn"] = r.vpq_totals.fn;
  j["fine_gmo_gso"] = scoresJson(r.fine_gmo_gso, {"free", "gmo", "gso"});
  j["fine_semantic"] = scoresJson(r.fine_semantic, sem_names);
  ordered_json p;
  p["l2_noavg"] = horizonJson(r.planning.l2_noavg);
  p["l2_temavg"] = horizonJson(r.planning.l2_temavg);
  p["collision_noavg"] = horizonJson(r.planning.collision_noavg);
  p["collision_temavg"] = horizonJson(r.planning.collision_temavg);
  p["collision_cumulative"] = horizonJson(r.planning.collision_cumulative);
  p["excluded_steps"] = r.planning.excluded_steps;
  j["planning"] = p;
  return j;
}

ordered_json confusionJson(const metrics::ForecastConfusion& fc, const std::vector<std::string>& names) {
  ordered_json j;
  j["classes"] = names;
  j["rows"] = "ground truth";
  j["columns"] = "prediction";
  ordered_json steps = ordered_json::array();
  for (int t = 0; t < fc.numSteps(); ++t) {
    ordered_json m = ordered_json::array();
    const auto& cm = fc.step(t);
    for (int g = 0; g < cm.numClasses(); ++g) {
      ordered_json row = ordered_json::array();
      for (int p = 0; p < cm.numClasses(); ++p) row.push_back(cm.at(g, p));
      m.push_back(row);
    }
    steps.push_back({{"t", t}, {"matrix", m}});
  }
  j["steps"] = steps;
  return j;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"occ4d-eval: the paper's forecasting and planning metrics over a sequence set"};
  std::string gt_dir, confusion_dir;
  std::vector<std::string> pred_dirs, pred_names, baselines;
  bool json = false, quiet = false;
  eval::EvalSettings settings;
  app.add_option("-g,--gt", gt_dir, "ground-truth set (occ4d-sim output)")->required();
  app.add_option("-p,--pred", pred_dirs, "prediction set(s), same layout and sequence names as --gt");
  app.add_option("--name", pred_names, "row name for each --pred (default: its directory name)");
  app.add_option("-b,--baseline", baselines,
                 "built-in methods: static, oracle (default: both when no --pred)")
      ->check(CLI::IsMember({"static", "oracle"}));
  app.add_flag("--json", json, "print one JSON document instead of the tables");
  app.add_option("--confusion-out", confusion_dir,
                 "also write each method's per-step confusion matrices (JSON) here");
  app.add_option("--vpq-iou", settings.vpq.iou_threshold, "IoU a VPQ match must exceed")
      ->capture_default_str();
  app.add_option("--vpq-kernel", settings.vpq.nms_kernel, "NMS kernel (voxels, odd)")->capture_default_str();
  app.add_option("--vpq-merge", settings.vpq.merge_distance, "centres closer than this (m) are merged")
      ->capture_default_str();
  app.add_flag("-q,--quiet", quiet, "no progress bar");
  CLI11_PARSE(app, argc, argv);

  if (const Status st = settings.vpq.isValid(); !st.ok()) {
    std::cerr << "occ4d-eval: " << st.message << "\n";
    return 2;
  }
  if (!pred_names.empty() && pred_names.size() != pred_dirs.size()) {
    std::cerr << "occ4d-eval: give one --name per --pred (" << pred_dirs.size() << " --pred, "
              << pred_names.size() << " --name)\n";
    return 2;
  }
  std::vector<Method> methods;
  if (pred_dirs.empty() && baselines.empty()) baselines = {"static", "oracle"};
  for (const std::string& b : baselines)
    methods.push_back({b, "", b == "oracle" ? eval::Baseline::kOracle : eval::Baseline::kStatic});
  for (size_t i = 0; i < pred_dirs.size(); ++i) {
    if (!fs::is_directory(pred_dirs[i])) {
      std::cerr << "occ4d-eval: --pred " << pred_dirs[i] << " is not a directory\n";
      return 2;
    }
    methods.push_back(
        {pred_names.empty() ? fs::path(pred_dirs[i]).lexically_normal().filename().string() : pred_names[i],
         pred_dirs[i], eval::Baseline::kStatic});
  }
  const StatusOr<std::vector<std::string>> listed = sim::listSequences(gt_dir);
  if (!listed.ok()) {
    std::cerr << "occ4d-eval: " << listed.status().message << "\n";
    return 2;
  }
  const std::vector<std::string>& seqs = *listed;
  std::vector<eval::MethodEvaluation> evals;
  for (const Method& m : methods) evals.emplace_back(m.name, settings);

  sim::ProgressBar bar("occ4d-eval", seqs.size(), !quiet);
  sim::ReadOptions gt_opts;
  gt_opts.load_observed = false;
  sim::ReadOptions pred_opts = gt_opts;
  pred_opts.require_instances = false;
  for (size_t i = 0; i < seqs.size(); ++i) {
    StatusOr<sim::SequenceData> read_gt = sim::readSequence((fs::path(gt_dir) / seqs[i]).string(), gt_opts);
    if (!read_gt.ok()) {
      bar.finish();
      std::cerr << "occ4d-eval: ground truth: " << read_gt.status().message << "\n";
      return 1;
    }
    const sim::SequenceData gt = *std::move(read_gt);
    for (size_t k = 0; k < methods.size(); ++k) {
      sim::SequenceData pred;
      if (methods[k].dir.empty()) {
        pred = eval::makeBaseline(gt, methods[k].baseline);
      } else {
        StatusOr<sim::SequenceData> read =
            sim::readSequence((fs::path(methods[k].dir) / seqs[i]).string(), pred_opts);
        if (!read.ok()) {
          bar.finish();
          std::cerr << "occ4d-eval: prediction " << methods[k].name << ": " << read.status().message << "\n";
          return 1;
        }
        pred = *std::move(read);
      }
      if (const Status st = evals[k].add(gt, pred); !st.ok()) {
        bar.finish();
        std::cerr << "occ4d-eval: " << methods[k].name << ": " << st.message << "\n";
        return 1;
      }
    }
    bar.update(i + 1);
  }
  bar.finish();

  std::vector<eval::MethodReport> reports;
  for (const auto& e : evals) reports.push_back(e.report());
  if (!confusion_dir.empty()) {
    std::error_code ec;
    fs::create_directories(confusion_dir, ec);
    std::vector<std::string> sem_names;
    for (int c = 0; c < kNumClasses; ++c) sem_names.emplace_back(className(c));
    for (const auto& r : reports) {
      ordered_json j;
      j["method"] = r.name;
      j["fine_semantic"] = confusionJson(r.fine_confusion, sem_names);
      j["inflated_gmo"] = confusionJson(r.inflated_confusion, {"free", "gmo"});
      const fs::path path = fs::path(confusion_dir) / (r.name + "_confusion.json");
      std::ofstream out(path);
      out << j.dump(1) << "\n";
      if (!out) {
        std::cerr << "occ4d-eval: cannot write " << path << "\n";
        return 1;
      }
    }
  }
  if (json) {
    ordered_json j;
    j["gt"] = gt_dir;
    j["methods"] = ordered_json::array();
    for (const auto& r : reports) j["methods"].push_back(reportJson(r));
    std::cout << j.dump(1) << "\n";
  } else {
    printTables(std::cout, reports);
  }
  return 0;
}
