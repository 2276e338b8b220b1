#pragma once
// Internal, the kinematic forecaster's last step: the present's static base and the movers rolled
// out along their CTRV paths, rasterised onto the output grid step by step (a mover's probability
// spread over its position uncertainty), then the two merged into each step's voxels.

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <vector>

#include "dense_index.hpp"
#include "kinematic_movers.hpp"
#include "occ4d/forecast/forecaster.hpp"
#include "occ4d/forecast/kinematic.hpp"

namespace occ4d::forecast::kinematic {

/// One output cell that rolled-out movers reach at the current step.
struct Slot {
  uint32_t cell = 0;
  float acc = 0.0f;    ///< summed probability of finished (instance, sample) contributions
  float cur = 0.0f;    ///< max of the current contribution (same tag)
  int32_t tag = -1;    ///< (mover, sample) writing `cur`
  int32_t mover = -1;  ///< strongest single contribution: its mover, class and observed flow
  float best = 0.0f;
  float nominal = 0.0f;  ///< probability from the most likely position (see Splatter)
  uint8_t cls = 0;
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();

  bool suppressed = false;  ///< a more probable static report holds the cell

  float probability() const { return std::min(1.0f, std::max(acc + cur, nominal)); }
};

/// Accumulates the probability mass of rolled-out instances per output cell. Within one tag
/// (one instance at one sampled position) overlaps are the same object (max); across tags they
/// add up, so a cell gets the probability that the instance covers it under the position
/// mixture. A small object with a wide mixture covers no cell with much probability, so the most
/// likely position also keeps a confidence of its own (`nominal`, falling with the horizon):
/// thresholded metrics then see the object at its mode instead of losing it.
class Splatter {
 public:
  Splatter(detail::DenseIndex& map, int64_t num_cells) : map_(map), bits_(size_t((num_cells + 63) / 64), 0) {}
  bool has(uint32_t cell) const { return (bits_[cell >> 6] >> (cell & 63)) & 1u; }
  uint32_t slotOf(uint32_t cell) const { return map_.get(cell) - 1; }
  void add(uint32_t cell, float p, float nominal, int32_t tag, int32_t mover, uint8_t cls,
           const Eigen::Vector3f& flow) {
    const uint32_t s = map_.get(cell);
    if (s == 0) {
      Slot slot;
      slot.cell = cell;
      slot.nominal = nominal;
      slot.cur = p;
      slot.tag = tag;
      slot.mover = mover;
      slot.best = p;
      slot.cls = cls;
      slot.flow = flow;
      slots_.push_back(slot);
      map_.set(cell, uint32_t(slots_.size()));
      bits_[cell >> 6] |= uint64_t(1) << (cell & 63);
      return;
    }
    Slot& slot = slots_[s - 1];
    slot.nominal = std::max(slot.nominal, nominal);
    if (slot.tag == tag) {
      slot.cur = std::max(slot.cur, p);
    } else {
      slot.acc += slot.cur;
      slot.cur = p;
      slot.tag = tag;
    }
    if (std::max(p, nominal) > slot.best) {
      slot.best = std::max(p, nominal);
      slot.mover = mover;
      slot.cls = cls;
      slot.flow = flow;
    }
  }
  std::vector<Slot>& slots() { return slots_; }
  void clear() {
    for (const Slot& s : slots_) bits_[s.cell >> 6] = 0;
    slots_.clear();
    map_.clear();
  }

 private:
  detail::DenseIndex& map_;
  std::vector<Slot> slots_;
  std::vector<uint64_t> bits_;  // cells with a slot
};

/// Gaussian-weighted along-track offsets (m) for the position uncertainty after tau seconds at
/// `speed`: at most max_spread_samples (odd), at least a voxel (`out_voxel_xy`) apart; a single
/// offset 0 when the spread is off or below a millimetre.
void spreadSamples(const KinematicParams& prm, double speed, double tau, float out_voxel_xy,
                   std::vector<double>& offsets, std::vector<float>& weights);

/// The static base: the present's static classes, kept where they are in the world, i.e. where
/// they are in the present ego frame for every step; resampled onto `grid` (one report per cell,
/// the most probable) when it is not the present's grid.
std::vector<VoxelReport> staticBase(const ObservedFrame& present, const GridSpec& grid,
                                    const detail::CellMapper& mapper);

/// Whether the present frame observed an output cell (a frame without a mask observed its grid).
class PresentObservation {
 public:
  PresentObservation(const ObservedFrame& present, const GridSpec& grid);
  bool observed(uint32_t cell) const;

 private:
  const ObservedFrame& present_;
  const GridSpec& grid_;
  bool masked_;
};

/// Each mover's nominal centre at j = -1..steps (index j + 1), dt apart.
std::vector<std::vector<Eigen::Vector3d>> nominalCentres(const std::vector<Mover>& movers, uint32_t steps,
                                                         double dt);

/// Adds mover `m` (its voxels `vox`) at step j (tau = j dt seconds) to `splat`: at each sampled
/// position along its path, every source voxel (sub-sampled when larger than an output voxel or
/// rotated) with its probability times the sample's weight and the mover's factor.
void splatMover(Splatter& splat, const Mover& m, const MovableVoxel* vox, uint32_t j, double dt,
                const detail::CellMapper& mapper, const KinematicParams& prm);

/// Step j's voxels: the static base and the splatted cells (a cell both hold keeps the more
/// probable report), above `free_p`; a mover's flow points at its centre one step earlier
/// (`centres`, nominalCentres), except the present's re-emitted observation at step 0.
void emitStep(ForecastStep& fs, uint32_t j, const std::vector<VoxelReport>& base, Splatter& splat,
              const std::vector<Mover>& movers, const std::vector<std::vector<Eigen::Vector3d>>& centres,
              const PresentObservation& present, float free_p, const GridSpec& grid,
              const KinematicParams& prm);

/// The forecast of each mover: its state now and its nominal centres (`centres`) at j = 0..f.
std::vector<InstanceForecast> instanceForecasts(const std::vector<Mover>& movers,
                                                const std::vector<std::vector<Eigen::Vector3d>>& centres);

}  // namespace occ4d::forecast::kinematic
