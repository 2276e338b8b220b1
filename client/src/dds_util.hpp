#pragma once
// Client-side DDS plumbing: a participant whose reply subscriber sits in this client's own
// partition, and request/reply channel pairs.

#include <dds/dds.h>

#include <chrono>
#include <string>
#include <thread>

#include "occ4d/client/types.hpp"
#include "occ4d/transport/participant.hpp"

namespace occ4d::client::detail {

struct Channel {
  dds_entity_t request_writer = 0;
  dds_entity_t reply_reader = 0;
  dds_entity_t read_condition = 0;
};

class Domain {
 public:
  Domain(const Options& options, const std::string& client_id) {
    std::string error;
    participant = transport::joinDomain(options.domain_id, options.builtin_config, &error);
    if (participant < 0) throw Error(Error::Kind::kNoServer, error);
    dds_qos_t* sqos = dds_create_qos();
    const std::string partition = transport::replyPartition(client_id);
    const char* parts[] = {partition.c_str()};
    dds_qset_partition(sqos, 1, parts);
    reply_subscriber = dds_create_subscriber(participant, sqos, nullptr);
    dds_delete_qos(sqos);
  }
  ~Domain() { dds_delete(participant); }
  Domain(const Domain&) = delete;
  Domain& operator=(const Domain&) = delete;

  dds_entity_t topic(const dds_topic_descriptor_t* desc, const char* name) {
    const dds_entity_t t = dds_create_topic(participant, desc, name, nullptr, nullptr);
    if (t < 0) throw Error(Error::Kind::kServer, std::string("cannot create topic ") + name + ": " + dds_strretcode(t));
    return t;
  }

  Channel channel(const dds_topic_descriptor_t* req_desc, const char* req_name, const dds_topic_descriptor_t* rep_desc,
                  const char* rep_name) {
    Channel c;
    dds_qos_t* wq = transport::makeQos(transport::Stream::kRequests);
    c.request_writer = dds_create_writer(participant, topic(req_desc, req_name), wq, nullptr);
    dds_delete_qos(wq);
    dds_qos_t* rq = transport::makeQos(transport::Stream::kReplies);
    c.reply_reader = dds_create_reader(reply_subscriber, topic(rep_desc, rep_name), rq, nullptr);
    dds_delete_qos(rq);
    c.read_condition = dds_create_readcondition(c.reply_reader, DDS_ANY_STATE);
    return c;
  }

  dds_entity_t participant = 0;
  dds_entity_t reply_subscriber = 0;
};

/// Waits until `writer` is matched by at least one reader (a server), up to `timeout`.
inline bool waitForMatch(dds_entity_t writer, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    dds_publication_matched_status_t st;
    if (dds_get_publication_matched_status(writer, &st) == DDS_RETCODE_OK && st.current_count > 0) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

}  // namespace occ4d::client::detail
