#include "occ4d/persist/persistence.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <sstream>

#include "occ4d/persist/snapshot_file.hpp"

namespace occ4d::persist {

namespace {

double unixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string utcText(double unix_s) {
  const std::time_t t = std::time_t(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%d %H:%M:%S UTC", &tm);
  return buf;
}

/// The counters a snapshot keeps, by name, with where they live in ServerStats.
template <typename F>
void forEachCounter(server::ServerStats& st, F&& f) {
  f("frames_fused", st.frames_fused);
  f("observations_received", st.observations_received);
  f("queries_served", st.queries_served);
  f("bad_requests", st.bad_requests);
  f("cancelled_queued", st.cancelled_queued);
  f("cancelled_running", st.cancelled_running);
  for (size_t r = 0; r < st.rejected.size(); ++r)
    f("rejected." + std::string(reasonName(RejectReason(r))), st.rejected[r]);
}

}  // namespace

Persistence::Persistence(server::Occ4dServer& server)
    : server_(server),
      path_(server.config().persist_path),
      interval_s_(server.config().persist_interval_s),
      max_bytes_(uint64_t(server.config().persist_max_snapshot_mb * 1024.0 * 1024.0)) {
  if (!enabled()) return;
  server_.setFusedFrameObserver(
      [this](const ForecastFrame& f, server::FrameClock clock) { record(f, clock); });
  restore();
}

Persistence::~Persistence() { stop(); }

void Persistence::restore() {
  const auto t0 = std::chrono::steady_clock::now();
  Snapshot snap;
  const LoadResult load = loadSnapshotFile(path_, &snap, max_bytes_);
  if (load.outcome != LoadOutcome::kLoaded) {
    restore_.message = load.message;
    if (load.outcome == LoadOutcome::kNoFile)
      spdlog::info("persistence: {}", load.message);
    else
      spdlog::error("persistence: {}", load.message);
    return;
  }
  const server::MapParams& mp = server_.map().params();
  if (snap.map_resolution != 0.0 &&
      (snap.map_resolution != mp.resolution || snap.map_layer_dt != mp.layer_dt)) {
    // Re-fused under other settings the frames would build other layers (or none: a finer map
    // refuses their voxels), and the counters would describe a map that is not there.
    std::ostringstream what;
    what << "was written with map.resolution = " << snap.map_resolution
         << " m and map.layer_dt = " << snap.map_layer_dt << " s; this server has " << mp.resolution
         << " m and " << mp.layer_dt
         << " s, so its layers cannot be rebuilt from its frames (start with the snapshot's settings and "
            "rename it back to restore it)";
    restore_.message = load.message + setSnapshotAside(path_, "other-config", what.str());
    spdlog::error("persistence: {}", restore_.message);
    return;
  }
  restoreFramesAndStamps(snap);
  // The counters as they were; re-fusing above counted again, and refusals are not new faults.
  std::map<std::string, uint64_t> saved(snap.counters.begin(), snap.counters.end());
  forEachCounter(server_.stats(), [&](const std::string& name, std::atomic<uint64_t>& c) {
    auto it = saved.find(name);
    c = it == saved.end() ? 0 : it->second;
  });
  {
    std::lock_guard lock(mutex_);
    frames_fused_ = server_.stats().frames_fused;
  }
  restore_.restored = true;
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  restore_.message =
      load.message + "restored snapshot '" + path_ + "' written " + utcText(snap.written_unix_s) + ": " +
      std::to_string(restore_.frames_fused) + " frames re-fused into " +
      std::to_string(server_.map().layers().size()) + " layers (newest stamp " +
      std::to_string(server_.map().newestStamp()) + "), " + std::to_string(snap.source_stamps.size()) +
      " sources, " + std::to_string(restore_.frames_dropped) + " frames past retention dropped, " +
      std::to_string(restore_.frames_refused) + " refused, " + std::to_string(restore_.stamps_refused) +
      " source stamps refused, in " + std::to_string(int(ms)) + " ms";
  if (restore_.frames_refused > 0 || restore_.stamps_refused > 0)
    spdlog::warn("persistence: {} (refused frames and stamps fail the live checks; see the warnings above)",
                 restore_.message);
  else
    spdlog::info("persistence: {}", restore_.message);
}

void Persistence::restoreFramesAndStamps(const Snapshot& snap) {
  // Frames whose every layer is past retention at load are not re-fused: the map would drop
  // them at once. Retention is the current config's (the present minus map.history_s); the
  // present is the newest stamp of the frames that moved it.
  const server::MapParams& mp = server_.map().params();
  auto moved = [&](size_t i) { return snap.moved_present.empty() || snap.moved_present[i] != 0; };
  double newest = -1e300;
  for (size_t i = 0; i < snap.frames.size(); ++i)
    if (moved(i)) newest = std::max(newest, snap.frames[i]->stamp);
  const double oldest_kept = newest - mp.history_s;
  size_t first = 0;
  while (first < snap.frames.size() && lastLayerTime(*snap.frames[first], mp.layer_dt) < oldest_kept - 1e-9)
    ++first;
  restore_.frames_dropped = first;
  for (size_t i = first; i < snap.frames.size(); ++i) {
    // The same checks as a frame from the wire; only its role (moved the present or not) is kept.
    const Validation v = server_.ingestForecast(
        *snap.frames[i], moved(i) ? server::FrameClock::kMovesPresent : server::FrameClock::kFollowsPresent);
    if (v.ok())
      ++restore_.frames_fused;
    else
      ++restore_.frames_refused;
  }
  for (const auto& [source, stamp] : snap.source_stamps) {
    const Validation v = server_.restoreSourceStamp(source, stamp);
    if (!v.ok()) {
      ++restore_.stamps_refused;
      spdlog::warn("persistence: source stamp not restored: {}", v.message);
      continue;
    }
    std::lock_guard lock(mutex_);
    recordStampLocked(source, stamp);
  }
}

void Persistence::record(const ForecastFrame& frame, server::FrameClock clock) {
  auto copy = std::make_shared<const ForecastFrame>(frame);
  const server::MapParams& mp = server_.map().params();
  const double oldest_kept = server_.map().newestStamp() - mp.history_s;
  std::lock_guard lock(mutex_);
  frames_.push_back({std::move(copy), clock == server::FrameClock::kMovesPresent});
  // Only a prefix is dropped: every frame after the oldest one still touching a kept layer is
  // kept, so re-fusing the kept frames in order rebuilds the kept layers exactly (a later frame
  // may have moved the window or advanced the newest stamp that shaped them).
  while (!frames_.empty() && lastLayerTime(*frames_.front().frame, mp.layer_dt) < oldest_kept - 1e-9)
    frames_.pop_front();
  recordStampLocked(frame.source_id, frame.stamp);
  frames_fused_ = server_.stats().frames_fused;
  ++changes_;
}

void Persistence::recordStampLocked(const std::string& source, double stamp) {
  auto it = stamps_.find(source);
  if (it == stamps_.end()) {
    if (stamps_.size() >= server_.clockRules().max_sources) {
      auto least = stamps_.begin();
      for (auto c = stamps_.begin(); c != stamps_.end(); ++c)
        if (c->second.heard < least->second.heard) least = c;
      stamps_.erase(least);
    }
    it = stamps_.emplace(source, SourceStamp{stamp, 0}).first;
  }
  it->second.stamp = std::max(it->second.stamp, stamp);
  it->second.heard = ++stamps_heard_;
}

Snapshot Persistence::capture(uint64_t* changes) {
  Snapshot snap;
  snap.written_unix_s = unixNow();
  snap.map_resolution = server_.map().params().resolution;
  snap.map_layer_dt = server_.map().params().layer_dt;
  uint64_t frames_fused = 0;
  {
    std::lock_guard lock(mutex_);
    for (const Recorded& r : frames_) {
      snap.frames.push_back(r.frame);
      snap.moved_present.push_back(r.moved_present ? 1 : 0);
    }
    for (const auto& [source, s] : stamps_) snap.source_stamps[source] = s.stamp;
    frames_fused = frames_fused_;
    *changes = changes_;
  }
  forEachCounter(server_.stats(), [&](const std::string& name, std::atomic<uint64_t>& c) {
    // The fused-frame counter as of the frames captured, so that it matches the map restored.
    snap.counters.emplace_back(name, name == "frames_fused" ? frames_fused : c.load());
  });
  return snap;
}

Status Persistence::snapshotNow() {
  if (!enabled()) return Status::success();
  std::lock_guard write_lock(write_mutex_);
  uint64_t changes = 0;
  const Snapshot snap = capture(&changes);
  // Queries move counters all the time; only a fused frame is worth rewriting the file for.
  if (changes == written_changes_) return Status::success();
  const auto t0 = std::chrono::steady_clock::now();
  const std::string bytes = encodeSnapshot(snap);
  // What is written must read back at the next start (loadSnapshotFile refuses larger files).
  Status written =
      bytes.size() > max_bytes_
          ? Status::error("the snapshot of " + std::to_string(snap.frames.size()) + " frames is " +
                          std::to_string(bytes.size()) +
                          " bytes, above persist.max_snapshot_mb = " + std::to_string(max_bytes_ >> 20) +
                          " MB; raise persist.max_snapshot_mb or lower map.history_s")
          : writeFileAtomically(path_, bytes);
  if (!written.ok()) {
    // A full disk (or any write fault) costs the serving nothing: the previous snapshot stays,
    // and the next interval tries again. Said loudly once, then every 10th time.
    if (failures_in_a_row_++ % 10 == 0)
      spdlog::error(
          "persistence: snapshot not written ({}); the previous snapshot is kept, serving continues, "
          "retrying every {} s ({} failures in a row)",
          written.message, interval_s_, failures_in_a_row_);
    return written;
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (failures_in_a_row_ > 0 || written_changes_ == 0)
    spdlog::info(
        "persistence: snapshot '{}' written: {} frames, {} bytes, {:.1f} ms{}", path_, snap.frames.size(),
        bytes.size(), ms,
        failures_in_a_row_ > 0 ? " (after " + std::to_string(failures_in_a_row_) + " failed tries)" : "");
  else
    spdlog::debug("persistence: snapshot '{}' written: {} frames, {} bytes, {:.1f} ms", path_,
                  snap.frames.size(), bytes.size(), ms);
  failures_in_a_row_ = 0;
  written_changes_ = changes;
  return Status::success();
}

void Persistence::start() {
  if (!enabled() || thread_.joinable()) return;
  thread_ = std::thread([this] { loop(); });
}

void Persistence::loop() {
  std::unique_lock lock(wake_mutex_);
  while (!stopping_) {
    wake_.wait_for(lock, std::chrono::duration<double>(interval_s_), [this] { return stopping_; });
    if (stopping_) break;
    lock.unlock();
    static_cast<void>(snapshotNow());  // a failure is logged there; retried next period
    lock.lock();
  }
}

void Persistence::stop() {
  if (!enabled()) return;
  {
    std::lock_guard lock(wake_mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
  if (snapshotNow().ok()) spdlog::info("persistence: snapshot '{}' up to date at shutdown", path_);
}

}  // namespace occ4d::persist
