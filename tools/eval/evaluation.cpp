#include "evaluation.hpp"

#include <map>

#include "occ4d/model/classes.hpp"

namespace occ4d::eval {

using namespace occ4d::metrics;
using sim::FrameData;
using sim::SequenceData;

SequenceData makeBaseline(const SequenceData& gt, Baseline baseline) {
  SequenceData p;
  p.name = gt.name;
  p.grid = gt.grid;
  p.dt = gt.dt;
  p.history = gt.history;
  p.future = gt.future;
  p.T_world_present = gt.T_world_present;
  if (baseline == Baseline::kOracle) {
    for (const FrameData& f : gt.frames)
      if (f.t >= 0) p.frames.push_back(f);
    p.planned_trajectory = gt.ego_trajectory;
    return p;
  }
  const FrameData* present = gt.frameAt(0);
  if (!present) return p;
  // Each instance's own centre at the present: a still object's backward flow points there.
  std::map<uint32_t, std::pair<Eigen::Vector3d, int>> centre;
  for (const sim::MovableLabel& m : present->movable) {
    auto& c = centre[m.instance];
    if (c.second == 0) c.first.setZero();
    c.first += gt.grid.centerOfIndex(m.index).cast<double>();
    ++c.second;
  }
  for (int j = 0; j <= gt.future; ++j) {
    FrameData f = *present;
    f.t = j;
    f.stamp = j * gt.dt;
    if (j > 0)
      for (sim::MovableLabel& m : f.movable) {
        const auto& c = centre[m.instance];
        m.flow = (c.first / c.second).cast<float>() - gt.grid.centerOfIndex(m.index);
      }
    p.frames.push_back(std::move(f));
  }
  p.planned_trajectory = std::vector<Eigen::Vector2d>(size_t(gt.future), Eigen::Vector2d::Zero());
  return p;
}

MethodEvaluation::MethodEvaluation(std::string name, EvalSettings settings)
    : name_(std::move(name)), settings_(settings), vpq_(settings.vpq) {}

namespace {

SparseLabels fineLabels(const FrameData& f) {
  SparseLabels out;
  out.reserve(f.semantics.size());
  for (const sim::SemanticVoxel& v : f.semantics) out.push_back({v.index, v.label});
  return out;
}

SparseLabels inflatedLabels(const FrameData& f) {
  SparseLabels out;
  out.reserve(f.movable.size());
  for (const sim::MovableLabel& m : f.movable)
    if (isMovableClass(m.cls)) out.push_back({m.index, 1});
  return out;
}

}  // namespace

Status MethodEvaluation::add(const SequenceData& gt, const SequenceData& pred) {
  auto fail = [&](const std::string& m) { return Status::error(gt.name + ": " + m); };
  if (pred.grid != gt.grid) return fail("the prediction's grid differs from the ground truth's");
  if (future_ < 0) {
    future_ = gt.future;
    dt_ = gt.dt;
    fine_ = ForecastConfusion(kNumClasses, future_ + 1);
    inflated_ = ForecastConfusion(2, future_ + 1);
    planning_ = PlanningAccumulator(dt_, settings_.footprint);
  } else if (gt.future != future_ || std::abs(gt.dt - dt_) > 1e-9) {
    return fail("every sequence of a set must have the same future length and dt");
  }
  const int64_t n = gt.grid.numVoxels();
  std::vector<std::vector<InstanceVoxel>> gt_inst;
  std::vector<std::vector<MovableVoxel>> pred_mov;
  std::vector<BevOccupancy> bev;
  for (int j = 0; j <= future_; ++j) {
    const FrameData* g = gt.frameAt(j);
    const FrameData* p = pred.frameAt(j);
    if (!g) return fail("ground truth has no frame t = " + std::to_string(j));
    if (!p) return fail("prediction has no frame t = " + std::to_string(j));
    if (Status st = fine_.add(j, fineLabels(*g), fineLabels(*p), n); !st.ok()) return fail(st.message);
    if (Status st = inflated_.add(j, inflatedLabels(*g), inflatedLabels(*p), n); !st.ok())
      return fail(st.message);
    std::vector<InstanceVoxel> gi;
    std::vector<uint32_t> occupied;
    for (const sim::MovableLabel& m : g->movable) {
      if (m.instance) gi.push_back({m.index, m.instance});
      occupied.push_back(m.index);
    }
    gt_inst.push_back(std::move(gi));
    std::vector<MovableVoxel> pm;
    for (size_t k = 0; k < p->movable.size(); ++k) {
      const sim::MovableLabel& m = p->movable[k];
      if (!isMovableClass(m.cls)) continue;
      pm.push_back({m.index, p->movable_probability.empty() ? 1.0f : p->movable_probability[k], m.flow});
    }
    pred_mov.push_back(std::move(pm));
    if (j >= 1) bev.push_back(bevFromVoxels(gt.grid, occupied));
  }
  vpq_.addSample(gt.grid, gt_inst, pred_mov);
  const std::vector<Eigen::Vector2d>& plan =
      pred.planned_trajectory ? *pred.planned_trajectory : pred.ego_trajectory;
  if (int(gt.ego_trajectory.size()) != future_)
    return fail("ground truth needs one ego_trajectory waypoint per future step");
  if (int(plan.size()) != future_)
    return fail("the prediction's planned_trajectory (or ego_trajectory) needs " + std::to_string(future_) +
                " waypoints, has " + std::to_string(plan.size()));
  if (Status st = planning_.add(plan, gt.ego_trajectory, bev); !st.ok()) return fail(st.message);
  ++sequences_;
  return Status::success();
  ;
}

MethodReport MethodEvaluation::report() const {
  MethodReport r;
  r.name = name_;
  r.sequences = sequences_;
  r.future_steps = future_;
  r.dt = dt_;
  if (sequences_ == 0) return r;
  r.fine_confusion = fine_;
  r.inflated_confusion = inflated_;
  r.inflated = scoreForecast(inflated_, future_);
  r.fine_gmo_gso = scoreForecast(fine_.remapped(gmoGsoMapping(), 3), future_);
  r.fine_semantic = scoreForecast(fine_, future_);
  r.vpq = vpq_.vpq();
  r.vpq_samples = vpq_.samplesScored();
  r.vpq_skipped = vpq_.samplesSkipped();
  r.vpq_totals = vpq_.totals();
  r.planning = planning_.scores();
  return r;
}

}  // namespace occ4d::eval
