#pragma once
// occ4d-server: the DDS adapter around the map. Frames come in on one ingest thread (validated
// whole, then fused); requests are taken by one dispatch thread and answered on worker pools;
// each reply goes into its sender's own partition.

#include <dds/dds.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "cancel_book.hpp"
#include "frame_inbox.hpp"
#include "occ4d/model/reply_status.hpp"
#include "occ4d/model/status.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/server/config.hpp"
#include "occ4d/server/map_clock.hpp"
#include "occ4d/server/time_layered_map.hpp"
#include "stats.hpp"
#include "work_queue.hpp"

namespace occ4d::server {

/// The sender of a request, kept until its reply is written. The dispatch thread fills it from the
/// request header (validated: requests with a bad client id are counted and dropped, they have
/// no partition to be answered in) and the DDS sample info.
struct RequestMeta {
  std::string client_id;
  uint64_t session = 0;
  uint64_t seq = 0;
  uint64_t nonce = 0;
  /// DDS instance handle of the participant that wrote the request (0 = unknown): cancels are
  /// honoured only from it, and the first reply waits until its reader matched.
  uint64_t participant = 0;
  std::chrono::steady_clock::time_point received = std::chrono::steady_clock::now();
  std::shared_ptr<RequestControl> control;  ///< planning requests: lets the client cancel
  /// "<client_id>.<session>": what reply writers and the cancel book know a client process by.
  std::string clientKey() const;
};

/// The largest DDS sample the server lets Cyclone carry, in and out (Internal/MaxSampleSize of
/// its built-in config): twice the largest of what `config` allows in a frame
/// (transport::largestFrameSampleBytes) and in a reply (box voxels, a streamed export or render,
/// flow results), and at least 4 MiB for every other request. Within it a frame over the limits
/// still gets its verdict with the reason; a sample beyond it is dropped by Cyclone before it is
/// reassembled, so that no peer can make the server hold more (issue 30 D4).
uint64_t maxSampleBytes(const ServerConfig& config);

class Occ4dServer {
 public:
  using Job = std::function<void()>;

  /// A request/reply pair of topics. `prepare` runs on the dispatch thread with the DDS sample
  /// (valid only during the call) and its sender: it decodes and validates the request
  /// (request_validation.hpp), copies what it needs and returns the job that answers. The job
  /// replies itself; if prepare or the job throws, the server answers "server error" for it.
  struct EndpointSpec {
    std::string request_topic;
    const dds_topic_descriptor_t* request_desc = nullptr;
    std::string reply_topic;
    const dds_topic_descriptor_t* reply_desc = nullptr;
    std::function<Job(const void* request_sample, const RequestMeta& meta)> prepare;
    bool heavy = false;  ///< runs on the planning pool
    /// Says whether this request is cheap enough to be answered on the dispatch thread itself
    /// (null: never), which saves a single-point query the hop to a worker thread. Only done when
    /// the client's reply writer already matched and no frame is being applied.
    std::function<bool(const void* request_sample)> answer_inline = nullptr;
  };

  explicit Occ4dServer(ServerConfig config);
  ~Occ4dServer();

  /// Joins the domain, creates every endpoint and starts the threads.
  Status start();
  void stop();

  size_t addEndpoint(EndpointSpec spec);  ///< before start()
  /// The endpoints added so far (the fuzzers decode requests through their `prepare`).
  size_t endpointCount() const { return endpoints_.size(); }
  const EndpointSpec& endpointSpec(size_t i) const { return endpoints_.at(i).spec; }
  /// Publishes `reply_sample` (of the endpoint's reply type) to the sender of `meta` only.
  /// `stream_bytes` > 0: a streamed export or render of that many bytes. A session holds at most
  /// one such reply its reader has not acknowledged (a second one waits up to kStreamAckWait for
  /// the first's acknowledgement, then is refused), all sessions together at most
  /// requests.max_unacked_stream_mb.
  void reply(size_t endpoint, const RequestMeta& meta, const void* reply_sample, size_t stream_bytes = 0);
  /// A reply with header only (every other field empty): for failures that escaped a job.
  void replyError(size_t endpoint, const RequestMeta& meta, ReplyStatus status, const std::string& error);

  /// Validates and fuses a frame; returns kNone or why it was refused (also counted and logged).
  /// The time rule (MapClock) decides whether it moves the map's present; `role` overrides that
  /// decision only (a snapshot's frames are restored as they were fused), never the stamp checks.
  Validation ingestForecast(const ForecastFrame& frame, std::optional<FrameClock> role = std::nullopt);
  /// Observation hook: the forecaster runner (if any) turns observation history into forecasts.
  using ObservationHandler =
      std::function<void(const std::string& source, uint64_t seq, ObservedFrame frame)>;
  void setObservationHandler(ObservationHandler handler) { observation_handler_ = std::move(handler); }
  Validation ingestObservation(const std::string& source, uint64_t seq, ObservedFrame frame);

  // Operations hooks (server/persist, failover): set before start().
  /// Called on the ingesting thread after each accepted frame is fused, with whether it moved the
  /// map's present (persistence records both).
  void setFusedFrameObserver(std::function<void(const ForecastFrame&, FrameClock)> observer) {
    fused_observer_ = std::move(observer);
  }
  /// Raises a source's last accepted stamp (after a restart: its older frames stay refused), if
  /// live ingest could have accepted it (MapClock::restoreSourceStamp); else why not.
  Validation restoreSourceStamp(const std::string& source, double stamp);
  /// While the gate returns false, replies are not published: a hot standby keeps its map and
  /// computes, but only the active server of a failover group answers.
  void setReplyGate(std::function<bool()> gate) { reply_gate_ = std::move(gate); }

  const ServerConfig& config() const { return config_; }
  /// The time rule's bounds (docs/PROTOCOL.md "Time rule"), fixed at construction.
  const ClockRules& clockRules() const { return clock_.rules(); }
  /// The frame limits in force: config_.limits with the map's resolution and reach filled in.
  const FrameLimits& limits() const { return limits_; }
  /// Counts (per reason) and logs a frame the server could not take; `what` names its kind.
  void countRejected(const Validation& v, const char* what, const std::string& source, uint64_t seq);
  /// Tells the producer of a frame read from DDS what became of it (occ4d_frame_ack).
  void sendAck(const std::string& source, uint64_t seq, bool observation, const Validation& v);
  TimeLayeredMap& map() { return map_; }
  ServerStats& stats() { return stats_; }
  /// Planning requests in flight, for cancels.
  CancelBook& cancels() { return cancels_; }
  double uptimeSeconds() const;
  /// Occupancy / box / flow requests waiting for a query worker, and being answered by one now.
  QueueLoad queryLoad() const;
  dds_entity_t participant() const { return participant_; }

 private:
  struct Endpoint {
    EndpointSpec spec;
    dds_entity_t request_topic = 0, request_reader = 0, read_condition = 0;
    dds_entity_t reply_topic = 0;
  };
  struct ClientWriters {
    dds_entity_t publisher = 0;
    std::vector<dds_entity_t> writers;  // per endpoint, created on the client's first request
    std::vector<char> matched;          // per endpoint: its writer has matched the client's reader
    std::chrono::steady_clock::time_point last_use;
    // The last streamed reply, while its reader has not acknowledged it (stream_writer 0: none).
    dds_entity_t stream_writer = 0;
    size_t stream_bytes = 0;
    std::chrono::steady_clock::time_point stream_written;
  };

  /// A request whose sender's reply reader has not matched yet: it waits here, costing no
  /// worker, until it matched (then it is queued for a worker) or kReaderMatchWait passed.
  struct Parked {
    size_t endpoint = 0;
    RequestMeta meta;
    Job job;
    dds_entity_t writer = 0;
    std::chrono::steady_clock::time_point deadline;
    uint32_t seen_total = UINT32_MAX;  // readers ever matched when last checked (skips re-checks)
  };

  void ingestLoop();
  void dispatchLoop();
  /// Moves parked requests on: to a worker once their reader matched, dropped when it never did.
  void matchLoop();
  /// Queues a request's job on its pool, or refuses it when the pool's queue is full.
  void submit(size_t endpoint, const RequestMeta& meta, Job job);
  /// Parks a request until `writer` matched its sender's reader (bounded: kMaxParked).
  void park(size_t endpoint, const RequestMeta& meta, dds_entity_t writer, Job job);
  /// Whether `writer` has matched a reader of `participant` now (never waits); `seen_total`
  /// caches the matched-reader count of the last negative check.
  bool readerMatched(dds_entity_t writer, uint64_t participant, uint32_t* seen_total);
  /// Deletes the writers of a session none of whose readers ever matched (its parked requests
  /// expired): a flood of sessions that never read costs no writers once it stops.
  void forgetUnmatchedSession(const std::string& key);
  /// Whether a streamed reply of `bytes` may be written to `meta`'s session now; if not, refuses
  /// it (answered with the reason) and returns false.
  bool admitStream(size_t endpoint, const RequestMeta& meta, size_t bytes);
  /// Whether `meta`'s session still has a streamed reply of this endpoint unacknowledged past
  /// kStreamAckWait; if so, refuses the request before it is run (dispatch thread).
  bool streamStalled(size_t endpoint, const RequestMeta& meta);
  /// Forgets streamed replies their readers acknowledged since; deletes the writers of a session
  /// whose reader left with one unacknowledged (what they hold goes with them). Match thread.
  void sweepStreams();
  bool sweepStreamsLocked();  // true when a departed session's writers were deleted
  /// Decodes one request sample and queues its job (dispatch thread).
  void dispatchOne(size_t endpoint, const void* sample, const dds_sample_info_t& info);
  /// The writer of `endpoint` into the sender's partition (created on first use; created early by
  /// the dispatch thread so that matching runs while the job is queued).
  dds_entity_t replyWriter(size_t endpoint, const RequestMeta& meta, bool* matched);
  uint64_t participantOf(dds_entity_t reader, dds_instance_handle_t publication);

  void countLostFrames();
  /// A frame the inbox dropped: moves its source's sequence number on (it is counted once, there).
  void traceDropped(const FrameInbox::Entry& trace, bool observation);
  /// Counts the frames missing between a source's last sequence number and `seq` as dropped.
  void countSequenceGapLocked(uint64_t* last_seq, uint64_t seq);

  ServerConfig config_;
  FrameLimits limits_;
  TimeLayeredMap map_;
  ServerStats stats_;
  ObservationHandler observation_handler_;
  std::function<void(const ForecastFrame&, FrameClock)> fused_observer_;
  std::function<bool()> reply_gate_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();

  dds_entity_t participant_ = 0;
  dds_entity_t forecast_reader_ = 0, observation_reader_ = 0;
  dds_entity_t ack_writer_ = 0;  // the verdict on each frame read, for its producer (occ4d_frame_ack)
  dds_entity_t ingest_guard_ = 0, dispatch_guard_ = 0;
  std::vector<Endpoint> endpoints_;
  std::mutex writers_mutex_;
  std::map<std::string, ClientWriters> client_writers_;
  std::mutex source_mutex_;                                          // guards clock_ and observation_seq_
  std::map<dds_instance_handle_t, uint64_t> participant_of_writer_;  // dispatch thread only
  MapClock clock_;  // time order per source and the map's present (docs/PROTOCOL.md "Time rule")
  std::map<std::string, uint64_t> observation_seq_;  // last sequence number per observation source
  uint64_t lost_counted_ = 0;                        // frames the DDS reader lost or refused, already counted
  // Frames wait here between their DDS reader and the ingest thread (frame_inbox.hpp).
  static constexpr size_t kInboxFrames = 256;
  static constexpr uint64_t kInboxBytes = uint64_t(512) << 20;
  FrameInbox forecast_inbox_{kInboxFrames, kInboxBytes}, observation_inbox_{kInboxFrames, kInboxBytes};
  uint64_t inbox_dropped_counted_ = 0;  // inbox drops already counted
  CancelBook cancels_;                  // before the pools: queued jobs hold its controls

  std::unique_ptr<WorkQueue> query_pool_, plan_pool_;
  std::mutex park_mutex_;
  std::condition_variable park_cv_;
  std::deque<Parked> parked_;  // oldest first
  std::thread ingest_thread_, dispatch_thread_, match_thread_;
  std::atomic<bool> running_{false};
};

}  // namespace occ4d::server
