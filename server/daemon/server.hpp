#pragma once
// occ4d-server: the DDS adapter around the map. Frames come in on one ingest thread (validated
// whole, then fused); requests are taken by one dispatch thread and answered on worker pools;
// each reply goes into its sender's own partition.

#include <dds/dds.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "cancel_book.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/server/config.hpp"
#include "occ4d/server/time_layered_map.hpp"
#include "stats.hpp"
#include "work_queue.hpp"

namespace occ4d::server {

class Occ4dServer {
 public:
  using Job = std::function<void()>;

  /// A request/reply pair of topics. `prepare` runs on the dispatch thread with the DDS sample
  /// (valid only during the call): it copies what it needs and returns the job that answers.
  struct EndpointSpec {
    std::string request_topic;
    const dds_topic_descriptor_t* request_desc = nullptr;
    std::string reply_topic;
    const dds_topic_descriptor_t* reply_desc = nullptr;
    std::function<Job(const void* request_sample)> prepare;
    bool heavy = false;  ///< runs on the planning pool
  };

  explicit Occ4dServer(ServerConfig config);
  ~Occ4dServer();

  /// Joins the domain, creates every endpoint and starts the threads.
  bool start(std::string* error);
  void stop();

  size_t addEndpoint(EndpointSpec spec);  ///< before start()
  /// Publishes `reply_sample` (of the endpoint's reply type) to `client_id` only.
  void reply(size_t endpoint, const std::string& client_id, const void* reply_sample);

  /// Validates and fuses a frame; returns kNone or why it was refused (also counted and logged).
  Validation ingestForecast(const ForecastFrame& frame);
  /// Observation hook: the forecaster runner (if any) turns observation history into forecasts.
  using ObservationHandler = std::function<void(const std::string& source, uint64_t seq, ObservedFrame frame)>;
  void setObservationHandler(ObservationHandler handler) { observation_handler_ = std::move(handler); }
  Validation ingestObservation(const std::string& source, uint64_t seq, ObservedFrame frame);

  // Operations hooks (server/persist, failover): set before start().
  /// Called on the ingesting thread after each accepted frame is fused (persistence records it).
  void setFusedFrameObserver(std::function<void(const ForecastFrame&)> observer) { fused_observer_ = std::move(observer); }
  /// Raises a source's last accepted stamp (after a restart: its older frames stay refused).
  void restoreSourceStamp(const std::string& source, double stamp);
  /// While the gate returns false, replies are not published: a hot standby keeps its map and
  /// computes, but only the active server of a failover group answers.
  void setReplyGate(std::function<bool()> gate) { reply_gate_ = std::move(gate); }

  const ServerConfig& config() const { return config_; }
  TimeLayeredMap& map() { return map_; }
  ServerStats& stats() { return stats_; }
  /// Planning requests in flight, for cancels.
  CancelBook& cancels() { return cancels_; }
  double uptimeSeconds() const;
  dds_entity_t participant() const { return participant_; }

  /// Converts a query's time to absolute: relative times are after the newest fused stamp.
  double absoluteTime(double t, bool relative) const { return relative ? map_.newestStamp() + t : t; }

 private:
  struct Endpoint {
    EndpointSpec spec;
    dds_entity_t request_topic = 0, request_reader = 0, read_condition = 0;
    dds_entity_t reply_topic = 0;
  };
  struct ClientWriters {
    dds_entity_t publisher = 0;
    std::vector<dds_entity_t> writers;  // per endpoint, created on first use
    std::chrono::steady_clock::time_point last_use;
  };

  void ingestLoop();
  void dispatchLoop();
  dds_entity_t replyWriter(size_t endpoint, const std::string& client_id);

  ServerConfig config_;
  TimeLayeredMap map_;
  ServerStats stats_;
  ObservationHandler observation_handler_;
  std::function<void(const ForecastFrame&)> fused_observer_;
  std::function<bool()> reply_gate_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();

  dds_entity_t participant_ = 0;
  dds_entity_t forecast_reader_ = 0, observation_reader_ = 0;
  dds_entity_t ingest_guard_ = 0, dispatch_guard_ = 0;
  std::vector<Endpoint> endpoints_;
  std::mutex writers_mutex_;
  std::map<std::string, ClientWriters> client_writers_;
  std::mutex source_mutex_;
  std::map<std::string, double> last_stamp_of_source_;
  CancelBook cancels_;  // before the pools: queued jobs hold its controls

  std::unique_ptr<WorkQueue> query_pool_, plan_pool_;
  std::thread ingest_thread_, dispatch_thread_;
  std::atomic<bool> running_{false};
};

}  // namespace occ4d::server
