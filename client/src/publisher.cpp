#include "occ4d/client/publisher.hpp"

#include <atomic>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <tuple>

#include "dds_util.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/transport/convert.hpp"

namespace occ4d::client {

struct FramePublisher::Impl {
  explicit Impl(const Options& o)
      : domain(detail::checkedOptions(o), o.client_id.empty() ? transport::makeClientId() : o.client_id) {
    dds_qos_t* q = transport::makeQos(transport::Stream::kFrames);
    forecast_writer = dds_create_writer(
        domain.participant, domain.topic(&occ4d_msgs_ForecastFrame_desc, transport::kForecastTopic), q,
        nullptr);
    observation_writer = dds_create_writer(
        domain.participant, domain.topic(&occ4d_msgs_ObservationFrame_desc, transport::kObservationTopic), q,
        nullptr);
    dds_delete_qos(q);
    // The server's verdicts, taken as they arrive (a listener): the reader's history is shared
    // with every other producer's verdicts and would overwrite ours if left to the caller's pace.
    dds_qos_t* aq = transport::makeQos(transport::Stream::kFrameAcks);
    // Published before the listener exists and read first by every callback: Cyclone's own
    // synchronisation is invisible to ThreadSanitizer (as FrameInbox::wake_ in the server), so
    // without it the members' construction here and a callback's use of them look like a race.
    constructed.store(true, std::memory_order_release);
    dds_listener_t* listener = dds_create_listener(this);
    dds_lset_data_available(
        listener, [](dds_entity_t reader, void* self) { static_cast<Impl*>(self)->takeAcks(reader); });
    ack_reader = dds_create_reader(
        domain.participant, domain.topic(&occ4d_msgs_FrameAck_desc, transport::kFrameAckTopic), aq, listener);
    dds_delete_listener(listener);
    dds_delete_qos(aq);
  }
  ~Impl() {
    dds_delete(ack_reader);  // first: no callback runs into a half-destroyed Impl
    // Cyclone has waited for every callback; this makes that visible to ThreadSanitizer.
    static_cast<void>(callbacks_done.load(std::memory_order_acquire));
  }

  using Key = std::tuple<bool, std::string, uint64_t>;  // (observation, source, seq)
  void sent(const Key& key) {
    std::lock_guard lock(mutex);
    sources.insert(std::get<1>(key));
  }
  void takeAcks(dds_entity_t reader) {
    if (!constructed.load(std::memory_order_acquire)) return;  // never: set before the reader exists
    constexpr int kBatch = 32;
    void* samples[kBatch] = {};
    dds_sample_info_t infos[kBatch];
    for (;;) {
      const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
      if (n <= 0) break;
      std::lock_guard lock(mutex);
      for (dds_return_t i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto* a = static_cast<const occ4d_msgs_FrameAck*>(samples[i]);
        if (!a->source_id || !sources.count(a->source_id)) continue;  // another producer's
        Verdict v{a->accepted, a->reason ? a->reason : "", a->message ? a->message : ""};
        const Key key{a->observation, a->source_id, a->seq};
        if (v.accepted) {
          ++counts.accepted;
        } else {
          ++counts.refused;
          counts.last_refusal = std::string(a->observation ? "observation " : "forecast frame ") +
                                std::to_string(a->seq) + " of '" + a->source_id + "': " + v.reason + ": " +
                                v.message;
        }
        if (received.emplace(key, std::move(v)).second) order.push_back(key);
        while (order.size() > kKept) {
          received.erase(order.front());
          order.pop_front();
        }
      }
      dds_return_loan(reader, samples, n);
      arrived.notify_all();
    }
    callbacks_done.fetch_add(1, std::memory_order_release);
  }

  static constexpr size_t kKept = 4096;
  std::atomic<bool> ack_match_waited{false};
  std::atomic<bool> constructed{false};     // see the constructor
  std::atomic<uint64_t> callbacks_done{0};  // see the destructor
  detail::Domain domain;
  dds_entity_t forecast_writer = 0, observation_writer = 0, ack_reader = 0;
  mutable std::mutex mutex;
  std::condition_variable arrived;
  std::set<std::string> sources;  // the ids this publisher sent frames as
  std::map<Key, Verdict> received;
  std::deque<Key> order;  // oldest first, for the bound
  Verdicts counts;
};

namespace {
/// The server's own frame checks (occ4d/model/validation.hpp), as a producer can make them.
void requireValid(const Validation& v, const std::string& what) {
  if (v.ok()) return;
  throw Error(Error::Kind::kBadRequest, what + " not sent: the server would refuse it as " +
                                            std::string(reasonName(v.reason)) + ": " + v.message);
}
}  // namespace

FramePublisher::FramePublisher(Options options)
    : impl_(std::make_unique<Impl>(options)), options_(std::move(options)) {}
FramePublisher::~FramePublisher() = default;

bool FramePublisher::waitForServer(std::chrono::milliseconds timeout) {
  return detail::waitForMatch(impl_->forecast_writer, timeout) &&
         detail::waitForMatch(impl_->observation_writer, timeout);
}

void FramePublisher::requireReader(bool forecasts, const std::string& what) {
  const dds_entity_t writer = forecasts ? impl_->forecast_writer : impl_->observation_writer;
  const std::chrono::milliseconds budget =
      options_.connect_timeout.count() > 0 ? options_.connect_timeout : options_.timeout;
  if (detail::waitForMatch(writer, budget)) {
    // The verdict of a frame sent before the server's ack writer matched our reader would be
    // lost: wait for that match too, once (a server without verdicts costs one budget).
    if (!impl_->ack_match_waited.exchange(true)) {
      static_cast<void>(detail::waitForReaderMatch(impl_->ack_reader, budget));
    }
    return;
  }
  throw Error(Error::Kind::kNoServer,
              what + " not sent: no occ4d-server reads " + (forecasts ? "forecasts" : "observations") +
                  " on DDS domain " + std::to_string(options_.domain_id) + " (waited " +
                  std::to_string(budget.count()) + " ms); is occ4d-server running with the same --domain?");
}

void FramePublisher::publish(const occ4d::ForecastFrame& frame) {
  const std::string what = "forecast frame " + std::to_string(frame.sequence);
  requireValid(validateFrame(frame, FrameLimits::forProducers()), what);
  requireReader(true, what);
  transport::ForecastFrameSample sample(frame);
  impl_->sent({false, frame.source_id, frame.sequence});
  const dds_return_t rc = dds_write(impl_->forecast_writer, sample.sample());
  if (rc < 0)
    throw Error(Error::Kind::kServer, std::string("cannot publish forecast frame: ") + dds_strretcode(rc));
}

void FramePublisher::publish(const occ4d::ObservedFrame& frame, const std::string& source_id, uint64_t seq) {
  const std::string what = "observation " + std::to_string(seq);
  const FrameLimits limits = FrameLimits::forProducers();
  requireValid(validateSourceId(source_id, limits), what);
  requireValid(validateObserved(frame, limits), what);
  requireReader(false, what);
  transport::ObservationFrameSample sample(frame, source_id, seq);
  impl_->sent({true, source_id, seq});
  const dds_return_t rc = dds_write(impl_->observation_writer, sample.sample());
  if (rc < 0)
    throw Error(Error::Kind::kServer, std::string("cannot publish observation: ") + dds_strretcode(rc));
}

std::optional<FramePublisher::Verdict> FramePublisher::verdict(const std::string& source_id, uint64_t seq,
                                                               std::chrono::milliseconds timeout,
                                                               bool observation) const {
  const Impl::Key key{observation, source_id, seq};
  std::unique_lock lock(impl_->mutex);
  if (!impl_->arrived.wait_for(lock, timeout, [&] { return impl_->received.count(key) > 0; }))
    return std::nullopt;
  return impl_->received.at(key);
}

FramePublisher::Verdicts FramePublisher::verdicts() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->counts;
}

}  // namespace occ4d::client
