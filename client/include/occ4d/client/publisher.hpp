#pragma once
// Publishes frames to occ4d-server: forecasts from a world model, or observations for the
// server's own forecaster. Used by the simulator and by outside world models.

#include <memory>

#include "occ4d/client/types.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::client {

class FramePublisher {
 public:
  explicit FramePublisher(Options options = {});
  ~FramePublisher();
  FramePublisher(const FramePublisher&) = delete;
  FramePublisher& operator=(const FramePublisher&) = delete;

  /// Waits until a server's frame readers are matched; false on timeout.
  bool waitForServer(std::chrono::milliseconds timeout);
  /// Reliable, but it does not wait for the server: writer and server keep the last 8 frames not
  /// yet taken, so a burst faster than the server fuses overwrites the oldest. The server counts
  /// those as `dropped` in status (from the gaps in the frames' sequence numbers, so number each
  /// source's frames 0, 1, 2, ...). Pace frames to the server's fusion rate (status fuse_ms).
  /// Each grid's `observed_mask` goes with it: empty means every cell was covered (a world
  /// model's forecast); a sensor observation sets one bit per observed cell (OccupancyGrid), and
  /// the server then answers unknown where it saw nothing. A mask of the wrong size throws
  /// Error(kBadRequest) here instead of being sent to be rejected.
  void publish(const occ4d::ForecastFrame& frame);
  void publish(const occ4d::ObservedFrame& frame, const std::string& source_id, uint64_t seq);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace occ4d::client
