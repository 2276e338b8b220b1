#pragma once
// Frames written to occ4d-server without the publisher's checks: client::FramePublisher refuses
// a frame the server would refuse (the server's own validation runs in it first), so tests of
// the server's refusals write the same samples (transport's conversion of the model frame) with
// a bare DDS writer, as a producer that does not use occ4d's client library would.

#include <dds/dds.h>

#include <chrono>
#include <stdexcept>
#include <string>
#include <thread>

#include "occ4d/model/frame.hpp"
#include "occ4d/transport/convert.hpp"
#include "occ4d/transport/participant.hpp"
#include "raw_dds.hpp"

namespace occ4d::testing {

class UncheckedFrameWriter {
 public:
  explicit UncheckedFrameWriter(int domain) {
    const StatusOr<dds_entity_t> joined = transport::joinDomain(domain, true);
    if (!joined.ok()) throw std::runtime_error(joined.status().message);
    participant_ = *joined;
    dds_qos_t* q = transport::makeQos(transport::Stream::kFrames);
    forecasts_ = dds_create_writer(participant_,
                                   dds_create_topic(participant_, &occ4d_msgs_ForecastFrame_desc,
                                                    transport::kForecastTopic, nullptr, nullptr),
                                   q, nullptr);
    observations_ = dds_create_writer(participant_,
                                      dds_create_topic(participant_, &occ4d_msgs_ObservationFrame_desc,
                                                       transport::kObservationTopic, nullptr, nullptr),
                                      q, nullptr);
    dds_delete_qos(q);
    if (forecasts_ < 0 || observations_ < 0) throw std::runtime_error("cannot create the frame writers");
  }
  ~UncheckedFrameWriter() { dds_delete(participant_); }
  UncheckedFrameWriter(const UncheckedFrameWriter&) = delete;
  UncheckedFrameWriter& operator=(const UncheckedFrameWriter&) = delete;

  /// Both writers matched by a server's readers.
  bool waitForServer(std::chrono::milliseconds timeout) const {
    return waitPublicationMatched(forecasts_, timeout) && waitPublicationMatched(observations_, timeout);
  }
  void publish(const ForecastFrame& frame) const {
    const transport::ForecastFrameSample sample(frame);
    if (dds_write(forecasts_, sample.sample()) < 0) throw std::runtime_error("dds_write failed");
  }
  void publish(const ObservedFrame& frame, const std::string& source_id, uint64_t seq) const {
    const transport::ObservationFrameSample sample(frame, source_id, seq);
    if (dds_write(observations_, sample.sample()) < 0) throw std::runtime_error("dds_write failed");
  }
  /// A sample as it is (a fuzzer's, bent past what the model can hold); dds_write's result.
  dds_return_t write(const occ4d_msgs_ForecastFrame& sample) const { return dds_write(forecasts_, &sample); }
  dds_return_t write(const occ4d_msgs_ObservationFrame& sample) const {
    return dds_write(observations_, &sample);
  }

 private:
  dds_entity_t participant_ = 0, forecasts_ = 0, observations_ = 0;
};

}  // namespace occ4d::testing
