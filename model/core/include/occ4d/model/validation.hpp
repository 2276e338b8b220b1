#pragma once
// Input checking for frames: every frame is checked whole before it may touch the map.
// A rejected frame carries a reason (counted per reason by the server) and a message
// the sender can act on.
//
// Checking comes before any allocation that scales with what a frame declares (grid cells,
// columns, map voxels a report turns into): those are bounded here, so that no message can make
// the server allocate more than its limits allow (FrameLimits).

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "occ4d/model/frame.hpp"

namespace occ4d {

enum class RejectReason : uint8_t {
  kNone = 0,
  kBadGrid,           ///< grid spec invalid (sizes, voxel count, voxel size against the map)
  kSizeMismatch,      ///< declared sizes disagree (step count, step numbering, ...)
  kIndexOutOfGrid,    ///< a voxel index past the grid's voxel count
  kNonFinite,         ///< NaN/Inf in pose, stamp, dt, flow or probability
  kProbabilityRange,  ///< a probability outside [0, 1]
  kUnknownClass,      ///< class outside 1..16 (0 = free is never listed)
  kTimeBackwards,     ///< stamp older than the last accepted one of the same source
  kOversized,         ///< more steps, voxels or map voxel reports than the server accepts
  kBadPose,           ///< rotation part is not a rotation, or the position is outside the map
  kBadTimeStep,       ///< dt not > 0, or longer than FrameLimits::max_dt
  kDuplicateVoxel,    ///< one grid cell listed twice in one step (it would be fused twice)
  kStampOutOfRange,   ///< |stamp| past FrameLimits::max_abs_stamp (1e18, 1e30, ...)
  kStampTooFarAhead,  ///< stamp further ahead of the map's newest stamp than the server allows
  kStale,             ///< every step is older than the map keeps: nothing of it would be fused
  kBadSourceId,       ///< source id longer than FrameLimits::max_source_id_bytes
  kInternalError,     ///< fusing or forecasting it threw (counted; the server goes on)
  kDropped,           ///< lost before the server read it (DDS reader queue full; seen by Cyclone)
  kFlowOutOfRange,    ///< a flow component past FrameLimits::max_abs_flow (appended: names, not numbers, go
                      ///< out)
  kCount
};

std::string_view reasonName(RejectReason r);

/// What one frame may declare. The first three are config keys (limits.*); the others are fixed
/// bounds, set by the server from its map (map_resolution, max_abs_position) or left at their
/// defaults. docs/PROTOCOL.md "Bad input" lists them (a test checks it against limitsReferenceMarkdown()).
struct FrameLimits {
  size_t max_steps = 16;
  /// A tenth of the fine grid per step, and 4 M per frame (a five-step fine forecast at 5 %
  /// occupied is 2.6 M): each new voxel is a leaf built under the map's writer lock that every
  /// query waits for (~0.1-0.2 s for 4 M here, docs/LIMITATIONS.md), and ~190 bytes of node memory.
  /// The first defaults (4 M and 16 M) let one legal producer take the server to 5 GB and make a
  /// one-point query wait 3 s (issue 30 D4).
  size_t max_voxels_per_step = 1'000'000;
  size_t max_total_voxels = 4'000'000;

  /// nx * ny * nz. The fine Cam4DOcc grid (512 x 512 x 40) has 10,485,760.
  int64_t max_grid_cells = int64_t(1) << 24;
  /// nx * ny: the resampler and the forecaster keep per-column tables. Fine grid: 262,144.
  int64_t max_grid_columns = int64_t(1) << 19;
  /// Each of nx, ny, nz.
  int64_t max_grid_dim = 4096;
  /// Smallest voxel edge (m): finer cells make the cell transform's scale overflow floats.
  float min_voxel_size = 0.01f;
  /// Map voxel edge (m) the frame is resampled onto; 0 = no map (the two checks below are off).
  double map_resolution = 0.0;
  /// Largest voxel edge as a multiple of map_resolution: one report becomes up to ratio^3 map
  /// voxel reports (a 100 m voxel on a 0.2 m map would be 1.25e8).
  double max_voxel_to_map_ratio = 4.0;
  /// Bound on the map voxel reports one frame turns into, estimated before resampling as
  /// listed voxels x prod over axes of ceil(voxel edge / map_resolution).
  /// 8 M: a coarse frame's voxel becomes ~16 map voxels at 0.2 m (27 at most, what this counts),
  /// so a simulated oracle forecast of 7 coarse steps (230-250 k voxels, 6.3-6.8 M) fits.
  uint64_t max_map_reports = 8'000'000;
  /// |position| bound (m) of the pose and of the grid's origin; the server sets the half span of
  /// its octree (32768 map voxels), outside which nothing can be stored.
  double max_abs_position = 1e6;
  /// |stamp| bound (s): 1e10 s is past the year 2286 in Unix time.
  double max_abs_stamp = 1e10;
  /// Longest step spacing dt (s); with max_steps it bounds how far ahead a forecast reaches.
  double max_dt = 10.0;
  /// |flow| bound (m) of each component: flow is one step's displacement (0.5 s), and 100 m is
  /// 200 m/s. A finite 1e30 was fused and then overflowed what reads flow back (the render's
  /// grouping of moving objects, issue 30's fuzzing over DDS).
  double max_abs_flow = 100.0;
  /// Source ids longer than this are refused (and never kept or logged whole).
  size_t max_source_id_bytes = 256;

  /// What a producer (client::FramePublisher, the Python module) checks a frame against before
  /// sending it: the fixed bounds as the server has them by default, and no bound where the
  /// server's configuration decides (the limits.* keys, and the map's resolution and span), so
  /// that the producer never refuses a frame the server would take; the server checks those.
  static FrameLimits forProducers();
};

struct [[nodiscard]] Validation {
  RejectReason reason = RejectReason::kNone;
  std::string message;
  bool ok() const { return reason == RejectReason::kNone; }
  static Validation fail(RejectReason r, std::string m) { return {r, std::move(m)}; }
};

/// Checks everything that can be checked from the frame alone (not time order per source).
/// Duplicate cells in one step are refused, not merged: a producer listing a cell twice has a bug
/// the server should name rather than hide.
Validation validateFrame(const ForecastFrame& frame, const FrameLimits& limits);
Validation validateObserved(const ObservedFrame& frame, const FrameLimits& limits);
/// Grid sizes and voxel size against the limits (and the map resolution when set).
Validation validateGrid(const GridSpec& grid, const FrameLimits& limits);
/// Pose must be finite with an orthonormal rotation (det ~ 1) and a position within the limits.
Validation validatePose(const Eigen::Isometry3d& T_world_ego, const FrameLimits& limits = {});
Validation validateSourceId(std::string_view source_id, const FrameLimits& limits);
/// The class check every listed voxel gets, on the label as the producer has it: empty when
/// `cls` is a class a voxel may carry (1..16), else why not, quoting `cls` as given (a Python
/// label of 260 or -1 is checked before it is narrowed to the wire's uint8).
std::string classLabelProblem(int64_t cls);

/// How printableId shows an id: how much of it, what marks the cut, and one quote character that
/// is escaped too (for an id shown between that quote in a message).
struct PrintableIdStyle {
  size_t max_bytes = 64;
  /// Escaped as \xNN besides the control, non-ASCII bytes and '\\'; '\0' for none.
  char quote = '\0';
  /// After a cut: "...(N bytes)" (N the id's whole size) when true, a bare "..." when false.
  bool cut_with_size = true;
};

/// A source id (or any text from outside) fit for a log line: at most `max_bytes` bytes (then
/// "...(N bytes)"), control and non-ASCII bytes and '\\' as \xNN, so a hostile id can neither
/// flood the log nor forge lines in it.
std::string printableId(std::string_view id, const PrintableIdStyle& style);
inline std::string printableId(std::string_view id, size_t max_bytes = 64) {
  return printableId(id, PrintableIdStyle{max_bytes});
}

/// Markdown table of FrameLimits' defaults (docs/PROTOCOL.md's "Bad input" table is checked against it).
std::string limitsReferenceMarkdown();

}  // namespace occ4d
