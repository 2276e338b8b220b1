#include "server.hpp"

#include <dds/ddsi/ddsi_serdata.h>
#include <malloc.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstddef>
#include <cstring>
#include <sstream>

#include "occ4d/model/fusion.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "occ4d/transport/reply_status.hpp"
#include "occ4d_common.h"
#include "request_validation.hpp"
#include "thread_setup.hpp"

namespace occ4d::server {

namespace {
constexpr size_t kMaxClientWriters = 512;  // oldest idle clients lose their writers past this
constexpr uint32_t kTakeBatch = 16;
// Sources whose time order is remembered; past this the least recently heard one is forgotten
// (its next frame starts its order anew), so thousands of source ids cannot grow memory.
constexpr size_t kMaxSources = 1024;
// A gap in a source's sequence numbers up to this long counts as dropped frames; a longer jump
// is a producer restart or a wild counter, not a count of frames.
constexpr uint64_t kMaxCountedGap = 1000;

/// The time rule (docs/PROTOCOL.md "Time rule"); the bounds other than the map's are fixed.
ClockRules clockRulesFor(const MapParams& map) {
  ClockRules rules;
  rules.history_s = map.history_s;
  rules.layer_dt = map.layer_dt;
  rules.max_sources = kMaxSources;
  return rules;
}

FrameLimits limitsForMap(FrameLimits limits, const MapParams& map) {
  limits.map_resolution = map.resolution;
  // An octree of depth 16 addresses keys 0..65535 around the world origin.
  limits.max_abs_position = std::min(limits.max_abs_position, 32767.0 * map.resolution);
  return limits;
}
/// How long a first reply waits for the client's reader to match its new writer (discovery of
/// the new writer can take seconds on a loaded host with many clients starting at once).
constexpr auto kReaderMatchWait = std::chrono::seconds(10);
/// Requests waiting for their sender's reader to match, at most (the oldest are dropped past
/// this), and per session: a flood of sessions that never read cannot hold the memory.
constexpr size_t kMaxParked = 256;
constexpr size_t kMaxParkedPerSession = 16;
/// How long a streamed reply waits for the session's previous one to be acknowledged before it is
/// refused (a 64 MB reply crosses loopback in well under a second; a client that takes its
/// replies acknowledges by then).
constexpr auto kStreamAckWait = std::chrono::seconds(2);
/// Why a session's request or reply is refused while its previous streamed reply of `bytes` is
/// unacknowledged after kStreamAckWait (the same words from streamStalled and admitStream).
std::string unackedStreamReason(const char* what, size_t bytes) {
  return std::string(what) + ": this session's previous streamed reply (" + std::to_string(bytes >> 20) +
         " MB) is still not acknowledged by its reader after " +
         std::to_string(std::chrono::duration_cast<std::chrono::seconds>(kStreamAckWait).count()) +
         " s; take your replies (the server keeps at most one unacknowledged streamed reply per session)";
}
/// How often the match thread forgets acknowledged streamed replies.
constexpr auto kStreamSweep = std::chrono::milliseconds(100);
/// How often parked requests are checked for their reader.
constexpr auto kMatchPoll = std::chrono::milliseconds(2);
/// Writers of a client session unused this long are deleted (the process is likely gone).
constexpr auto kIdleClientWriters = std::chrono::minutes(10);
constexpr size_t kStartupNodeBytes = size_t(64) << 20;  // node memory faulted in at start
}  // namespace

uint64_t maxSampleBytes(const ServerConfig& config) {
  constexpr uint64_t kMiB = 1024 * 1024;
  constexpr uint64_t kBoxVoxelBytes = 32;    // Vec3 of doubles, a float, a byte, padding
  constexpr uint64_t kFlowResultBytes = 96;  // three Vec3s, class, state, probability, padding
  const RequestLimits& r = config.requests;
  const uint64_t largest_reply =
      std::max({uint64_t(r.max_box_voxels) * kBoxVoxelBytes, uint64_t(r.max_points) * kFlowResultBytes,
                uint64_t(r.max_stream_mb * double(kMiB)) + kMiB});  // + paths and headers of the layers
  const uint64_t largest = std::max(transport::largestFrameSampleBytes(config.limits), largest_reply);
  return std::min<uint64_t>(std::max<uint64_t>(2 * largest, 4 * kMiB), 2147483647u);
}

std::string RequestMeta::clientKey() const {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(session));
  return client_id + "." + hex;
}

Occ4dServer::Occ4dServer(ServerConfig config)
    : config_(std::move(config)),
      limits_(limitsForMap(config_.limits, config_.map)),
      map_(config_.map),
      clock_(clockRulesFor(config_.map)) {}

Occ4dServer::~Occ4dServer() { stop(); }

double Occ4dServer::uptimeSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
}

QueueLoad Occ4dServer::queryLoad() const {
  if (!query_pool_) return {};
  return {uint32_t(query_pool_->pending()), uint32_t(query_pool_->running())};
}

size_t Occ4dServer::addEndpoint(EndpointSpec spec) {
  endpoints_.push_back(Endpoint{std::move(spec)});
  return endpoints_.size() - 1;
}

Status Occ4dServer::start() {
  // The first frame into an empty map creates every leaf it reports: fault in node memory for a
  // real-sized frame now (a coarse sweep into the 0.2 m map makes ~30 MB of nodes) rather than
  // while the first frame holds the map's writer lock (issue 29 item 3). Later frames prepare
  // their own (TimeLayeredMap::fuse).
  NodeArena::prepare(kStartupNodeBytes);
  dds_qos_t* participant_qos = nullptr;
  if (config_.security_enabled)  // DDS Security: docs/OPERATIONS.md
    participant_qos = transport::makeSecureParticipantQos(
        {config_.security_identity_ca, config_.security_identity_certificate, config_.security_private_key,
         config_.security_permissions_ca, config_.security_governance, config_.security_permissions});
  const StatusOr<dds_entity_t> joined = transport::joinDomain(
      config_.domain_id, true, participant_qos, transport::ParticipantRole::kServer, maxSampleBytes(config_));
  if (participant_qos) dds_delete_qos(participant_qos);
  if (!joined.ok()) return joined.status();
  participant_ = *joined;

  std::string topic_error;
  auto make_topic = [&](const dds_topic_descriptor_t* desc, const std::string& name) {
    const dds_entity_t t = dds_create_topic(participant_, desc, name.c_str(), nullptr, nullptr);
    if (t < 0) topic_error = "cannot create topic " + name + ": " + dds_strretcode(t);
    return t;
  };
  dds_qos_t* frames_qos = transport::makeQos(transport::Stream::kFrames);
  dds_qos_t* request_qos = transport::makeQos(transport::Stream::kRequests);
  const dds_entity_t forecast_topic = make_topic(&occ4d_msgs_ForecastFrame_desc, transport::kForecastTopic);
  const dds_entity_t observation_topic =
      make_topic(&occ4d_msgs_ObservationFrame_desc, transport::kObservationTopic);
  if (forecast_topic < 0 || observation_topic < 0) return Status::error(topic_error);
  // Frames are kept last-8 on both sides. The server's readers never overwrite one: each sample
  // is taken into an inbox as it arrives (frame_inbox.hpp), which drops the oldest when full and
  // counts it. A writer faster than its reader's acknowledgements overwrites its oldest
  // unacknowledged frames: those are counted as `dropped` from the gaps they leave in their
  // source's sequence numbers (countSequenceGapLocked) and from Cyclone's lost-sample status
  // (countLostFrames).
  ingest_guard_ = dds_create_guardcondition(participant_);
  {
    const dds_entity_t ack_topic = make_topic(&occ4d_msgs_FrameAck_desc, transport::kFrameAckTopic);
    if (ack_topic < 0) return Status::error(topic_error);
    dds_qos_t* ack_qos = transport::makeQos(transport::Stream::kFrameAcks);
    ack_writer_ = dds_create_writer(participant_, ack_topic, ack_qos, nullptr);
    dds_delete_qos(ack_qos);
    if (ack_writer_ < 0)
      return Status::error(std::string("cannot create the frame ack writer: ") + dds_strretcode(ack_writer_));
  }
  forecast_reader_ = dds_create_reader(participant_, forecast_topic, frames_qos, nullptr);
  observation_reader_ = dds_create_reader(participant_, observation_topic, frames_qos, nullptr);
  forecast_inbox_.attach(forecast_reader_, ingest_guard_);
  observation_inbox_.attach(observation_reader_, ingest_guard_);
  for (Endpoint& ep : endpoints_) {
    ep.request_topic = make_topic(ep.spec.request_desc, ep.spec.request_topic);
    ep.reply_topic = make_topic(ep.spec.reply_desc, ep.spec.reply_topic);
    if (ep.request_topic < 0 || ep.reply_topic < 0) return Status::error(topic_error);
    ep.request_reader = dds_create_reader(participant_, ep.request_topic, request_qos, nullptr);
    ep.read_condition = dds_create_readcondition(ep.request_reader, DDS_ANY_STATE);
  }
  dds_delete_qos(frames_qos);
  dds_delete_qos(request_qos);

  dispatch_guard_ = dds_create_guardcondition(participant_);
  // The threads a query crosses get a short scheduler slice (config query_slice_us): Cyclone's
  // receive threads (started with the participant), the dispatch thread and the query workers.
  const int slice_us = config_.query_slice_us;
  if (slice_us > 0)
    for (const pid_t tid : threadsNamed("recv"))
      if (!setThreadSlice(tid, slice_us))
        spdlog::debug("the scheduler refused a {} us slice for DDS receive thread {}", slice_us, tid);
  query_pool_ = std::make_unique<WorkQueue>("query", config_.query_threads, 0, slice_us);
  plan_pool_ = std::make_unique<WorkQueue>("plan", config_.plan_threads, config_.plan_nice);
  running_ = true;
  ingest_thread_ = std::thread([this] {
    nameThisThread("ingest");
    ingestLoop();
  });
  dispatch_thread_ = std::thread([this, slice_us] {
    nameThisThread("dispatch");
    if (slice_us > 0) setThreadSlice(0, slice_us);
    dispatchLoop();
  });
  match_thread_ = std::thread([this] {
    nameThisThread("match");
    matchLoop();
  });
  spdlog::info(
      "occ4d-server up on DDS domain {} ({} request endpoints, map resolution {} m, layers every {} s, "
      "planner {})",
      config_.domain_id, endpoints_.size(), config_.map.resolution, config_.map.layer_dt,
      plannerDescription(config_));
  return Status::success();
}

void Occ4dServer::stop() {
  if (!running_.exchange(false)) return;
  dds_set_guardcondition(ingest_guard_, true);
  dds_set_guardcondition(dispatch_guard_, true);
  if (ingest_thread_.joinable()) ingest_thread_.join();
  if (dispatch_thread_.joinable()) dispatch_thread_.join();
  park_cv_.notify_all();
  if (match_thread_.joinable()) match_thread_.join();
  query_pool_->stop();
  plan_pool_->stop();
  dds_delete(participant_);
  spdlog::info("occ4d-server stopped: {} frames fused, {} rejected, {} queries served",
               stats_.frames_fused.load(), stats_.totalRejected(), stats_.queries_served.load());
}

void Occ4dServer::countRejected(const Validation& v, const char* what, const std::string& source,
                                uint64_t seq) {
  ++stats_.rejected[size_t(v.reason)];
  spdlog::warn("rejected {} {} of '{}': {} ({})", what, seq, printableId(source), v.message,
               reasonName(v.reason));
}

void Occ4dServer::sendAck(const std::string& source, uint64_t seq, bool observation, const Validation& v) {
  const std::string reason = v.ok() ? std::string() : std::string(reasonName(v.reason));
  // Bounded like the server's other echoes of what a producer sent: an oversized id or message
  // costs the ack stream nothing (the id is checked by then; the cut is for refused ids).
  const std::string id = source.substr(0, 256), message = v.message.substr(0, 1024);
  occ4d_msgs_FrameAck ack{};
  ack.source_id = const_cast<char*>(id.c_str());
  ack.seq = seq;
  ack.observation = observation;
  ack.accepted = v.ok();
  ack.reason = const_cast<char*>(reason.c_str());
  ack.message = const_cast<char*>(message.c_str());
  if (const dds_return_t rc = dds_write(ack_writer_, &ack); rc < 0)
    spdlog::debug("frame ack for {} of '{}' not sent: {}", seq, printableId(id), dds_strretcode(rc));
}

void Occ4dServer::countSequenceGapLocked(uint64_t* last_seq, uint64_t seq) {
  if (seq > *last_seq + 1 && seq - *last_seq - 1 <= kMaxCountedGap) {
    stats_.rejected[size_t(RejectReason::kDropped)] += seq - *last_seq - 1;
    spdlog::warn(
        "{} frames lost before the server read them (sequence {} follows {}): the producer outran ingest",
        seq - *last_seq - 1, seq, *last_seq);
  }
  *last_seq = seq;
}

Validation Occ4dServer::ingestForecast(const ForecastFrame& frame, std::optional<FrameClock> role) {
  Validation v = validateFrame(frame, limits_);
  std::unique_lock lock(source_mutex_);  // held through fusion: the time checks see the map they guard
  if (uint64_t* last_seq = clock_.lastSequence(frame.source_id))
    countSequenceGapLocked(last_seq, frame.sequence);
  TimeVerdict time;
  if (v.ok()) {
    const auto present = map_.empty() ? std::nullopt : std::optional<double>(map_.newestStamp());
    time = clock_.admit(frame, present, std::chrono::steady_clock::now(), role);
    v = time.verdict;
  }
  if (!v.ok()) {
    lock.unlock();
    countRejected(v, "forecast frame", frame.source_id, frame.sequence);
    return v;
  }
  const auto t0 = std::chrono::steady_clock::now();
  FuseStats fs;
  try {
    fs = map_.fuse(frame, time.clock);
  } catch (const std::exception& e) {
    // Validation bounds what a frame may allocate; should fusion still throw (bad_alloc on a
    // starved machine), the frame is counted and the server goes on.
    lock.unlock();
    v = Validation::fail(RejectReason::kInternalError, std::string("fusion failed: ") + e.what());
    countRejected(v, "forecast frame", frame.source_id, frame.sequence);
    return v;
  }
  clock_.markFused(std::chrono::steady_clock::now());
  lock.unlock();
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  stats_.fuse_ms.add(ms);
  stats_.newest_fused_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                               std::chrono::steady_clock::now().time_since_epoch())
                               .count();
  ++stats_.frames_fused;
  spdlog::debug(
      "fused frame {} of '{}' at t={:.2f}: {} layers, {} map voxel reports, {} new leaves, {:.1f} ms ({:.1f} "
      "resampling, {:.1f} preparing node memory, {:.1f} under the writer lock, {:.1f} freeing expired "
      "layers)",
      frame.sequence, printableId(frame.source_id), frame.stamp, fs.layers_touched, fs.map_reports,
      fs.new_leaves, ms, fs.prepare_ms, fs.memory_ms, fs.apply_ms, fs.cleanup_ms);
  if (fused_observer_) fused_observer_(frame, time.clock);
  return v;
}

Validation Occ4dServer::restoreSourceStamp(const std::string& source, double stamp) {
  std::lock_guard lock(source_mutex_);
  return clock_.restoreSourceStamp(source, stamp,
                                   map_.empty() ? std::nullopt : std::optional<double>(map_.newestStamp()));
}

Validation Occ4dServer::ingestObservation(const std::string& source, uint64_t seq, ObservedFrame frame) {
  Validation v = validateSourceId(source, limits_);
  if (v.ok()) {
    std::lock_guard lock(source_mutex_);
    auto it = observation_seq_.find(source);
    if (it != observation_seq_.end()) {
      countSequenceGapLocked(&it->second, seq);
    } else {
      if (observation_seq_.size() >= kMaxSources) observation_seq_.clear();  // bounded; gaps restart
      observation_seq_.emplace(source, seq);
    }
  }
  if (v.ok()) v = validateObserved(frame, limits_);
  if (!v.ok()) {
    countRejected(v, "observation", source, seq);
    return v;
  }
  ++stats_.observations_received;
  if (observation_handler_) observation_handler_(source, seq, std::move(frame));
  return v;
}

void Occ4dServer::countLostFrames() {
  // Cyclone counts samples a reader lost (gaps a reliable writer could no longer fill, e.g. a
  // KEEP_LAST writer that overwrote frames the server had not acknowledged yet) and samples it
  // refused for its resource limits (those are sent again: back-pressure, not loss).
  uint64_t lost = 0;
  for (const dds_entity_t reader : {forecast_reader_, observation_reader_}) {
    dds_sample_lost_status_t st{};
    if (dds_get_sample_lost_status(reader, &st) == DDS_RETCODE_OK) lost += st.total_count;
  }
  if (lost > lost_counted_) {
    stats_.rejected[size_t(RejectReason::kDropped)] += lost - lost_counted_;
    spdlog::warn("{} frames were lost before the server could read them (writers outran the ingest thread)",
                 lost - lost_counted_);
    lost_counted_ = lost;
  }
  // Frames the inboxes dropped when full: one line per burst (per ingest round).
  const uint64_t dropped = forecast_inbox_.dropped() + observation_inbox_.dropped();
  if (dropped > inbox_dropped_counted_) {
    stats_.rejected[size_t(RejectReason::kDropped)] += dropped - inbox_dropped_counted_;
    spdlog::warn(
        "{} frames were dropped, oldest first, before they could be fused: more than {} frames or {} MiB "
        "waited (the producers outran fusion; {} dropped since the start)",
        dropped - inbox_dropped_counted_, kInboxFrames, kInboxBytes >> 20, dropped);
    inbox_dropped_counted_ = dropped;
  }
}

void Occ4dServer::ingestLoop() {
  const dds_entity_t waitset = dds_create_waitset(participant_);
  dds_waitset_attach(waitset, ingest_guard_, 0);  // set by the frame inboxes and by stop()
  // Whatever escapes a frame's handling is counted and the loop goes on with the next frame: one
  // message must not end ingestion for everyone (nor take the rest of its batch with it).
  auto guarded = [this](auto&& handle) {
    try {
      handle();
    } catch (const std::exception& e) {
      ++stats_.rejected[size_t(RejectReason::kInternalError)];
      spdlog::error("ingest: a frame could not be handled: {}; going on", e.what());
    }
  };
  // A forecast frame is decoded into one C sample and converted into one ForecastFrame that
  // live as long as this loop: their sequences and vectors keep their capacity from frame to
  // frame (Cyclone reuses a sequence buffer that is large enough), so a fine frame's ~60 MB of
  // voxels are not allocated, page-faulted and unmapped twice over per frame. What is freed (the
  // serialized sample) is freed after the frame was fused and acknowledged.
  occ4d_msgs_ForecastFrame sample{};
  struct FreedAtExit {
    occ4d_msgs_ForecastFrame* s;
    ~FreedAtExit() { dds_sample_free(s, &occ4d_msgs_ForecastFrame_desc, DDS_FREE_CONTENTS); }
  } sample_freed{&sample};
  ForecastFrame frame;
  auto releaseSample = [&sample] {
    dds_sample_free(&sample, &occ4d_msgs_ForecastFrame_desc, DDS_FREE_CONTENTS);
    sample = occ4d_msgs_ForecastFrame{};
  };
  auto forecast = [this, &sample, &frame, &releaseSample](FrameInbox::Entry& e) {
    if (!e.data) return traceDropped(e, false);
    using Clock = std::chrono::steady_clock;
    auto ms = [](Clock::time_point a, Clock::time_point b) {
      return std::chrono::duration<double, std::milli>(b - a).count();
    };
    // Where a frame's time goes before and around fusion (debug): written (the writer's source
    // timestamp) -> taken off the reader -> taken by this thread -> decoded -> converted -> fused.
    const double since_written_ms = double(dds_time() - e.data->timestamp.v) * 1e-6;
    const Clock::time_point t_take = Clock::now();
    struct Unref {
      ddsi_serdata* d;
      ~Unref() { ddsi_serdata_unref(d); }
    } serialized{e.data};
    if (!ddsi_serdata_to_sample(e.data, &sample, nullptr, nullptr)) {
      releaseSample();
      throw std::runtime_error("a frame sample could not be decoded");
    }
    const Clock::time_point t_decoded = Clock::now();
    transport::toModel(sample, &frame);
    const Clock::time_point t_converted = Clock::now();
    const Validation v = ingestForecast(frame);
    const Clock::time_point t_ingested = Clock::now();
    sendAck(frame.source_id, frame.sequence, false, v);  // a refusal is counted and logged there
    const Clock::time_point t_acked = Clock::now();
    spdlog::debug(
        "frame {} of '{}': taken off its reader {:.1f} ms after it was written, {:.1f} ms in the inbox, "
        "{:.1f} ms decoding, {:.1f} ms converting, {:.1f} ms validating and fusing, {:.1f} ms acknowledging",
        frame.sequence, printableId(frame.source_id), since_written_ms - ms(e.arrived, t_take),
        ms(e.arrived, t_take), ms(t_take, t_decoded), ms(t_decoded, t_converted), ms(t_converted, t_ingested),
        ms(t_ingested, t_acked));
    if (!v.ok()) {
      // A refused frame (perhaps the largest the limits let through, from a hostile peer) leaves
      // no buffers behind: what is kept is as large as the frames the map accepted.
      releaseSample();
      frame = ForecastFrame();
    }
  };
  auto observation = [this](FrameInbox::Entry& e) {
    if (!e.data) return traceDropped(e, true);
    std::string source;
    uint64_t seq = 0;
    ObservedFrame o;
    decodeSample<occ4d_msgs_ObservationFrame>(
        e.data, &occ4d_msgs_ObservationFrame_desc,
        [&](const auto& msg) { o = transport::toModel(msg, &source, &seq); });
    sendAck(source, seq, true, ingestObservation(source, seq, std::move(o)));  // a refusal is counted there
  };
  while (running_) {
    dds_waitset_wait(waitset, nullptr, 0, DDS_SECS(1));
    dds_set_guardcondition(ingest_guard_, false);  // what arrives from here on sets it again
    if (!running_) break;
    for (auto batch = forecast_inbox_.take(kTakeBatch); !batch.empty();
         batch = forecast_inbox_.take(kTakeBatch))
      for (FrameInbox::Entry& e : batch) guarded([&] { forecast(e); });
    for (auto batch = observation_inbox_.take(kTakeBatch); !batch.empty();
         batch = observation_inbox_.take(kTakeBatch))
      for (FrameInbox::Entry& e : batch) guarded([&] { observation(e); });
    guarded([this] { countLostFrames(); });
  }
  dds_delete(waitset);
}

void Occ4dServer::traceDropped(const FrameInbox::Entry& trace, bool observation) {
  if (!trace.identified) return;
  // The frame is counted as dropped by countLostFrames (from the inbox); here its sequence
  // number only moves its source on, so that the gap it leaves is not counted a second time.
  std::lock_guard lock(source_mutex_);
  if (observation) {
    if (auto it = observation_seq_.find(trace.source); it != observation_seq_.end())
      countSequenceGapLocked(&it->second, trace.seq);
  } else if (uint64_t* last_seq = clock_.lastSequence(trace.source)) {
    countSequenceGapLocked(last_seq, trace.seq);
  }
}

void Occ4dServer::dispatchLoop() {
  const dds_entity_t waitset = dds_create_waitset(participant_);
  for (size_t i = 0; i < endpoints_.size(); ++i)
    dds_waitset_attach(waitset, endpoints_[i].read_condition, dds_attach_t(i));
  dds_waitset_attach(waitset, dispatch_guard_, dds_attach_t(endpoints_.size()));
  std::vector<dds_attach_t> triggered(endpoints_.size() + 1);
  void* samples[kTakeBatch];
  dds_sample_info_t infos[kTakeBatch];
  while (running_) {
    const dds_return_t nt = dds_waitset_wait(waitset, triggered.data(), triggered.size(), DDS_SECS(1));
    if (!running_) break;
    for (dds_return_t t = 0; t < nt; ++t) {
      const size_t e = size_t(triggered[size_t(t)]);
      if (e >= endpoints_.size()) continue;
      Endpoint& ep = endpoints_[e];
      for (;;) {
        samples[0] = nullptr;
        const int n = dds_take(ep.request_reader, samples, infos, kTakeBatch, kTakeBatch);
        if (n <= 0) break;
        for (int i = 0; i < n; ++i) {
          if (!infos[i].valid_data) continue;
          try {
            dispatchOne(e, samples[i], infos[i]);
          } catch (const std::exception& ex) {
            // Nothing may end the dispatch thread: count it and take the next request.
            ++stats_.worker_failures;
            spdlog::error("{}: dispatching a request failed: {}", ep.spec.request_topic, ex.what());
          }
        }
        dds_return_loan(ep.request_reader, samples, n);
      }
    }
  }
  dds_delete(waitset);
}

void Occ4dServer::dispatchOne(size_t e, const void* sample, const dds_sample_info_t& info) {
  Endpoint& ep = endpoints_[e];
  // Every request type starts with its RequestHeader.
  const auto& header = *static_cast<const occ4d_msgs_RequestHeader*>(sample);
  RequestIdentity who;
  const RequestVerdict id_ok = decodeIdentity(header, &who);
  if (!id_ok.ok()) {
    // No partition can carry a reply to this id: count it and say so (rate-limited).
    if (stats_.bad_client_ids.fetch_add(1) % 1000 == 0)
      spdlog::warn("dropped a {} request: {} (not answered: the client id names no reply partition)",
                   ep.spec.request_topic, id_ok.message);
    return;
  }
  RequestMeta meta;
  meta.client_id = std::move(who.client_id);
  meta.session = who.session;
  meta.seq = who.seq;
  meta.nonce = who.nonce;
  meta.participant = participantOf(ep.request_reader, info.publication_handle);
  bool matched = false;
  const dds_entity_t writer = replyWriter(e, meta, &matched);  // start matching now
  if (matched && streamStalled(e, meta)) return;               // refused there, before it costs a worker
  Job job;
  try {
    job = ep.spec.prepare(sample, meta);
  } catch (const std::exception& ex) {
    ++stats_.worker_failures;
    spdlog::error("{} request {} of '{}' failed while decoded: {}", ep.spec.request_topic, meta.seq,
                  meta.client_id, ex.what());
    const std::string why = std::string("server error: ") + ex.what();
    job = [this, e, meta, why] { replyError(e, meta, ReplyStatus::kServerError, why); };
  }
  if (!job) return;
  // A failure that escapes the job is counted and still answered.
  auto guarded = [this, e, meta, job = std::move(job)]() {
    if (!running_) {
      // SIGTERM: queued work is answered at once instead of run (the server stops promptly).
      replyError(e, meta, ReplyStatus::kServerError, "server is shutting down; the request was not run");
      return;
    }
    try {
      job();
    } catch (const std::exception& ex) {
      ++stats_.worker_failures;
      spdlog::error("{} request {} of '{}' failed: {}", endpoints_[e].spec.request_topic, meta.seq,
                    meta.client_id, ex.what());
      replyError(e, meta, ReplyStatus::kServerError, std::string("server error: ") + ex.what());
    } catch (...) {
      ++stats_.worker_failures;
      replyError(e, meta, ReplyStatus::kServerError, "server error: unknown exception");
    }
  };
  if (!matched && writer >= 0) {
    // The sender's reply reader has not matched this writer yet (a new session, or one that never
    // reads): the request waits beside the workers, not on one (matchLoop). A reply written
    // before the match would be lost (replies are volatile).
    park(e, meta, writer, std::move(guarded));
    return;
  }
  // A cheap query whose reply can go out at once (writer matched, no frame holding the map's
  // writer lock) is answered here: the hop to a worker was a third of a single-point round trip.
  // Not while planning work is queued or running: back-to-back queries answered here then took
  // the CPU from the planners (occ4d-bench plan: plans/s halved); they wait in the pool instead.
  if (!ep.spec.heavy && ep.spec.answer_inline && ep.spec.answer_inline(sample) && !map_.applying() &&
      cancels_.queuedAndRunning() == std::pair<size_t, size_t>{0, 0}) {
    guarded();
    return;
  }
  submit(e, meta, std::move(guarded));
}

void Occ4dServer::submit(size_t e, const RequestMeta& meta, Job job) {
  const bool heavy = endpoints_[e].spec.heavy;
  WorkQueue& pool = heavy ? *plan_pool_ : *query_pool_;
  const size_t max_pending = heavy ? config_.requests.plan_queue_max : config_.requests.query_queue_max;
  if (pool.tryPush(std::move(job), max_pending)) return;
  if (stats_.queue_full.fetch_add(1) % 100 == 0)
    spdlog::warn("refused {} request {} of '{}': {} requests wait for a {} worker (requests.{}_queue_max)",
                 endpoints_[e].spec.request_topic, meta.seq, meta.client_id, max_pending,
                 heavy ? "planning" : "query", heavy ? "plan" : "query");
  replyError(e, meta, ReplyStatus::kServerError,
             "server busy: " + std::to_string(max_pending) + " requests already wait for a " +
                 (heavy ? "planning" : "query") + " worker (requests." + (heavy ? "plan" : "query") +
                 "_queue_max); try again later");
}

void Occ4dServer::park(size_t e, const RequestMeta& meta, dds_entity_t writer, Job job) {
  const std::string key = meta.clientKey();
  std::vector<Parked> dropped;  // destroyed outside the lock
  {
    std::lock_guard lock(park_mutex_);
    size_t of_session = 0;
    for (const Parked& p : parked_) of_session += p.meta.clientKey() == key;
    if (of_session >= kMaxParkedPerSession || parked_.size() >= kMaxParked) {
      // The oldest of the session (or of all): nearest to giving up on its reader anyway.
      auto victim = parked_.begin();
      if (of_session >= kMaxParkedPerSession)
        while (victim->meta.clientKey() != key) ++victim;
      dropped.push_back(std::move(*victim));
      parked_.erase(victim);
    }
    Parked p;
    p.endpoint = e;
    p.meta = meta;
    p.job = std::move(job);
    p.writer = writer;
    p.deadline = std::chrono::steady_clock::now() + kReaderMatchWait;
    parked_.push_back(std::move(p));
  }
  park_cv_.notify_one();
  for (const Parked& d : dropped)
    if (stats_.no_reader.fetch_add(1) % 100 == 0)
      spdlog::warn("dropped {} request {} of '{}': too many requests wait for their client's reader to match",
                   endpoints_[d.endpoint].spec.request_topic, d.meta.seq, d.meta.client_id);
}

void Occ4dServer::matchLoop() {
  std::vector<Parked> ready, expired;
  auto last_sweep = std::chrono::steady_clock::now();
  while (running_) {
    if (std::chrono::steady_clock::now() - last_sweep >= kStreamSweep) {
      sweepStreams();
      last_sweep = std::chrono::steady_clock::now();
    }
    {
      std::unique_lock lock(park_mutex_);
      if (parked_.empty())
        park_cv_.wait_for(lock, kStreamSweep);
      else
        park_cv_.wait_for(lock, kMatchPoll);
      if (!running_) break;
      const auto now = std::chrono::steady_clock::now();
      for (auto it = parked_.begin(); it != parked_.end();) {
        if (readerMatched(it->writer, it->meta.participant, &it->seen_total)) {
          ready.push_back(std::move(*it));
          it = parked_.erase(it);
        } else if (now >= it->deadline) {
          expired.push_back(std::move(*it));
          it = parked_.erase(it);
        } else {
          ++it;
        }
      }
    }
    for (Parked& p : ready) {
      {
        std::lock_guard lock(writers_mutex_);
        auto it = client_writers_.find(p.meta.clientKey());
        if (it != client_writers_.end() && it->second.writers[p.endpoint] == p.writer)
          it->second.matched[p.endpoint] = 1;
      }
      submit(p.endpoint, p.meta, std::move(p.job));
    }
    ready.clear();
    for (const Parked& p : expired) {
      if (stats_.no_reader.fetch_add(1) % 100 == 0)
        spdlog::warn(
            "request {} of '{}' on {} not answered: the client's reply reader did not match within {} s "
            "(client gone, or it never reads; {} such requests so far)",
            p.meta.seq, p.meta.client_id, endpoints_[p.endpoint].spec.request_topic,
            std::chrono::duration_cast<std::chrono::seconds>(kReaderMatchWait).count(),
            stats_.no_reader.load());
      bool more = false;
      {
        std::lock_guard lock(park_mutex_);
        for (const Parked& q : parked_) more = more || q.meta.clientKey() == p.meta.clientKey();
      }
      if (!more) forgetUnmatchedSession(p.meta.clientKey());
    }
    expired.clear();
  }
}

void Occ4dServer::sweepStreams() {
  bool released = false;
  {
    std::lock_guard lock(writers_mutex_);
    released = sweepStreamsLocked();
  }
  // The departed session's replies were freed, but malloc keeps freed memory in its arenas:
  // return it to the system (issue 30 D2: "not freed after it left"). Rare, and outside the lock.
  if (released) ::malloc_trim(0);
}

bool Occ4dServer::sweepStreamsLocked() {
  bool released = false;
  for (auto it = client_writers_.begin(); it != client_writers_.end();) {
    ClientWriters& cw = it->second;
    dds_publication_matched_status_t st{};
    if (cw.stream_writer != 0 &&
        (dds_get_publication_matched_status(cw.stream_writer, &st) != DDS_RETCODE_OK ||
         st.current_count == 0)) {
      // Its reader left (or the writer is gone) with a streamed reply unacknowledged: the
      // session's writers go now, not after kIdleClientWriters, and what they held with them.
      // Checked before the acknowledgement: with no reader left, dds_wait_for_acks has nothing
      // to wait for and succeeds, and this branch was never reached.
      spdlog::info("client '{}' left with a streamed reply of {} MB unacknowledged; its writers are deleted",
                   it->first, cw.stream_bytes >> 20);
      dds_delete(cw.publisher);
      it = client_writers_.erase(it);
      released = true;
      continue;
    }
    if (cw.stream_writer != 0 && dds_wait_for_acks(cw.stream_writer, 0) == DDS_RETCODE_OK) {
      cw.stream_writer = 0;
      cw.stream_bytes = 0;
    }
    ++it;
  }
  return released;
}

bool Occ4dServer::streamStalled(size_t endpoint, const RequestMeta& meta) {
  dds_entity_t previous = 0;
  size_t previous_bytes = 0;
  {
    std::lock_guard lock(writers_mutex_);
    auto it = client_writers_.find(meta.clientKey());
    if (it == client_writers_.end()) return false;
    const ClientWriters& cw = it->second;
    // Only a request of the endpoint whose streamed reply is unacknowledged, once the wait for
    // its acknowledgement is over.
    if (cw.stream_writer == 0 || cw.stream_writer != cw.writers[endpoint] ||
        std::chrono::steady_clock::now() - cw.stream_written < kStreamAckWait)
      return false;
    previous = cw.stream_writer;
    previous_bytes = cw.stream_bytes;
  }
  if (dds_wait_for_acks(previous, 0) == DDS_RETCODE_OK) return false;  // the sweep forgets it
  const std::string why = unackedStreamReason("request not run", previous_bytes);
  if (stats_.unread_streams.fetch_add(1) % 100 == 0)
    spdlog::warn("{} request {} of '{}': {}", endpoints_[endpoint].spec.request_topic, meta.seq,
                 meta.client_id, why);
  replyError(endpoint, meta, ReplyStatus::kServerError, why);
  return true;
}

bool Occ4dServer::admitStream(size_t endpoint, const RequestMeta& meta, size_t bytes) {
  const std::string key = meta.clientKey();
  dds_entity_t previous = 0;
  size_t previous_bytes = 0;
  std::chrono::steady_clock::time_point written;
  {
    std::lock_guard lock(writers_mutex_);
    auto it = client_writers_.find(key);
    if (it == client_writers_.end()) return true;
    previous = it->second.stream_writer;
    previous_bytes = it->second.stream_bytes;
    written = it->second.stream_written;
  }
  std::string why;
  if (previous != 0) {
    // Waits for the previous streamed reply's acknowledgement, up to kStreamAckWait after it was
    // written: a client that takes its replies costs nothing here, one that does not costs a
    // worker this wait once (later ones find it expired at once).
    const auto left = kStreamAckWait - (std::chrono::steady_clock::now() - written);
    const dds_duration_t wait =
        left.count() > 0 ? dds_duration_t(std::chrono::duration_cast<std::chrono::nanoseconds>(left).count())
                         : 0;
    if (dds_wait_for_acks(previous, wait) == DDS_RETCODE_OK) {
      std::lock_guard lock(writers_mutex_);
      auto it = client_writers_.find(key);
      if (it != client_writers_.end() && it->second.stream_writer == previous) {
        it->second.stream_writer = 0;
        it->second.stream_bytes = 0;
      }
    } else {
      why = unackedStreamReason("streamed reply not sent", previous_bytes);
    }
  }
  if (why.empty()) {
    const size_t bound = size_t(config_.requests.max_unacked_stream_mb * double(1 << 20));
    size_t held = 0;
    {
      std::lock_guard lock(writers_mutex_);
      for (const auto& [k, cw] : client_writers_) held += k == key ? 0 : cw.stream_bytes;
    }
    if (held + bytes > bound)
      why =
          "server busy: " + std::to_string(held >> 20) +
          " MB of streamed replies wait for their clients' acknowledgement (requests.max_unacked_stream_mb " +
          std::to_string(bound >> 20) + "); try again later";
  }
  if (why.empty()) return true;
  if (stats_.unread_streams.fetch_add(1) % 100 == 0)
    spdlog::warn("reply {} to '{}' on {}: {}", meta.seq, meta.client_id,
                 endpoints_[endpoint].spec.reply_topic, why);
  replyError(endpoint, meta, ReplyStatus::kServerError, why);
  return false;
}

void Occ4dServer::forgetUnmatchedSession(const std::string& key) {
  std::lock_guard lock(writers_mutex_);
  auto it = client_writers_.find(key);
  if (it == client_writers_.end()) return;
  for (char m : it->second.matched)
    if (m) return;  // it did read once: its writers stay (idle ones go after kIdleClientWriters)
  dds_delete(it->second.publisher);
  client_writers_.erase(it);
}

uint64_t Occ4dServer::participantOf(dds_entity_t reader, dds_instance_handle_t publication) {
  auto it = participant_of_writer_.find(publication);
  if (it != participant_of_writer_.end()) return it->second;
  uint64_t participant = 0;
  if (dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, publication)) {
    participant = ep->participant_instance_handle;
    dds_builtintopic_free_endpoint(ep);
  }
  if (participant_of_writer_.size() > 65536) participant_of_writer_.clear();  // writers come and go
  if (participant != 0) participant_of_writer_[publication] = participant;
  return participant;
}

dds_entity_t Occ4dServer::replyWriter(size_t endpoint, const RequestMeta& meta, bool* matched) {
  std::lock_guard lock(writers_mutex_);
  const std::string key = meta.clientKey();
  auto it = client_writers_.find(key);
  if (it == client_writers_.end()) {
    const auto now = std::chrono::steady_clock::now();
    for (auto c = client_writers_.begin(); c != client_writers_.end();) {
      if (now - c->second.last_use > kIdleClientWriters) {
        dds_delete(c->second.publisher);
        c = client_writers_.erase(c);
      } else {
        ++c;
      }
    }
    if (client_writers_.size() >= kMaxClientWriters) {
      auto oldest = client_writers_.begin();
      for (auto c = client_writers_.begin(); c != client_writers_.end(); ++c)
        if (c->second.last_use < oldest->second.last_use) oldest = c;
      dds_delete(oldest->second.publisher);
      client_writers_.erase(oldest);
    }
    ClientWriters cw;
    dds_qos_t* pqos = dds_create_qos();
    const std::string partition = transport::replyPartition(meta.client_id, meta.session);
    const char* parts[] = {partition.c_str()};
    dds_qset_partition(pqos, 1, parts);
    cw.publisher = dds_create_publisher(participant_, pqos, nullptr);
    dds_delete_qos(pqos);
    // Every endpoint's writer at once: they all match the client's readers in parallel from its
    // first request on, so a later first request on another endpoint need not wait.
    dds_qos_t* wqos = transport::makeQos(transport::Stream::kReplies);
    for (const Endpoint& ep : endpoints_)
      cw.writers.push_back(dds_create_writer(cw.publisher, ep.reply_topic, wqos, nullptr));
    dds_delete_qos(wqos);
    cw.matched.assign(endpoints_.size(), 0);
    it = client_writers_.emplace(key, std::move(cw)).first;
  }
  ClientWriters& cw = it->second;
  cw.last_use = std::chrono::steady_clock::now();
  *matched = cw.matched[endpoint] != 0;
  return cw.writers[endpoint];
}

bool Occ4dServer::readerMatched(dds_entity_t writer, uint64_t participant, uint32_t* seen_total) {
  dds_publication_matched_status_t st{};
  if (dds_get_publication_matched_status(writer, &st) != DDS_RETCODE_OK || st.current_count == 0)
    return false;
  if (participant == 0) return true;
  if (st.total_count == *seen_total) return false;  // no reader matched since the last look
  std::vector<dds_instance_handle_t> handles(64);
  const dds_return_t n = dds_get_matched_subscriptions(writer, handles.data(), handles.size());
  for (dds_return_t i = 0; i < n && size_t(i) < handles.size(); ++i)
    if (dds_builtintopic_endpoint_t* ep = dds_get_matched_subscription_data(writer, handles[size_t(i)])) {
      const bool theirs = ep->participant_instance_handle == participant;
      dds_builtintopic_free_endpoint(ep);
      if (theirs) return true;
    }
  *seen_total = st.total_count;
  return false;
}

void Occ4dServer::reply(size_t endpoint, const RequestMeta& meta, const void* reply_sample,
                        size_t stream_bytes) {
  // A standby of a failover group stays silent; its writer exists, matched, for a quick takeover.
  if (reply_gate_ && !reply_gate_()) return;
  bool matched = false;
  const dds_entity_t writer = replyWriter(endpoint, meta, &matched);
  if (writer < 0) {
    spdlog::warn("no reply writer for '{}' on {}: {}", meta.client_id, endpoints_[endpoint].spec.reply_topic,
                 dds_strretcode(writer));
    return;
  }
  // Requests are run once their sender's reader matched (dispatchOne, matchLoop); a reply never
  // waits here for a reader. Unmatched now, the reader went (or its writer was recycled): the
  // reply is written all the same and reaches no one.
  (void)matched;
  if (stream_bytes > 0 && !admitStream(endpoint, meta, stream_bytes)) return;
  // Every reply type starts with its ReplyHeader: count the reply by its status (refusals by reason).
  const int32_t wire = static_cast<const occ4d_msgs_ReplyHeader*>(reply_sample)->status;
  ++stats_.replies[size_t(replyStatusFromWire(wire))];
  const auto write_start = std::chrono::steady_clock::now();
  const dds_return_t rc = dds_write(writer, reply_sample);
  const auto write_ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now() - write_start)
          .count();
  if (write_ms > 500)
    spdlog::warn("reply {} to '{}' on {}: writing it took {} ms ({})", meta.seq, meta.client_id,
                 endpoints_[endpoint].spec.reply_topic, write_ms, rc < 0 ? dds_strretcode(rc) : "written");
  if (stream_bytes > 0 && rc >= 0) {
    std::lock_guard lock(writers_mutex_);
    auto it = client_writers_.find(meta.clientKey());
    if (it != client_writers_.end()) {
      it->second.stream_writer = writer;
      it->second.stream_bytes = stream_bytes;
      it->second.stream_written = std::chrono::steady_clock::now();
    }
  }
  if (rc < 0)
    spdlog::warn("reply to '{}' on {} failed: {}", meta.client_id, endpoints_[endpoint].spec.reply_topic,
                 dds_strretcode(rc));
}

void Occ4dServer::replyError(size_t endpoint, const RequestMeta& meta, ReplyStatus status,
                             const std::string& error) {
  // Every reply type starts with its ReplyHeader; a zeroed sample is valid (null strings are
  // written as empty ones, empty sequences have no buffer).
  const dds_topic_descriptor_t* desc = endpoints_[endpoint].spec.reply_desc;
  std::vector<std::max_align_t> storage(
      (desc->m_size + sizeof(std::max_align_t) - 1) / sizeof(std::max_align_t) + 1);
  std::memset(storage.data(), 0, storage.size() * sizeof(std::max_align_t));
  auto* header = reinterpret_cast<occ4d_msgs_ReplyHeader*>(storage.data());
  header->client_id = const_cast<char*>(meta.client_id.c_str());
  header->session = meta.session;
  header->seq = meta.seq;
  header->nonce = meta.nonce;
  header->status = transport::toWire(status);
  header->error = const_cast<char*>(error.c_str());
  header->server_time_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - meta.received).count();
  reply(endpoint, meta, storage.data());
}

}  // namespace occ4d::server
