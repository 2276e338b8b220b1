#include "occ4d/replay/schedule.hpp"

#include <algorithm>

namespace occ4d::replay {

bool ReplayFrame::masked() const {
  if (mode == Mode::kObserved) return !observed.occupancy.coversWholeGrid();
  return std::any_of(forecast.steps.begin(), forecast.steps.end(),
                     [](const ForecastStep& s) { return !s.occupancy.coversWholeGrid(); });
}

double stampOf(const sim::SequenceData& seq, int t) {
  const sim::FrameData* f = seq.frameAt(t);
  return f ? f->stamp : double(t) * seq.dt;
}

double Schedule::stampOf(const sim::SequenceData& seq, int t) {
  const sim::FrameData* f = seq.frameAt(t);
  if (f && f->timestamp_us) {
    // Recorded time: windows of one drive line up by it (their manifest stamps are relative to
    // each window's own present). Published relative to the set's first recorded time.
    if (!origin_us_) origin_us_ = *f->timestamp_us - int64_t(std::llround(f->stamp * 1e6));
    return double(*f->timestamp_us - *origin_us_) * 1e-6;
  }
  return replay::stampOf(seq, t);
}

size_t Schedule::add(const sim::SequenceData& seq) {
  std::vector<int> ts;  // candidate frames, oldest first
  if (mode_ == Mode::kOracle) {
    ts.push_back(0);
  } else {
    for (const sim::ObservedData& o : seq.observed) ts.push_back(o.t);
    std::sort(ts.begin(), ts.end());
  }
  if (ts.empty()) return 0;
  // The present decides whether this sequence continues the drive so far or starts over.
  if (!frames_.empty() && stampOf(seq, ts.back()) + shift_ <= last_stamp_ + 1e-9) {
    ++segment_;
    next_seq_ = 0;
    shift_ = last_stamp_ + seq.dt - stampOf(seq, ts.front());
  }
  const std::string source = segment_ == 0 ? source_ : source_ + "#" + std::to_string(segment_);
  size_t added = 0;
  for (const int t : ts) {
    const double stamp = stampOf(seq, t) + shift_;
    if (stamp <= last_stamp_ + 1e-9) continue;  // already published by an earlier window
    ReplayFrame r;
    r.sequence = seq.name;
    r.t = t;
    r.stamp = stamp;
    r.source_id = source;
    r.seq = next_seq_++;
    r.mode = mode_;
    if (mode_ == Mode::kOracle) {
      r.forecast = sim::toOracleForecast(seq, source, r.seq);
      r.forecast.stamp = stamp;
    } else {
      r.observed = sim::toObservedFrame(seq, t);
      r.observed.stamp = stamp;
    }
    frames_.push_back(std::move(r));
    last_stamp_ = stamp;
    ++added;
  }
  return added;
}

}  // namespace occ4d::replay
