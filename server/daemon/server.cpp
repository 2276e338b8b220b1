#include "server.hpp"

#include <spdlog/spdlog.h>

#include <sstream>

#include "occ4d/model/fusion.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"

namespace occ4d::server {

namespace {
constexpr size_t kMaxClientWriters = 512;  // oldest idle clients lose their writers past this
constexpr uint32_t kTakeBatch = 16;
// Sources whose time order is remembered; past this the least recently heard one is forgotten
// (its next frame starts its order anew), so thousands of source ids cannot grow memory.
constexpr size_t kMaxSources = 1024;
// A frame may move the map's newest stamp at most this far ahead (s) while the map is being fed:
// one source's wild clock must not evict every layer. After kJumpIdleS of wall time with nothing
// fused (a producer restarted with a new clock), a jump is accepted.
constexpr double kMaxStampLeadS = 10.0;
constexpr double kJumpIdleS = 60.0;
// A gap in a source's sequence numbers up to this long counts as dropped frames; a longer jump
// is a producer restart or a wild counter, not a count of frames.
constexpr uint64_t kMaxCountedGap = 1000;

FrameLimits limitsForMap(FrameLimits limits, const MapParams& map) {
  limits.map_resolution = map.resolution;
  // An octree of depth 16 addresses keys 0..65535 around the world origin.
  limits.max_abs_position = std::min(limits.max_abs_position, 32767.0 * map.resolution);
  return limits;
}
}  // namespace

Occ4dServer::Occ4dServer(ServerConfig config)
    : config_(std::move(config)), limits_(limitsForMap(config_.limits, config_.map)), map_(config_.map) {}

Occ4dServer::~Occ4dServer() { stop(); }

double Occ4dServer::uptimeSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
}

size_t Occ4dServer::addEndpoint(EndpointSpec spec) {
  endpoints_.push_back(Endpoint{std::move(spec)});
  return endpoints_.size() - 1;
}

bool Occ4dServer::start(std::string* error) {
  participant_ = transport::joinDomain(config_.domain_id, true, error);
  if (participant_ < 0) return false;

  auto make_topic = [&](const dds_topic_descriptor_t* desc, const std::string& name) {
    const dds_entity_t t = dds_create_topic(participant_, desc, name.c_str(), nullptr, nullptr);
    if (t < 0) *error = "cannot create topic " + name + ": " + dds_strretcode(t);
    return t;
  };
  dds_qos_t* frames_qos = transport::makeQos(transport::Stream::kFrames);
  dds_qos_t* request_qos = transport::makeQos(transport::Stream::kRequests);
  const dds_entity_t forecast_topic = make_topic(&occ4d_msgs_ForecastFrame_desc, transport::kForecastTopic);
  const dds_entity_t observation_topic = make_topic(&occ4d_msgs_ObservationFrame_desc, transport::kObservationTopic);
  if (forecast_topic < 0 || observation_topic < 0) return false;
  // Frames are kept last-8 on both sides: a writer faster than the ingest thread overwrites its
  // oldest unacknowledged frames. Those are counted as `dropped` from the gaps they leave in
  // their source's sequence numbers (countSequenceGapLocked) and from Cyclone's lost-sample
  // status (countLostFrames).
  forecast_reader_ = dds_create_reader(participant_, forecast_topic, frames_qos, nullptr);
  observation_reader_ = dds_create_reader(participant_, observation_topic, frames_qos, nullptr);
  for (Endpoint& ep : endpoints_) {
    ep.request_topic = make_topic(ep.spec.request_desc, ep.spec.request_topic);
    ep.reply_topic = make_topic(ep.spec.reply_desc, ep.spec.reply_topic);
    if (ep.request_topic < 0 || ep.reply_topic < 0) return false;
    ep.request_reader = dds_create_reader(participant_, ep.request_topic, request_qos, nullptr);
    ep.read_condition = dds_create_readcondition(ep.request_reader, DDS_ANY_STATE);
  }
  dds_delete_qos(frames_qos);
  dds_delete_qos(request_qos);

  ingest_guard_ = dds_create_guardcondition(participant_);
  dispatch_guard_ = dds_create_guardcondition(participant_);
  query_pool_ = std::make_unique<WorkQueue>("query", config_.query_threads);
  plan_pool_ = std::make_unique<WorkQueue>("plan", config_.plan_threads, config_.plan_nice);
  running_ = true;
  ingest_thread_ = std::thread([this] { ingestLoop(); });
  dispatch_thread_ = std::thread([this] { dispatchLoop(); });
  spdlog::info(
      "occ4d-server up on DDS domain {} ({} request endpoints, map resolution {} m, layers every {} s, planner "
      "sampler {})",
      config_.domain_id, endpoints_.size(), config_.map.resolution, config_.map.layer_dt, config_.plan_sampler);
  return true;
}

void Occ4dServer::stop() {
  if (!running_.exchange(false)) return;
  dds_set_guardcondition(ingest_guard_, true);
  dds_set_guardcondition(dispatch_guard_, true);
  if (ingest_thread_.joinable()) ingest_thread_.join();
  if (dispatch_thread_.joinable()) dispatch_thread_.join();
  query_pool_->stop();
  plan_pool_->stop();
  dds_delete(participant_);
  spdlog::info("occ4d-server stopped: {} frames fused, {} rejected, {} queries served", stats_.frames_fused.load(),
               stats_.totalRejected(), stats_.queries_served.load());
}

void Occ4dServer::countRejected(const Validation& v, const char* what, const std::string& source, uint64_t seq) {
  ++stats_.rejected[size_t(v.reason)];
  spdlog::warn("rejected {} {} of '{}': {} ({})", what, seq, printableId(source), v.message, reasonName(v.reason));
}

Validation Occ4dServer::checkTimeLocked(const ForecastFrame& frame) {
  auto it = sources_.find(frame.source_id);
  if (it != sources_.end() && frame.stamp < it->second.last_stamp)
    return Validation::fail(RejectReason::kTimeBackwards, "stamp " + std::to_string(frame.stamp) +
                                                              " is older than the last accepted stamp " +
                                                              std::to_string(it->second.last_stamp) + " of the source");
  if (last_fused_ != std::chrono::steady_clock::time_point{}) {  // the map has a newest stamp
    const double newest = map_.newestStamp();
    const double idle_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - last_fused_).count();
    if (frame.stamp > newest + kMaxStampLeadS && idle_s < kJumpIdleS) {
      std::ostringstream m;
      m << "stamp " << frame.stamp << " s is " << frame.stamp - newest << " s ahead of the map's newest stamp "
        << newest << " s; frames may lead it by at most " << kMaxStampLeadS << " s while others are being fused";
      return Validation::fail(RejectReason::kStampTooFarAhead, m.str());
    }
    // The map keeps layers down to newest - history_s; a frame entirely older is fused nowhere.
    const double oldest = newest - config_.map.history_s - 1e-9;
    const double last_step_t = frame.stamp + double(frame.steps.size() - 1) * frame.dt;
    if (double(layerKey(last_step_t, config_.map.layer_dt)) * config_.map.layer_dt < oldest) {
      std::ostringstream m;
      m << "every step (up to t = " << last_step_t << " s) is older than the oldest time the map keeps ("
        << oldest << " s = newest stamp - map.history_s)";
      return Validation::fail(RejectReason::kStale, m.str());
    }
  }
  if (it == sources_.end()) {
    if (sources_.size() >= kMaxSources) {
      auto least = sources_.begin();
      for (auto c = sources_.begin(); c != sources_.end(); ++c)
        if (c->second.last_seen < least->second.last_seen) least = c;
      sources_.erase(least);
    }
    it = sources_.emplace(frame.source_id, SourceState{}).first;
    it->second.last_seq = frame.sequence;
  }
  it->second.last_stamp = frame.stamp;
  it->second.last_seen = ++source_clock_;
  return {};
}

void Occ4dServer::countSequenceGapLocked(uint64_t* last_seq, uint64_t seq) {
  if (seq > *last_seq + 1 && seq - *last_seq - 1 <= kMaxCountedGap) {
    stats_.rejected[size_t(RejectReason::kDropped)] += seq - *last_seq - 1;
    spdlog::warn("{} frames lost before the server read them (sequence {} follows {}): the producer outran ingest",
                 seq - *last_seq - 1, seq, *last_seq);
  }
  *last_seq = seq;
}

Validation Occ4dServer::ingestForecast(const ForecastFrame& frame) {
  Validation v = validateFrame(frame, limits_);
  std::unique_lock lock(source_mutex_);  // held through fusion: the time checks see the map they guard
  if (auto it = sources_.find(frame.source_id); it != sources_.end())
    countSequenceGapLocked(&it->second.last_seq, frame.sequence);
  if (v.ok()) v = checkTimeLocked(frame);
  if (!v.ok()) {
    lock.unlock();
    countRejected(v, "forecast frame", frame.source_id, frame.sequence);
    return v;
  }
  const auto t0 = std::chrono::steady_clock::now();
  FuseStats fs;
  try {
    fs = map_.fuse(frame);
  } catch (const std::exception& e) {
    // Validation bounds what a frame may allocate; should fusion still throw (bad_alloc on a
    // starved machine), the frame is counted and the server goes on.
    lock.unlock();
    v = Validation::fail(RejectReason::kInternalError, std::string("fusion failed: ") + e.what());
    countRejected(v, "forecast frame", frame.source_id, frame.sequence);
    return v;
  }
  last_fused_ = std::chrono::steady_clock::now();
  lock.unlock();
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  stats_.fuse_ms.add(ms);
  ++stats_.frames_fused;
  spdlog::debug("fused frame {} of '{}' at t={:.2f}: {} layers, {} map voxel reports, {:.1f} ms", frame.sequence,
                printableId(frame.source_id), frame.stamp, fs.layers_touched, fs.map_reports, ms);
  return v;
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
}

void Occ4dServer::ingestLoop() {
  const dds_entity_t waitset = dds_create_waitset(participant_);
  const dds_entity_t rc_forecast = dds_create_readcondition(forecast_reader_, DDS_ANY_STATE);
  const dds_entity_t rc_observation = dds_create_readcondition(observation_reader_, DDS_ANY_STATE);
  dds_waitset_attach(waitset, rc_forecast, 0);
  dds_waitset_attach(waitset, rc_observation, 1);
  dds_waitset_attach(waitset, ingest_guard_, 2);
  void* samples[kTakeBatch];
  dds_sample_info_t infos[kTakeBatch];
  while (running_) {
    dds_waitset_wait(waitset, nullptr, 0, DDS_SECS(1));
    if (!running_) break;
    // Whatever escapes a frame's handling is counted and the loop goes on: one message must not
    // end ingestion for everyone.
    try {
      for (;;) {
        samples[0] = nullptr;
        const int n = dds_take(forecast_reader_, samples, infos, kTakeBatch, kTakeBatch);
        if (n <= 0) break;
        std::vector<ForecastFrame> frames;
        try {
          for (int i = 0; i < n; ++i)
            if (infos[i].valid_data)
              frames.push_back(transport::toModel(*static_cast<occ4d_msgs_ForecastFrame*>(samples[i])));
        } catch (...) {
          dds_return_loan(forecast_reader_, samples, n);
          throw;
        }
        dds_return_loan(forecast_reader_, samples, n);
        for (auto& f : frames) {
          ingestForecast(f);
          f = ForecastFrame{};  // free each frame's voxels as soon as it is done
        }
      }
      for (;;) {
        samples[0] = nullptr;
        const int n = dds_take(observation_reader_, samples, infos, kTakeBatch, kTakeBatch);
        if (n <= 0) break;
        struct Obs {
          std::string source;
          uint64_t seq;
          ObservedFrame frame;
        };
        std::vector<Obs> obs;
        try {
          for (int i = 0; i < n; ++i) {
            if (!infos[i].valid_data) continue;
            Obs o;
            o.frame = transport::toModel(*static_cast<occ4d_msgs_ObservationFrame*>(samples[i]), &o.source, &o.seq);
            obs.push_back(std::move(o));
          }
        } catch (...) {
          dds_return_loan(observation_reader_, samples, n);
          throw;
        }
        dds_return_loan(observation_reader_, samples, n);
        for (auto& o : obs) ingestObservation(o.source, o.seq, std::move(o.frame));
      }
      countLostFrames();
    } catch (const std::exception& e) {
      ++stats_.rejected[size_t(RejectReason::kInternalError)];
      spdlog::error("ingest: a frame could not be handled: {}; going on", e.what());
    }
  }
  dds_delete(waitset);
}

void Occ4dServer::dispatchLoop() {
  const dds_entity_t waitset = dds_create_waitset(participant_);
  for (size_t i = 0; i < endpoints_.size(); ++i) dds_waitset_attach(waitset, endpoints_[i].read_condition, dds_attach_t(i));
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
          Job job = ep.spec.prepare(samples[i]);
          if (!job) continue;
          (ep.spec.heavy ? plan_pool_ : query_pool_)->push(std::move(job));
        }
        dds_return_loan(ep.request_reader, samples, n);
      }
    }
  }
  dds_delete(waitset);
}

dds_entity_t Occ4dServer::replyWriter(size_t endpoint, const std::string& client_id) {
  std::lock_guard lock(writers_mutex_);
  auto it = client_writers_.find(client_id);
  if (it == client_writers_.end()) {
    if (client_writers_.size() >= kMaxClientWriters) {
      auto oldest = client_writers_.begin();
      for (auto c = client_writers_.begin(); c != client_writers_.end(); ++c)
        if (c->second.last_use < oldest->second.last_use) oldest = c;
      dds_delete(oldest->second.publisher);
      client_writers_.erase(oldest);
    }
    ClientWriters cw;
    dds_qos_t* pqos = dds_create_qos();
    const std::string partition = transport::replyPartition(client_id);
    const char* parts[] = {partition.c_str()};
    dds_qset_partition(pqos, 1, parts);
    cw.publisher = dds_create_publisher(participant_, pqos, nullptr);
    dds_delete_qos(pqos);
    cw.writers.assign(endpoints_.size(), 0);
    it = client_writers_.emplace(client_id, std::move(cw)).first;
  }
  ClientWriters& cw = it->second;
  cw.last_use = std::chrono::steady_clock::now();
  if (cw.writers[endpoint] == 0) {
    dds_qos_t* wqos = transport::makeQos(transport::Stream::kReplies);
    cw.writers[endpoint] = dds_create_writer(cw.publisher, endpoints_[endpoint].reply_topic, wqos, nullptr);
    dds_delete_qos(wqos);
  }
  return cw.writers[endpoint];
}

void Occ4dServer::reply(size_t endpoint, const std::string& client_id, const void* reply_sample) {
  const dds_entity_t writer = replyWriter(endpoint, client_id);
  const dds_return_t rc = dds_write(writer, reply_sample);
  if (rc < 0) spdlog::warn("reply to '{}' on {} failed: {}", client_id, endpoints_[endpoint].spec.reply_topic, dds_strretcode(rc));
}

}  // namespace occ4d::server
