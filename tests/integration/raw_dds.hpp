#pragma once
// A hostile (or just careless) peer written against occ4d's IDL with the raw Cyclone DDS C API:
// it sets every header field itself, so tests can send what the client library never would
// (bad client ids, forged replies, cancels in another client's name) to a real occ4d-server.

#include <dds/dds.h>

#include <chrono>
#include <cstring>
#include <map>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "occ4d/transport/participant.hpp"
#include "occ4d_common.h"

namespace occ4d::testing {

/// Whether a reader matched `writer` within `timeout` (polled every 5 ms).
inline bool waitPublicationMatched(dds_entity_t writer, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    dds_publication_matched_status_t st{};
    if (dds_get_publication_matched_status(writer, &st) == DDS_RETCODE_OK && st.current_count > 0)
      return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

/// One request/reply endpoint pair of occ4d.
struct RawEndpoint {
  const dds_topic_descriptor_t* request_desc;
  const char* request_topic;
  const dds_topic_descriptor_t* reply_desc;
  const char* reply_topic;
};

/// What came back for one request: the reply header's fields (the body is not decoded).
struct RawReply {
  bool received = false;
  int32_t status = -1;
  std::string error;
  uint64_t seq = 0, session = 0, nonce = 0;
};

class RawPeer {
 public:
  /// Joins `domain` with occ4d's built-in config; replies are read in `reply_partition`
  /// (a hostile peer may pass a wildcard such as "occ4d.client.*").
  RawPeer(int domain, std::string reply_partition) : partition_(std::move(reply_partition)) {
    const StatusOr<dds_entity_t> joined = transport::joinDomain(domain, true);
    if (!joined.ok()) throw std::runtime_error(joined.status().message);
    participant_ = *joined;
    dds_qos_t* q = dds_create_qos();
    const char* parts[] = {partition_.c_str()};
    dds_qset_partition(q, 1, parts);
    subscriber_ = dds_create_subscriber(participant_, q, nullptr);
    publisher_ = dds_create_publisher(participant_, q, nullptr);
    dds_delete_qos(q);
  }
  ~RawPeer() { dds_delete(participant_); }
  RawPeer(const RawPeer&) = delete;
  RawPeer& operator=(const RawPeer&) = delete;

  dds_entity_t participant() const { return participant_; }

  /// Writes `request` (a sample of ep.request_desc) as is, after its writer matched a server.
  bool send(const RawEndpoint& ep, const void* request,
            std::chrono::milliseconds match_timeout = std::chrono::seconds(20)) {
    Channel& c = channel(ep);
    if (!waitMatched(c.writer, match_timeout)) return false;
    return dds_write(c.writer, request) >= 0;
  }

  /// Waits for a reply with header seq `seq` on ep's reply topic.
  RawReply await(const RawEndpoint& ep, uint64_t seq, std::chrono::milliseconds timeout) {
    Channel& c = channel(ep);
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      drain(c);
      auto it = c.replies.find(seq);
      if (it != c.replies.end()) {
        RawReply r = it->second;
        c.replies.erase(it);
        return r;
      }
      if (std::chrono::steady_clock::now() >= deadline) return {};
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  /// Every reply read so far on ep's reply topic (taken; for snoopers).
  std::vector<RawReply> takeAll(const RawEndpoint& ep) {
    Channel& c = channel(ep);
    drain(c);
    std::vector<RawReply> out;
    for (auto& [seq, r] : c.replies) out.push_back(r);
    c.replies.clear();
    return out;
  }

  /// Creates the reply reader now (so that it matches before anything is asked).
  void listen(const RawEndpoint& ep) { channel(ep); }

  /// A writer of ep's REPLY topic in this peer's partition: for forging replies.
  dds_entity_t replyWriter(const RawEndpoint& ep) {
    Channel& c = channel(ep);
    if (c.reply_writer == 0) {
      dds_qos_t* q = transport::makeQos(transport::Stream::kReplies);
      c.reply_writer = dds_create_writer(publisher_, c.reply_topic, q, nullptr);
      dds_delete_qos(q);
    }
    return c.reply_writer;
  }

  /// A reader of ep's REQUEST topic: for reading other clients' requests.
  dds_entity_t requestReader(const RawEndpoint& ep) {
    Channel& c = channel(ep);
    if (c.request_reader == 0) {
      dds_qos_t* q = transport::makeQos(transport::Stream::kRequests);
      c.request_reader = dds_create_reader(participant_, c.request_topic, q, nullptr);
      dds_delete_qos(q);
    }
    return c.request_reader;
  }

  static bool waitMatched(dds_entity_t writer, std::chrono::milliseconds timeout) {
    return waitPublicationMatched(writer, timeout);
  }

 private:
  struct Channel {
    dds_entity_t request_topic = 0, reply_topic = 0, writer = 0, reader = 0, reply_writer = 0,
                 request_reader = 0;
    std::map<uint64_t, RawReply> replies;
  };

  Channel& channel(const RawEndpoint& ep) {
    auto it = channels_.find(ep.request_topic);
    if (it != channels_.end()) return it->second;
    Channel c;
    c.request_topic = dds_create_topic(participant_, ep.request_desc, ep.request_topic, nullptr, nullptr);
    c.reply_topic = dds_create_topic(participant_, ep.reply_desc, ep.reply_topic, nullptr, nullptr);
    dds_qos_t* wq = transport::makeQos(transport::Stream::kRequests);
    c.writer = dds_create_writer(participant_, c.request_topic, wq, nullptr);
    dds_delete_qos(wq);
    dds_qos_t* rq = transport::makeQos(transport::Stream::kReplies);
    c.reader = dds_create_reader(subscriber_, c.reply_topic, rq, nullptr);
    dds_delete_qos(rq);
    return channels_.emplace(ep.request_topic, c).first->second;
  }

  void drain(Channel& c) {
    void* samples[16];
    dds_sample_info_t infos[16];
    for (;;) {
      samples[0] = nullptr;
      const int n = dds_take(c.reader, samples, infos, 16, 16);
      if (n <= 0) return;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        // Every occ4d reply starts with its ReplyHeader.
        const auto& h = *static_cast<const occ4d_msgs_ReplyHeader*>(samples[i]);
        RawReply r;
        r.received = true;
        r.status = h.status;
        r.error = h.error ? h.error : "";
        r.seq = h.seq;
        r.session = h.session;
        r.nonce = h.nonce;
        c.replies[h.seq] = r;
      }
      dds_return_loan(c.reader, samples, n);
    }
  }

  std::string partition_;
  dds_entity_t participant_ = 0, subscriber_ = 0, publisher_ = 0;
  std::map<std::string, Channel> channels_;
};

/// Fills a request header the way the client library does (the fields a hostile peer controls).
inline void setHeader(occ4d_msgs_RequestHeader& h, const std::string& client_id, uint64_t session,
                      uint64_t seq, uint64_t nonce = 0x5eed) {
  h.client_id = const_cast<char*>(client_id.c_str());
  h.session = session;
  h.seq = seq;
  h.nonce = nonce;
}

/// The reply partitions other participants' subscribers are in, read from DDS discovery (the
/// built-in DCPSSubscription topic): what a hostile peer learns without being told.
inline std::vector<std::string> discoveredReplyPartitions(dds_entity_t participant, const std::string& prefix,
                                                          std::chrono::milliseconds timeout) {
  const dds_entity_t reader =
      dds_create_reader(participant, DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION, nullptr, nullptr);
  std::vector<std::string> found;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (found.empty() && std::chrono::steady_clock::now() < deadline) {
    void* samples[32] = {nullptr};
    dds_sample_info_t infos[32];
    const int n = dds_read(reader, samples, infos, 32, 32);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
      uint32_t np = 0;
      char** ps = nullptr;
      if (ep->qos && dds_qget_partition(ep->qos, &np, &ps)) {
        for (uint32_t k = 0; k < np; ++k) {
          const std::string p = ps[k];
          if (p.rfind(prefix, 0) == 0) found.push_back(p);
          dds_free(ps[k]);
        }
        dds_free(ps);
      }
    }
    if (n > 0) dds_return_loan(reader, samples, n);
    if (found.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  dds_delete(reader);
  return found;
}

/// The session of a reply partition "occ4d.client.<id>.<16 hex>".
inline uint64_t sessionOfPartition(const std::string& partition) {
  const size_t dot = partition.rfind('.');
  return dot == std::string::npos ? 0 : std::stoull(partition.substr(dot + 1), nullptr, 16);
}

}  // namespace occ4d::testing
