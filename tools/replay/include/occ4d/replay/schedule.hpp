#pragma once
// Which frames of a sequence set occ4d-replay publishes, in what order and at what stamps.
//
// A set is either windows cut from one drive (real data: sequence k's present is sequence k+1's
// t = -1) or independent scenes (the simulator: every sequence's clock starts again). Frames are
// taken in sequence order and a frame is published only if it is newer than everything before
// it, so overlapping windows give each sweep once. A sequence whose present is not newer than the
// last published frame starts a new segment: its stamps are shifted to follow on (one dt later)
// and its frames get a source id of their own, so the server's forecaster does not mix the
// histories of two scenes.

#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d/sim/sequence.hpp"

namespace occ4d::replay {

enum class Mode {
  kObserved,  ///< every observed frame (t <= 0) as an ObservationFrame, with its mask if the set has one
  kOracle,    ///< each sequence's ground truth of steps 0..f as a ForecastFrame issued at its present
};

struct ReplayFrame {
  std::string sequence;   ///< the sequence's name (directory)
  int t = 0;              ///< frame within the sequence (observed: -h..0; oracle: the present, 0)
  double stamp = 0.0;     ///< s, as published (the set's stamp plus the segment's shift)
  std::string source_id;  ///< per segment
  uint64_t seq = 0;       ///< per source, from 0
  Mode mode = Mode::kObserved;
  ObservedFrame observed;  ///< mode kObserved
  ForecastFrame forecast;  ///< mode kOracle

  size_t voxels() const {
    return mode == Mode::kOracle ? forecast.totalVoxels() : observed.occupancy.voxels.size();
  }
  bool masked() const;
};

class Schedule {
 public:
  Schedule(Mode mode, std::string source_id) : mode_(mode), source_(std::move(source_id)) {}

  /// Appends the frames of `seq` that are newer than every frame appended so far (see above).
  /// Returns how many it appended.
  size_t add(const sim::SequenceData& seq);

  const std::vector<ReplayFrame>& frames() const { return frames_; }
  std::vector<ReplayFrame>& frames() { return frames_; }
  int segments() const { return segment_ + 1; }

 private:
  /// Frame t's stamp as published before any segment shift: its recorded time (relative to the
  /// set's first recorded time) when the set has timestamps, else the manifest's stamp.
  double stampOf(const sim::SequenceData& seq, int t);

  Mode mode_;
  std::string source_;
  std::optional<int64_t> origin_us_;
  std::vector<ReplayFrame> frames_;
  double last_stamp_ = -std::numeric_limits<double>::infinity();
  double shift_ = 0.0;
  int segment_ = 0;
  uint64_t next_seq_ = 0;
};

/// The manifest stamp of frame t of `seq` (s from its present: recorded for imported sets, t * dt
/// for simulated ones), t * dt when the sequence has no frame t.
double stampOf(const sim::SequenceData& seq, int t);

}  // namespace occ4d::replay
