#pragma once
// The server's own world model: keeps the last h+1 observations per source, runs the configured
// Forecaster (model/forecast) on each new one on its own thread, and fuses the forecast like any
// other frame (source "<source>/<forecaster>"). Observations arriving faster than forecasts run
// are coalesced: the newest history is always the one forecast. A forecast from a masked
// observation carries that observation's observed-cell mask on every step (see run()).

#include <condition_variable>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <thread>

#include "occ4d/forecast/forecaster.hpp"
#include "server_extensions.hpp"

namespace occ4d::server {

class ForecastRunner : public ServerExtension {
 public:
  ForecastRunner(Occ4dServer& server, std::unique_ptr<forecast::Forecaster> forecaster);
  ~ForecastRunner() override;
  Status start() override;
  void stop() override;

  /// The newest observation history (of the source observed last); empty before any.
  std::vector<ObservedFrame> latestHistory() const;
  const forecast::Forecaster& forecaster() const { return *forecaster_; }

  /// Called on the server's ingest thread for every valid observation.
  void onObservation(const std::string& source, uint64_t seq, ObservedFrame frame);

 private:
  void run();

  Occ4dServer& server_;
  std::unique_ptr<forecast::Forecaster> forecaster_;
  mutable std::mutex mutex_;
  std::string last_source_;
  std::condition_variable cv_;
  std::map<std::string, std::deque<ObservedFrame>> history_;
  std::map<std::string, uint64_t> pending_;  // source -> seq of the newest unforecast observation
  std::map<std::string, uint64_t> forecasts_made_;
  std::map<std::string, uint64_t> last_observed_;  // source -> observation_clock_ at its newest
  uint64_t observation_clock_ = 0;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace occ4d::server
