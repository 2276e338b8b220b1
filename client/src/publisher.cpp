#include "occ4d/client/publisher.hpp"

#include "dds_util.hpp"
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
void checkMask(const occ4d::OccupancyGrid& occ, const occ4d::GridSpec& grid, const std::string& where) {
  const size_t want = size_t((grid.numVoxels() + 7) / 8);
  if (occ.observed_mask.empty() || occ.observed_mask.size() == want) return;
  throw Error(Error::Kind::kBadRequest,
              where + ": observed_mask has " + std::to_string(occ.observed_mask.size()) +
                  " bytes; the grid needs " + std::to_string(want) + " (one bit per voxel) or none");
}
}  // namespace

FramePublisher::FramePublisher(Options options) : impl_(std::make_unique<Impl>(options)) {}
FramePublisher::~FramePublisher() = default;

bool FramePublisher::waitForServer(std::chrono::milliseconds timeout) {
  return detail::waitForMatch(impl_->forecast_writer, timeout) &&
         detail::waitForMatch(impl_->observation_writer, timeout);
}

void FramePublisher::publish(const occ4d::ForecastFrame& frame) {
  for (const auto& step : frame.steps)
    checkMask(step.occupancy, frame.grid, "step " + std::to_string(step.j));
  transport::ForecastFrameSample sample(frame);
  const dds_return_t rc = dds_write(impl_->forecast_writer, sample.sample());
  if (rc < 0)
    throw Error(Error::Kind::kServer, std::string("cannot publish forecast frame: ") + dds_strretcode(rc));
}

void FramePublisher::publish(const occ4d::ObservedFrame& frame, const std::string& source_id, uint64_t seq) {
  checkMask(frame.occupancy, frame.grid, "observation");
  transport::ObservationFrameSample sample(frame, source_id, seq);
  const dds_return_t rc = dds_write(impl_->observation_writer, sample.sample());
  if (rc < 0)
    throw Error(Error::Kind::kServer, std::string("cannot publish observation: ") + dds_strretcode(rc));
}

}  // namespace occ4d::client
