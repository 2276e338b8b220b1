#pragma once
// The map's present when several sources with their own clocks feed it (docs/PROTOCOL.md "Time
// rule"). One source at a time is the clock source: its frames move the present (the newest stamp
// the map keeps layers against, centres its window on and takes the ego's motion from). Every
// other source's frames follow the present: fused into the layers around it when their stamps lie
// within [present - map.history_s, present + max_lead_s], refused otherwise. So a source with a
// wrong clock (or a hostile one inside the rules) cannot expire the others' layers, move their
// window or make their frames stale; it can only add to the layers near the present.
//
// The clock source is the first source whose frame is accepted; it keeps the role while it is
// heard. Once it has sent nothing accepted for handover_idle_s of the server's (monotonic) clock,
// the next source whose frame is accepted takes the role. The clock source itself may move the
// present at most max_lead_s ahead per frame, unless nothing was fused for jump_idle_s (a producer
// restarted with a new clock). Time order is kept per source (time_backwards), for at most
// max_sources sources (the least recently heard is forgotten).
//
// Pure bookkeeping (no map, no DDS): the server holds it under its source lock and passes the
// map's present in; unit-tested in tests/server_core.

#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>

#include "occ4d/model/frame.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::server {

struct ClockRules {
  double history_s = 2.0;        ///< map.history_s: frames wholly older than present - this are stale
  double layer_dt = 0.5;         ///< map.layer_dt (a step's time counts at its layer)
  double max_lead_s = 10.0;      ///< how far ahead of the present a frame may be stamped
  double jump_idle_s = 60.0;     ///< after this long with nothing fused the clock source may jump
  double handover_idle_s = 5.0;  ///< the clock source passes on after this long unheard
  size_t max_sources = 1024;     ///< sources whose time order is remembered
};

/// What the time checks decided for one frame.
struct TimeVerdict {
  Validation verdict;                              ///< kNone, or why the frame is refused
  FrameClock clock = FrameClock::kFollowsPresent;  ///< how to fuse it when it passed
};

class MapClock {
 public:
  using WallTime = std::chrono::steady_clock::time_point;

  explicit MapClock(ClockRules rules) : rules_(rules) {}

  /// Checks `frame`'s stamp against its source's order and the map's `present` (nullopt while
  /// nothing was fused); when it passes, remembers its stamp and whether it moved the present.
  /// `role` forces the frame's role (a snapshot restored says which frames moved the present);
  /// the stamp checks are the same either way.
  TimeVerdict admit(const ForecastFrame& frame, std::optional<double> present, WallTime now,
                    std::optional<FrameClock> role = std::nullopt);
  /// A frame that admit() passed was fused (the jump rule counts idle time from here).
  void markFused(WallTime now) { last_fused_ = now; }
  /// The last sequence number seen from `source`, to count gaps; null for a source not known.
  uint64_t* lastSequence(const std::string& source);
  /// Raises a source's last accepted stamp (a snapshot's, after a restart), if live ingest could
  /// have accepted a frame there: finite and at most max_lead_s ahead of the map's `present`
  /// (none: nothing restored to order it against). Else why not, and nothing changes.
  Validation restoreSourceStamp(const std::string& source, double stamp, std::optional<double> present);

  /// The source whose frames move the present (empty before the first frame).
  const std::string& clockSource() const { return clock_source_; }
  size_t sourceCount() const { return sources_.size(); }
  const ClockRules& rules() const { return rules_; }

 private:
  struct SourceState {
    double last_stamp = 0.0;
    uint64_t last_seen = 0;  // admit counter at its last accepted frame (least recent is forgotten)
    uint64_t last_seq = 0;   // sequence number of its last frame seen (gaps are dropped frames)
  };
  FrameClock roleOf(const std::string& source, bool has_present, WallTime now) const;
  Validation checkAgainstPresent(const ForecastFrame& frame, double present, FrameClock clock,
                                 WallTime now) const;
  SourceState& remember(const std::string& source, uint64_t sequence);

  ClockRules rules_;
  std::map<std::string, SourceState> sources_;  // at most rules_.max_sources
  uint64_t admitted_ = 0;
  std::string clock_source_;
  WallTime clock_heard_{};  // the clock source's last accepted frame
  WallTime last_fused_{};   // zero: nothing fused yet
};

}  // namespace occ4d::server
