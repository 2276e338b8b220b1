#pragma once
// Publishes frames to occ4d-server: forecasts from a world model, or observations for the
// server's own forecaster. Used by the simulator and by outside world models.

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "occ4d/client/types.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::client {

class FramePublisher {
 public:
  explicit FramePublisher(Options options = {});
  ~FramePublisher();
  FramePublisher(const FramePublisher&) = delete;
  FramePublisher& operator=(const FramePublisher&) = delete;

  /// Waits until a server's frame readers are matched; false on timeout. Optional: publish
  /// waits for them itself.
  bool waitForServer(std::chrono::milliseconds timeout);
  /// Sends one frame, or throws and sends nothing:
  /// - Error(kBadRequest) when the server would refuse the frame for what it holds: the server's
  ///   own checks (occ4d::validateFrame / validateObserved with FrameLimits::forProducers()) run
  ///   here first, and the message names the reason and quotes the value (a mask of the wrong
  ///   size, class 0 or 17, p = 1.5, a NaN flow, a duplicate cell, no steps, ...). What depends
  ///   on the server's configuration or state (limits.*, the map's resolution and span, time
  ///   order per source, staleness) is left to the server, which counts it in status.
  /// - Error(kNoServer) when no server's frame reader is matched within options.connect_timeout
  ///   (options.timeout when that is 0): a frame published right after construction waits for
  ///   discovery instead of being lost, and without a server the caller is told.
  /// Once matched it does not wait for the server: writer and server keep the last 8 frames not
  /// yet taken, so a burst faster than the server fuses overwrites the oldest. The server counts
  /// those as `dropped` in status (from the gaps in the frames' sequence numbers, so number each
  /// source's frames 0, 1, 2, ...). Pace frames to the server's fusion rate (status fuse_ms).
  /// Each grid's `observed_mask` goes with it: empty means every cell was covered (a world
  /// model's forecast); a sensor observation sets one bit per observed cell (OccupancyGrid), and
  /// the server then answers unknown where it saw nothing.
  void publish(const occ4d::ForecastFrame& frame);
  void publish(const occ4d::ObservedFrame& frame, const std::string& source_id, uint64_t seq);

  /// What the server did with one frame: fused (a forecast) or handed to its forecaster (an
  /// observation), or refused with the reason's name (e.g. "time_backwards", "stale") and a
  /// message that quotes the value sent.
  struct Verdict {
    bool accepted = false;
    std::string reason;   ///< empty when accepted
    std::string message;  ///< empty when accepted
  };
  /// The server's verdict on this publisher's frame `seq` of `source_id` (an observation when
  /// `observation`), waiting up to `timeout` for it. nullopt when none came: the frame was lost
  /// or dropped before the server read it (status counts those as `dropped`), or the server is
  /// slower than `timeout`. Verdicts of the last 4096 frames are kept.
  std::optional<Verdict> verdict(const std::string& source_id, uint64_t seq,
                                 std::chrono::milliseconds timeout, bool observation = false) const;
  /// Verdicts received so far for the frames this publisher sent.
  struct Verdicts {
    uint64_t accepted = 0;
    uint64_t refused = 0;
    std::string last_refusal;  ///< "<kind> <seq> of '<source>': <reason>: <message>" of the newest refusal
  };
  Verdicts verdicts() const;

  struct Impl;

 private:
  /// Throws Error(kNoServer) unless a server reads forecasts (or observations) within the budget.
  void requireReader(bool forecasts, const std::string& what);
  std::unique_ptr<Impl> impl_;
  Options options_;
};

}  // namespace occ4d::client
