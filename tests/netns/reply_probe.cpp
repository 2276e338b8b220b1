// occ4d-reply-probe: a raw DDS client for the multi-host tests. It sends one single-point
// occupancy request every --period-ms and prints every reply that arrives, duplicates included
// (the client library drops those silently, so it cannot show that a request was answered
// twice). Lines on stdout:
//   ready                     a server's request reader is matched
//   S <seq> <t_us>            request seq sent at monotonic time t_us
//   R <seq> <t_us>            a reply to seq arrived at t_us (twice for one seq: answered twice)
//   done <sent>               at the end (after --drain-s more seconds of reading replies)
// With --sniff-frames it instead reads forecast frames for --duration-s and prints
//   frames <n>                (the DDS Security test: an outsider must read none)
// With --forge-heartbeat id,priority,active (repeatable) it instead writes those failover
// heartbeats every 20 ms for --duration-s once a member's heartbeat reader matched, and prints
//   ready                     a heartbeat reader (a failover member) is matched
//   forged <n>                at the end
//   refused: <why>            the writer could not be made (exit 3; DDS Security's permissions)
// (exit 1 when no member matched within --wait-server-s).

#include <dds/dds.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "occ4d/transport/participant.hpp"
#include "occ4d_failover.h"
#include "occ4d_frames.h"
#include "occ4d_query.h"

namespace {
int64_t nowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

struct Beat {
  std::string id;
  int32_t priority = 0;
  bool active = false;
};

/// --forge-heartbeat: writes `beats` every 20 ms for `duration_s` after a member matched.
int forgeHeartbeats(dds_entity_t pp, const std::vector<Beat>& beats, double duration_s,
                    double wait_server_s) {
  const dds_entity_t topic =
      dds_create_topic(pp, &occ4d_msgs_ServerHeartbeat_desc, "occ4d_failover_heartbeat", nullptr, nullptr);
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, DDS_RELIABILITY_BEST_EFFORT, 0);
  const dds_entity_t writer = topic < 0 ? topic : dds_create_writer(pp, topic, q, nullptr);
  dds_delete_qos(q);
  if (writer < 0) {
    std::printf("refused: %s\n", dds_strretcode(writer));
    return 3;
  }
  const auto wait_until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_server_s);
  for (;;) {
    dds_publication_matched_status_t st{};
    dds_get_publication_matched_status(writer, &st);
    if (st.current_count > 0) break;
    if (std::chrono::steady_clock::now() > wait_until) {
      std::printf("forged 0 (no failover member matched in %g s)\n", wait_server_s);
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::printf("ready\n");
  std::fflush(stdout);
  uint64_t n = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
  while (std::chrono::steady_clock::now() < end) {
    for (const Beat& b : beats) {
      occ4d_msgs_ServerHeartbeat hb{};
      hb.server_id = const_cast<char*>(b.id.c_str());
      hb.priority = b.priority;
      hb.active = b.active;
      hb.seq = ++n;
      dds_write(writer, &hb);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::printf("forged %llu\n", static_cast<unsigned long long>(n));
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "occ4d-reply-probe: sends occupancy requests at a fixed rate and prints every reply that arrives"};
  int domain = 0, period_ms = 20;
  double duration_s = 10, wait_server_s = 30, drain_s = 0;
  bool sniff_frames = false;
  std::vector<std::string> forge;
  app.add_flag("--sniff-frames", sniff_frames, "read forecast frames instead and print how many arrived");
  app.add_option("--domain", domain, "DDS domain id")->required();
  app.add_option("--period-ms", period_ms, "milliseconds between requests");
  app.add_option("--duration-s", duration_s, "seconds of requests after a server matched");
  app.add_option("--wait-server-s", wait_server_s, "seconds to wait for a server before giving up");
  app.add_option("--drain-s", drain_s, "seconds to go on reading replies after the last request");
  app.add_option(
      "--forge-heartbeat", forge,
      "write this failover heartbeat (id,priority,active: e.g. x,2147483647,1) instead; repeatable");
  CLI11_PARSE(app, argc, argv);
  std::vector<Beat> beats;
  for (const std::string& f : forge) {
    const size_t c1 = f.find(','), c2 = f.rfind(',');
    if (c1 == std::string::npos || c2 == c1) {
      std::cerr << "occ4d-reply-probe: --forge-heartbeat wants id,priority,active\n";
      return 2;
    }
    beats.push_back({f.substr(0, c1), static_cast<int32_t>(std::stoll(f.substr(c1 + 1, c2 - c1 - 1))),
                     f.substr(c2 + 1) == "1"});
  }

  const occ4d::StatusOr<dds_entity_t> joined = occ4d::transport::joinDomain(domain, true);
  if (!joined.ok()) {
    std::cerr << "occ4d-reply-probe: " << joined.status().message << "\n";
    return 1;
  }
  const dds_entity_t pp = *joined;
  if (!beats.empty()) {
    const int rc = forgeHeartbeats(pp, beats, duration_s, wait_server_s);
    dds_delete(pp);
    return rc;
  }
  if (sniff_frames) {
    const dds_entity_t topic = dds_create_topic(pp, &occ4d_msgs_ForecastFrame_desc,
                                                occ4d::transport::kForecastTopic, nullptr, nullptr);
    dds_qos_t* q = occ4d::transport::makeQos(occ4d::transport::Stream::kFrames);
    const dds_entity_t frames = topic < 0 ? topic : dds_create_reader(pp, topic, q, nullptr);
    dds_delete_qos(q);
    if (frames < 0) {
      std::printf("frames 0 (no reader: %s)\n", dds_strretcode(frames));
      return 3;
    }
    std::printf("ready\n");
    std::fflush(stdout);
    uint64_t n = 0;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
    void* samples[4];
    dds_sample_info_t infos[4];
    while (std::chrono::steady_clock::now() < end) {
      samples[0] = nullptr;
      const int k = dds_take(frames, samples, infos, 4, 4);
      if (k > 0) {
        for (int i = 0; i < k; ++i) n += infos[i].valid_data;
        dds_return_loan(frames, samples, k);
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
    std::printf("frames %llu\n", static_cast<unsigned long long>(n));
    dds_delete(pp);
    return 0;
  }
  const std::string id = occ4d::transport::makeClientId();
  // Replies go to this process's own partition: client id plus a random session (docs/PROTOCOL.md).
  const uint64_t session = occ4d::transport::randomU64();
  const dds_entity_t req_topic = dds_create_topic(pp, &occ4d_msgs_OccupancyRequest_desc,
                                                  occ4d::transport::kOccupancyRequestTopic, nullptr, nullptr);
  const dds_entity_t rep_topic = dds_create_topic(pp, &occ4d_msgs_OccupancyReply_desc,
                                                  occ4d::transport::kOccupancyReplyTopic, nullptr, nullptr);
  dds_qos_t* wq = occ4d::transport::makeQos(occ4d::transport::Stream::kRequests);
  const dds_entity_t writer = dds_create_writer(pp, req_topic, wq, nullptr);
  dds_delete_qos(wq);
  dds_qos_t* sq = dds_create_qos();
  const std::string partition = occ4d::transport::replyPartition(id, session);
  const char* parts[] = {partition.c_str()};
  dds_qset_partition(sq, 1, parts);
  const dds_entity_t sub = dds_create_subscriber(pp, sq, nullptr);
  dds_delete_qos(sq);
  dds_qos_t* rq = occ4d::transport::makeQos(occ4d::transport::Stream::kReplies);
  const dds_entity_t reader = dds_create_reader(sub, rep_topic, rq, nullptr);
  dds_delete_qos(rq);
  if (writer < 0 || reader < 0) {
    std::cerr << "occ4d-reply-probe: cannot create endpoints\n";
    return 1;
  }

  const auto wait_until = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_server_s);
  for (;;) {
    dds_publication_matched_status_t st{};
    dds_get_publication_matched_status(writer, &st);
    if (st.current_count > 0) break;
    if (std::chrono::steady_clock::now() > wait_until) {
      std::cerr << "occ4d-reply-probe: no server matched in " << wait_server_s << " s\n";
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::printf("ready\n");
  std::fflush(stdout);

  float point[3] = {0, 0, 0};
  uint64_t seq = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(duration_s);
  auto next = std::chrono::steady_clock::now();
  void* samples[16];
  dds_sample_info_t infos[16];
  const auto drained = end + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                 std::chrono::duration<double>(drain_s));
  while (std::chrono::steady_clock::now() < drained) {
    if (std::chrono::steady_clock::now() < end && std::chrono::steady_clock::now() >= next) {
      occ4d_msgs_OccupancyRequest req{};
      req.header.client_id = const_cast<char*>(id.c_str());
      req.header.session = session;
      req.header.seq = ++seq;
      req.header.nonce = seq;
      req.time.t = 0;
      req.time.t_relative = true;
      req.points.xyz._buffer = point;
      req.points.xyz._length = req.points.xyz._maximum = 3;
      dds_write(writer, &req);
      std::printf("S %llu %lld\n", static_cast<unsigned long long>(seq), static_cast<long long>(nowUs()));
      next += std::chrono::milliseconds(period_ms);
    }
    for (;;) {
      samples[0] = nullptr;
      const int n = dds_take(reader, samples, infos, 16, 16);
      if (n <= 0) break;
      const int64_t t = nowUs();
      for (int i = 0; i < n; ++i)
        if (infos[i].valid_data)
          std::printf("R %llu %lld\n",
                      static_cast<unsigned long long>(
                          static_cast<occ4d_msgs_OccupancyReply*>(samples[i])->header.seq),
                      static_cast<long long>(t));
      dds_return_loan(reader, samples, n);
    }
    std::fflush(stdout);
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::printf("done %llu\n", static_cast<unsigned long long>(seq));
  dds_delete(pp);
  return 0;
}
