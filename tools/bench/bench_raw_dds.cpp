#include "bench_raw_dds.hpp"

#include <signal.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "occ4d/transport/participant.hpp"
#include "occ4d_query.h"

extern char** environ;

namespace occ4d::bench {

namespace {

constexpr const char* kRequestTopic = "occ4d_bench_raw_request";
constexpr const char* kReplyTopic = "occ4d_bench_raw_reply";
constexpr const char* kPartition = "occ4d.bench.raw";
constexpr const char* kClientId = "bench-raw";

template <typename Seq, typename Vec>
void setSeq(Seq& seq, Vec& storage) {
  seq._buffer = storage.data();
  seq._length = seq._maximum = uint32_t(storage.size());
  seq._release = false;
}

dds_entity_t partitioned(dds_entity_t participant, bool publisher) {
  dds_qos_t* q = dds_create_qos();
  const char* parts[] = {kPartition};
  dds_qset_partition(q, 1, parts);
  const dds_entity_t e = publisher ? dds_create_publisher(participant, q, nullptr)
                                   : dds_create_subscriber(participant, q, nullptr);
  dds_delete_qos(q);
  return e;
}

bool waitMatched(dds_entity_t writer, dds_entity_t reader, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    dds_publication_matched_status_t w{};
    dds_subscription_matched_status_t r{};
    if (dds_get_publication_matched_status(writer, &w) == DDS_RETCODE_OK && w.current_count > 0 &&
        dds_get_subscription_matched_status(reader, &r) == DDS_RETCODE_OK && r.current_count > 0)
      return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}

}  // namespace

int runPong(int domain) {
  prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlives the bench
  const pid_t parent = getppid();
  const StatusOr<dds_entity_t> joined =
      transport::joinDomain(domain, true, nullptr, transport::ParticipantRole::kServer);
  if (!joined.ok()) {
    std::fprintf(stderr, "pong: %s\n", joined.status().message.c_str());
    return 1;
  }
  const dds_entity_t participant = *joined;
  const dds_entity_t req_topic =
      dds_create_topic(participant, &occ4d_msgs_OccupancyRequest_desc, kRequestTopic, nullptr, nullptr);
  const dds_entity_t rep_topic =
      dds_create_topic(participant, &occ4d_msgs_OccupancyReply_desc, kReplyTopic, nullptr, nullptr);
  dds_qos_t* rq = transport::makeQos(transport::Stream::kRequests);
  const dds_entity_t reader = dds_create_reader(participant, req_topic, rq, nullptr);
  dds_delete_qos(rq);
  dds_qos_t* wq = transport::makeQos(transport::Stream::kReplies);
  const dds_entity_t writer = dds_create_writer(partitioned(participant, true), rep_topic, wq, nullptr);
  dds_delete_qos(wq);
  const dds_entity_t ws = dds_create_waitset(participant);
  dds_waitset_attach(ws, dds_create_readcondition(reader, DDS_ANY_STATE), 0);
  std::vector<uint8_t> states, classes;
  std::vector<float> probabilities;
  constexpr int kBatch = 16;
  void* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  while (getppid() == parent) {
    dds_waitset_wait(ws, nullptr, 0, DDS_SECS(1));
    for (;;) {
      samples[0] = nullptr;
      const int n = dds_take(reader, samples, infos, kBatch, kBatch);
      if (n <= 0) break;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto& req = *static_cast<const occ4d_msgs_OccupancyRequest*>(samples[i]);
        occ4d_msgs_OccupancyReply reply{};
        reply.header.client_id = req.header.client_id;
        reply.header.session = req.header.session;
        reply.header.seq = req.header.seq;
        reply.header.nonce = req.header.nonce;
        reply.header.error = const_cast<char*>("");
        reply.t_abs = req.time.t;
        const size_t points = req.points.xyz._length / 3;
        states.assign(points, 1);
        classes.assign(points, 0);
        probabilities.assign(points, 0.1f);
        setSeq(reply.state, states);
        setSeq(reply.cls, classes);
        setSeq(reply.probability, probabilities);
        dds_write(writer, &reply);
      }
      dds_return_loan(reader, samples, n);
    }
  }
  dds_delete(participant);
  return 0;
}

bool RawPingPong::start(int domain) {
  char exe[4096];
  const ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (len <= 0) {
    std::fprintf(stderr, "raw ping-pong: cannot find this executable\n");
    return false;
  }
  exe[len] = '\0';
  std::string domain_arg = std::to_string(domain);
  char pong_arg[] = "__pong";
  char* argv[] = {exe, pong_arg, domain_arg.data(), nullptr};
  if (posix_spawn(&pid_, exe, nullptr, nullptr, argv, environ) != 0) {
    std::fprintf(stderr, "raw ping-pong: cannot start %s __pong\n", exe);
    pid_ = -1;
    return false;
  }
  const StatusOr<dds_entity_t> joined =
      transport::joinDomain(domain, true, nullptr, transport::ParticipantRole::kClient);
  if (!joined.ok()) {
    std::fprintf(stderr, "raw ping-pong: %s\n", joined.status().message.c_str());
    return false;
  }
  participant_ = *joined;
  const dds_entity_t req_topic =
      dds_create_topic(participant_, &occ4d_msgs_OccupancyRequest_desc, kRequestTopic, nullptr, nullptr);
  const dds_entity_t rep_topic =
      dds_create_topic(participant_, &occ4d_msgs_OccupancyReply_desc, kReplyTopic, nullptr, nullptr);
  dds_qos_t* wq = transport::makeQos(transport::Stream::kRequests);
  writer_ = dds_create_writer(participant_, req_topic, wq, nullptr);
  dds_delete_qos(wq);
  dds_qos_t* rq = transport::makeQos(transport::Stream::kReplies);
  reader_ = dds_create_reader(partitioned(participant_, false), rep_topic, rq, nullptr);
  dds_delete_qos(rq);
  waitset_ = dds_create_waitset(participant_);
  dds_waitset_attach(waitset_, dds_create_readcondition(reader_, DDS_ANY_STATE), 0);
  if (!waitMatched(writer_, reader_, std::chrono::seconds(20))) {
    std::fprintf(stderr, "raw ping-pong: the pong process did not match within 20 s\n");
    return false;
  }
  for (int i = 0; i < 20; ++i)
    if (roundTripUs(1) < 0) {
      std::fprintf(stderr, "raw ping-pong: no reply from the pong process\n");
      return false;
    }
  return true;
}

double RawPingPong::roundTripUs(size_t points) {
  // The occ4d client's packing (PackedPoints): float32 offsets from a double origin.
  thread_local std::vector<float> xyz;
  xyz.resize(3 * points);
  for (size_t i = 0; i < points; ++i) {
    xyz[3 * i] = float(28.0 + 0.01 * double(i % 100));
    xyz[3 * i + 1] = float(0.01 * double(i / 100));
    xyz[3 * i + 2] = -1.0f;
  }
  occ4d_msgs_OccupancyRequest req{};
  req.header.client_id = const_cast<char*>(kClientId);
  req.header.session = 1;
  req.header.seq = ++seq_;
  req.header.nonce = seq_ * 7919;
  req.time = {1.0, true, false};
  req.points.origin = {0.0, 0.0, 0.0};
  setSeq(req.points.xyz, xyz);
  const auto t0 = std::chrono::steady_clock::now();
  if (dds_write(writer_, &req) < 0) return -1.0;
  constexpr int kBatch = 4;
  void* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  const auto deadline = t0 + std::chrono::seconds(5);
  for (;;) {
    samples[0] = nullptr;
    const int n = dds_take(reader_, samples, infos, kBatch, kBatch);
    bool got = false;
    for (int i = 0; i < n; ++i)
      if (infos[i].valid_data &&
          static_cast<const occ4d_msgs_OccupancyReply*>(samples[i])->header.seq == seq_ &&
          static_cast<const occ4d_msgs_OccupancyReply*>(samples[i])->state._length == points &&
          static_cast<const occ4d_msgs_OccupancyReply*>(samples[i])->probability._length == points)
        got = true;
    if (n > 0) dds_return_loan(reader_, samples, n);
    if (got) return std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (n > 0) continue;
    const auto now = std::chrono::steady_clock::now();
    if (now >= deadline) return -1.0;
    dds_waitset_wait(waitset_, nullptr, 0, DDS_MSECS(100));
  }
}

void RawPingPong::stop() {
  if (participant_ > 0) {
    dds_delete(participant_);
    participant_ = 0;
  }
  if (pid_ > 0) {
    kill(pid_, SIGTERM);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
}

}  // namespace occ4d::bench
