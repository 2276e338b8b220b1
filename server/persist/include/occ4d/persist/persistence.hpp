#pragma once
// Persistence of a running occ4d-server: it records every fused frame, keeps those whose layers
// are still inside retention, snapshots them with the source stamps and counters every
// persist.interval_s on its own thread (and once more at shutdown), and restores the last
// snapshot when it is made, before the server starts. See snapshot.hpp for why frames and not
// layers, and docs/OPERATIONS.md for the guarantees.

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "occ4d/model/status.hpp"
#include "occ4d/persist/snapshot.hpp"
#include "server.hpp"

namespace occ4d::persist {

struct RestoreReport {
  bool restored = false;
  size_t frames_refused = 0;  ///< failed validation or time order again (config limits changed)
  size_t stamps_refused = 0;  ///< source stamps live ingest could not have accepted (too far ahead)
  size_t frames_dropped = 0;  ///< all their layers past retention at load
  size_t frames_fused = 0;
  std::string message;  ///< the log line
};

class Persistence {
 public:
  /// Restores the snapshot at config().persist_path into `server` (which must not be started),
  /// then records what the server fuses. Does nothing when persist_path is empty.
  explicit Persistence(server::Occ4dServer& server);
  ~Persistence();
  Persistence(const Persistence&) = delete;
  Persistence& operator=(const Persistence&) = delete;

  bool enabled() const { return !path_.empty(); }
  const RestoreReport& restoreReport() const { return restore_; }

  /// Starts the snapshot thread.
  void start();
  /// Stops it and writes a last snapshot (call after the server stopped ingesting).
  void stop();
  /// Writes a snapshot now if anything changed since the last one. Why not on failure
  /// (the previous snapshot is then still in place).
  Status snapshotNow();

 private:
  void restore();
  void record(const ForecastFrame& frame, server::FrameClock clock);
  void recordStampLocked(const std::string& source, double stamp);
  /// Re-fuses the snapshot's frames and restores its source stamps, with the live ingest checks.
  void restoreFramesAndStamps(const Snapshot& snap);
  Snapshot capture(uint64_t* changes);
  void loop();

  server::Occ4dServer& server_;
  std::string path_;
  double interval_s_;
  uint64_t max_bytes_;  // persist.max_snapshot_mb
  RestoreReport restore_;

  std::mutex mutex_;  // guards frames_, stamps_, changes_, frames_fused_
  struct Recorded {
    std::shared_ptr<const ForecastFrame> frame;
    bool moved_present = true;
  };
  std::deque<Recorded> frames_;
  struct SourceStamp {
    double stamp = 0.0;
    uint64_t heard = 0;  // recordStampLocked counter at its last frame (least recent is forgotten)
  };
  /// Each source's last accepted stamp, for as many sources as the server remembers (1024): a
  /// source forgotten here would be forgotten by a server restarted from the snapshot anyway.
  std::map<std::string, SourceStamp> stamps_;
  uint64_t stamps_heard_ = 0;
  uint64_t changes_ = 1;       // the first snapshot is written even with nothing fused (counters)
  uint64_t frames_fused_ = 0;  // the fused-frame counter as of the last recorded frame
  std::mutex write_mutex_;     // one snapshot write at a time
  uint64_t written_changes_ = 0;
  size_t failures_in_a_row_ = 0;

  std::mutex wake_mutex_;
  std::condition_variable wake_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace occ4d::persist
