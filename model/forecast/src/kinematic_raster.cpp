#include "kinematic_raster.hpp"

#include <Eigen/Geometry>
#include <cmath>

#include "occ4d/model/classes.hpp"

namespace occ4d::forecast::kinematic {
namespace {

// The present's static voxels resampled onto another grid: every sub-point of a source voxel
// marks its output cell; a cell reached twice keeps the more probable report.
std::vector<VoxelReport> resampledStatic(const ObservedFrame& present, const GridSpec& grid,
                                         const detail::CellMapper& mapper) {
  std::vector<VoxelReport> base;
  base.reserve(present.occupancy.voxels.size());
  detail::DenseIndex& static_pos = detail::DenseIndex::forThread(0, grid.numVoxels());
  detail::ClearOnExit clear_static{static_pos};
  auto addStatic = [&](uint32_t cell, const VoxelReport& v) {
    const uint32_t s = static_pos.get(cell);
    if (s == 0) {
      VoxelReport r = v;
      r.index = cell;
      base.push_back(r);
      static_pos.set(cell, uint32_t(base.size()));
    } else if (v.probability > base[s - 1].probability) {
      base[s - 1].probability = v.probability;
      base[s - 1].cls = v.cls;
      base[s - 1].flow = v.flow;
    }
  };
  const Eigen::Vector3i static_sub = mapper.subdivisions(present.grid.voxel_size, false);
  for (const VoxelReport& v : present.occupancy.voxels) {
    if (!isStaticClass(v.cls)) continue;
    const Eigen::Vector3f c = present.grid.centerOfIndex(v.index);
    for (int a = 0; a < static_sub.x(); ++a)
      for (int b = 0; b < static_sub.y(); ++b)
        for (int e = 0; e < static_sub.z(); ++e) {
          const Eigen::Vector3f off((a + 0.5f) / static_sub.x() - 0.5f, (b + 0.5f) / static_sub.y() - 0.5f,
                                    (e + 0.5f) / static_sub.z() - 0.5f);
          uint32_t cell;
          if (mapper.cellOf(c + off.cwiseProduct(present.grid.voxel_size), cell)) addStatic(cell, v);
        }
  }
  return base;
}

// Adds the source voxels [m.begin, m.end) of `vox` moved by the planar rigid motion (Rm, t).
void splatVoxels(Splatter& splat, const Mover& m, const MovableVoxel* vox, const Eigen::Vector3i& sub,
                 const Eigen::Matrix2f& Rm, const Eigen::Vector2f& t, int32_t tag, float w, float w_nominal,
                 const detail::CellMapper& mapper) {
  for (uint32_t i = m.begin; i < m.end; ++i) {
    const MovableVoxel& v = vox[i];
    const float p = v.probability * w;
    const float pn = v.probability * w_nominal;
    if (sub.x() == 1 && sub.y() == 1 && sub.z() == 1) {
      Eigen::Vector3f q;
      q.head<2>() = Rm * v.p_ego.head<2>() + t;
      q.z() = v.p_ego.z();
      uint32_t cell;
      if (mapper.cellOf(q, cell)) splat.add(cell, p, pn, tag, m.id, v.cls, v.flow);
      continue;
    }
    for (int a = 0; a < sub.x(); ++a)
      for (int b = 0; b < sub.y(); ++b)
        for (int e = 0; e < sub.z(); ++e) {
          const Eigen::Vector3f off((a + 0.5f) / sub.x() - 0.5f, (b + 0.5f) / sub.y() - 0.5f,
                                    (e + 0.5f) / sub.z() - 0.5f);
          const Eigen::Vector3f p_src = v.p_ego + off.cwiseProduct(m.src_voxel_size);
          Eigen::Vector3f q;
          q.head<2>() = Rm * p_src.head<2>() + t;
          q.z() = p_src.z();
          uint32_t cell;
          if (mapper.cellOf(q, cell)) splat.add(cell, p, pn, tag, m.id, v.cls, v.flow);
        }
  }
}

}  // namespace

void spreadSamples(const KinematicParams& prm, double speed, double tau, float out_voxel_xy,
                   std::vector<double>& offsets, std::vector<float>& weights) {
  offsets.assign(1, 0.0);
  weights.assign(1, 1.0f);
  const double sigma = std::hypot(prm.speed_rel_sigma * speed * tau, 0.5 * prm.accel_sigma * tau * tau);
  if (prm.max_spread_samples <= 1 || sigma < 1e-3) return;
  const double half = prm.spread_extent * sigma;
  int n = 1 + 2 * int(std::ceil(half / double(out_voxel_xy)));
  const int cap = prm.max_spread_samples % 2 ? prm.max_spread_samples : prm.max_spread_samples - 1;
  n = std::min(n, cap);
  if (n <= 1) return;
  offsets.resize(size_t(n));
  weights.resize(size_t(n));
  double total = 0.0;
  for (int k = 0; k < n; ++k) {
    const double u = -half + 2.0 * half * k / (n - 1);
    offsets[size_t(k)] = u;
    const double w = std::exp(-0.5 * (u / sigma) * (u / sigma));
    weights[size_t(k)] = float(w);
    total += w;
  }
  for (float& w : weights) w = float(w / total);
}

std::vector<VoxelReport> staticBase(const ObservedFrame& present, const GridSpec& grid,
                                    const detail::CellMapper& mapper) {
  if (!(present.grid == grid)) return resampledStatic(present, grid, mapper);
  std::vector<VoxelReport> base;
  base.reserve(present.occupancy.voxels.size());
  for (const VoxelReport& v : present.occupancy.voxels)
    if (isStaticClass(v.cls)) base.push_back(v);
  return base;
}

PresentObservation::PresentObservation(const ObservedFrame& present, const GridSpec& grid)
    : present_(present),
      grid_(grid),
      masked_(!present.occupancy.coversWholeGrid() &&
              present.occupancy.observed_mask.size() >= size_t((present.grid.numVoxels() + 7) / 8)) {}

bool PresentObservation::observed(uint32_t cell) const {
  if (!masked_) return true;
  const Eigen::Vector3i c = present_.grid.cellOf(grid_.centerOfIndex(cell));
  if (!present_.grid.containsCell(c)) return false;
  return present_.occupancy.observed(present_.grid.linearIndex(c));
}

std::vector<std::vector<Eigen::Vector3d>> nominalCentres(const std::vector<Mover>& movers, uint32_t steps,
                                                         double dt) {
  std::vector<std::vector<Eigen::Vector3d>> centres(movers.size());  // j = -1..f
  for (size_t i = 0; i < movers.size(); ++i)
    for (int j = -1; j <= int(steps); ++j) centres[i].push_back(movers[i].centreAt(j * dt));
  return centres;
}

void splatMover(Splatter& splat, const Mover& m, const MovableVoxel* vox, uint32_t j, double dt,
                const detail::CellMapper& mapper, const KinematicParams& prm) {
  thread_local std::vector<double> offsets;
  thread_local std::vector<float> weights;
  const double tau = j * dt;
  const float out_voxel_xy = std::min(mapper.out.voxel_size.x(), mapper.out.voxel_size.y());
  float factor = m.probability_factor;
  if (!m.motion_known) factor *= std::pow(prm.unknown_motion_decay, float(j));
  if (m.moving && j > 0) {
    spreadSamples(prm, m.speed, tau, out_voxel_xy, offsets, weights);
  } else {
    offsets.assign(1, 0.0);
    weights.assign(1, 1.0f);
  }
  const Eigen::Vector2f c2 = m.centre.head<2>().cast<float>();
  for (size_t k = 0; k < offsets.size(); ++k) {
    PlanarStep step;
    if (m.moving && j > 0) step = ctrvStep(m.heading, m.curvature, std::max(0.0, m.speed * tau + offsets[k]));
    const bool rotated = std::abs(step.yaw) > 0.05;
    const Eigen::Vector3i sub = mapper.subdivisions(m.src_voxel_size, rotated);
    const Eigen::Rotation2Df R(float(step.yaw));
    const Eigen::Matrix2f Rm = R.toRotationMatrix();
    const Eigen::Vector2f t = c2 + step.displacement.cast<float>() - Rm * c2;
    const int32_t tag = int32_t(m.id) * 64 + int32_t(k);
    const float w = weights[k] * factor;
    const float w_nominal =
        offsets[k] == 0.0 ? factor * std::pow(prm.nominal_confidence, float(m.moving ? j : 0)) : 0.0f;
    splatVoxels(splat, m, vox, sub, Rm, t, tag, w, w_nominal, mapper);
  }
}

void emitStep(ForecastStep& fs, uint32_t j, const std::vector<VoxelReport>& base, Splatter& splat,
              const std::vector<Mover>& movers, const std::vector<std::vector<Eigen::Vector3d>>& centres,
              const PresentObservation& present, float free_p, const GridSpec& grid,
              const KinematicParams& prm) {
  fs.j = j;
  fs.occupancy.free_probability = free_p;
  std::vector<VoxelReport>& voxels = fs.occupancy.voxels;
  voxels.reserve(base.size() + splat.slots().size());
  // A cell both static and rolled-out keeps the more probable report. The bit set of this
  // step's rolled-out cells stays in cache, so the pass over the static base is a plain copy.
  std::vector<Slot>& slots = splat.slots();
  for (const VoxelReport& v : base) {
    if (splat.has(v.index)) {
      Slot& s = slots[splat.slotOf(v.index)];
      if (s.probability() > v.probability) continue;
      s.suppressed = true;
    }
    voxels.push_back(v);
  }
  for (const Slot& s : slots) {
    const float p = s.probability();
    if (p <= free_p || s.suppressed) continue;
    const Mover& m = movers[size_t(s.mover)];
    // Step 0 is the present: an object carried forward from an earlier frame is not drawn
    // where the present frame looked and saw nothing of it.
    if (j == 0 && !m.seen_at_present && prm.carried_forward_at_present_only_unobserved &&
        present.observed(s.cell))
      continue;
    VoxelReport r;
    r.index = s.cell;
    r.cls = s.cls;
    r.probability = p;
    if (j == 0 && m.seen_at_present) {
      r.flow = s.flow;  // the present observation, re-emitted
    } else {
      // Backward centripetal flow (docs/DESIGN.md "Grid and classes"): from this voxel at step j to
      // its instance's centre at step j - 1.
      r.flow = (centres[size_t(s.mover)][j] - grid.centerOfIndex(s.cell).cast<double>()).cast<float>();
    }
    voxels.push_back(r);
  }
}

std::vector<InstanceForecast> instanceForecasts(const std::vector<Mover>& movers,
                                                const std::vector<std::vector<Eigen::Vector3d>>& centres) {
  std::vector<InstanceForecast> out;
  out.reserve(movers.size());
  for (size_t i = 0; i < movers.size(); ++i) {
    const Mover& m = movers[i];
    InstanceForecast f;
    f.id = m.id;
    f.cls = m.cls;
    f.centre_ego = m.centre;
    f.velocity_ego = m.moving ? m.velocity : Eigen::Vector2d::Zero();
    f.yaw_rate = m.moving ? m.yaw_rate : 0.0;
    f.observed_frames = m.observed_frames;
    f.seen_at_present = m.seen_at_present;
    f.future_centres_ego.assign(centres[i].begin() + 1, centres[i].end());
    out.push_back(std::move(f));
  }
  return out;
}

}  // namespace occ4d::forecast::kinematic
