#include "occ4d/client/publisher.hpp"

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
  }
  detail::Domain domain;
  dds_entity_t forecast_writer = 0, observation_writer = 0;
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
  if (detail::waitForMatch(writer, budget)) return;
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
  const dds_return_t rc = dds_write(impl_->observation_writer, sample.sample());
  if (rc < 0)
    throw Error(Error::Kind::kServer, std::string("cannot publish observation: ") + dds_strretcode(rc));
}

}  // namespace occ4d::client
