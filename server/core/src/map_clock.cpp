#include "occ4d/server/map_clock.hpp"

#include <cmath>
#include <sstream>

namespace occ4d::server {

namespace {
double secondsBetween(MapClock::WallTime from, MapClock::WallTime to) {
  return std::chrono::duration<double>(to - from).count();
}
}  // namespace

FrameClock MapClock::roleOf(const std::string& source, bool has_present, WallTime now) const {
  if (!has_present || clock_source_.empty() || source == clock_source_) return FrameClock::kMovesPresent;
  // The clock source went quiet (stopped, or restarted under another id): the role passes on.
  if (secondsBetween(clock_heard_, now) >= rules_.handover_idle_s) return FrameClock::kMovesPresent;
  return FrameClock::kFollowsPresent;
}

Validation MapClock::checkAgainstPresent(const ForecastFrame& frame, double present, FrameClock clock,
                                         WallTime now) const {
  const bool idle = last_fused_ != WallTime{} && secondsBetween(last_fused_, now) >= rules_.jump_idle_s;
  if (frame.stamp > present + rules_.max_lead_s && !(clock == FrameClock::kMovesPresent && idle)) {
    std::ostringstream m;
    m << "stamp " << frame.stamp << " s is " << frame.stamp - present << " s ahead of the map's present "
      << present << " s; frames may lead it by at most " << rules_.max_lead_s << " s";
    if (clock == FrameClock::kFollowsPresent)
      m << " (the present follows the clock source '" << printableId(clock_source_)
        << "'; other sources' stamps must keep to its clock)";
    else
      m << " while others are being fused";
    return Validation::fail(RejectReason::kStampTooFarAhead, m.str());
  }
  // The map keeps layers down to present - history_s; a frame entirely older is fused nowhere.
  const double oldest = present - rules_.history_s - 1e-9;
  const double last_step_t = frame.stamp + double(frame.steps.size() - 1) * frame.dt;
  if (double(layerKey(last_step_t, rules_.layer_dt)) * rules_.layer_dt < oldest) {
    std::ostringstream m;
    m << "every step (up to t = " << last_step_t << " s) is older than the oldest time the map keeps ("
      << oldest << " s = the map's present - map.history_s)";
    return Validation::fail(RejectReason::kStale, m.str());
  }
  return {};
}

MapClock::SourceState& MapClock::remember(const std::string& source, uint64_t sequence) {
  auto it = sources_.find(source);
  if (it == sources_.end()) {
    if (sources_.size() >= rules_.max_sources) {
      auto least = sources_.begin();
      for (auto c = sources_.begin(); c != sources_.end(); ++c)
        if (c->second.last_seen < least->second.last_seen) least = c;
      sources_.erase(least);
    }
    it = sources_.emplace(source, SourceState{}).first;
    it->second.last_seq = sequence;
  }
  return it->second;
}

TimeVerdict MapClock::admit(const ForecastFrame& frame, std::optional<double> present, WallTime now,
                            std::optional<FrameClock> role) {
  TimeVerdict out;
  auto it = sources_.find(frame.source_id);
  if (it != sources_.end() && frame.stamp < it->second.last_stamp) {
    out.verdict =
        Validation::fail(RejectReason::kTimeBackwards,
                         "stamp " + std::to_string(frame.stamp) + " is older than the last accepted stamp " +
                             std::to_string(it->second.last_stamp) + " of the source");
    return out;
  }
  out.clock = role ? *role : roleOf(frame.source_id, present.has_value(), now);
  if (present) {
    out.verdict = checkAgainstPresent(frame, *present, out.clock, now);
    if (!out.verdict.ok()) return out;
  }
  SourceState& state = remember(frame.source_id, frame.sequence);
  state.last_stamp = frame.stamp;
  state.last_seen = ++admitted_;
  if (out.clock == FrameClock::kMovesPresent) {
    clock_source_ = frame.source_id;
    clock_heard_ = now;
  }
  return out;
}

uint64_t* MapClock::lastSequence(const std::string& source) {
  auto it = sources_.find(source);
  return it == sources_.end() ? nullptr : &it->second.last_seq;
}

Validation MapClock::restoreSourceStamp(const std::string& source, double stamp,
                                        std::optional<double> present) {
  std::ostringstream m;
  if (!present)
    m << "the last stamp " << stamp << " s of '" << printableId(source)
      << "' has no present to be checked against (no frame was restored)";
  else if (!(std::isfinite(stamp) && stamp <= *present + rules_.max_lead_s))
    m << "the last stamp " << stamp << " s of '" << printableId(source) << "' is more than "
      << rules_.max_lead_s << " s ahead of the restored present " << *present
      << " s: live ingest accepts no frame there";
  if (!m.str().empty()) return Validation::fail(RejectReason::kStampTooFarAhead, m.str());
  SourceState& state = remember(source, 0);
  if (state.last_stamp < stamp) state.last_stamp = stamp;
  return {};
}

}  // namespace occ4d::server
