#include "occ4d/persist/failover.hpp"

#include <spdlog/spdlog.h>

#include <tuple>

#include "occ4d/transport/participant.hpp"
#include "occ4d_failover.h"

namespace occ4d::persist {

namespace {
constexpr const char* kHeartbeatTopic = "occ4d_failover_heartbeat";
constexpr uint32_t kTakeBatch = 32;
}  // namespace

FailoverMember::FailoverMember(server::Occ4dServer& server)
    : server_(server),
      priority_(server.config().failover_priority),
      lease_(server.config().failover_lease_ms),
      heartbeat_(server.config().failover_heartbeat_ms),
      id_(transport::makeClientId()) {
  if (!enabled()) return;
  server_.setReplyGate([this] { return active_.load(std::memory_order_relaxed); });
}

FailoverMember::~FailoverMember() { stop(); }

Status FailoverMember::start() {
  if (!enabled()) return Status::success();
  const dds_entity_t participant = server_.participant();
  const dds_entity_t topic =
      dds_create_topic(participant, &occ4d_msgs_ServerHeartbeat_desc, kHeartbeatTopic, nullptr, nullptr);
  if (topic < 0)
    return Status::error(std::string("cannot create topic ") + kHeartbeatTopic + ": " +
                         dds_strretcode(topic));
  // Best effort, newest only: a late heartbeat is worth nothing, a lost one is replaced by the next.
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 64);
  writer_ = dds_create_writer(participant, topic, qos, nullptr);
  reader_ = dds_create_reader(participant, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (writer_ < 0 || reader_ < 0) return Status::error("cannot create the failover heartbeat endpoints");
  running_ = true;
  thread_ = std::thread([this] { loop(); });
  spdlog::info(
      "failover: member '{}' with priority {}, lease {} ms, heartbeat {} ms: listening one lease before "
      "answering",
      id_, priority_, lease_.count(), heartbeat_.count());
  return Status::success();
}

void FailoverMember::stop() {
  if (!running_.exchange(false)) return;
  if (thread_.joinable()) thread_.join();
  active_ = false;
}

void FailoverMember::loop() {
  using clock = std::chrono::steady_clock;
  const auto started = clock::now();
  uint64_t seq = 0;
  auto last_active_seen = started;
  std::string followed;
  void* samples[kTakeBatch];
  dds_sample_info_t infos[kTakeBatch];
  while (running_) {
    const auto now = clock::now();
    occ4d_msgs_ServerHeartbeat hb{};
    hb.server_id = const_cast<char*>(id_.c_str());
    hb.priority = priority_;
    hb.active = active_.load();
    hb.seq = ++seq;
    dds_write(writer_, &hb);

    for (;;) {
      samples[0] = nullptr;
      const int n = dds_take(reader_, samples, infos, kTakeBatch, kTakeBatch);
      if (n <= 0) break;
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto* s = static_cast<const occ4d_msgs_ServerHeartbeat*>(samples[i]);
        if (id_ == s->server_id) continue;
        Peer& p = peers_[s->server_id];
        p.priority = s->priority;
        p.active = s->active;
        p.last_heard = now;
      }
      dds_return_loan(reader_, samples, n);
    }
    for (auto it = peers_.begin(); it != peers_.end();) {
      if (now - it->second.last_heard > lease_) {
        spdlog::warn("failover: member '{}' (priority {}{}) silent for {} ms: taken for dead", it->first,
                     it->second.priority, it->second.active ? ", active" : "", lease_.count());
        it = peers_.erase(it);
      } else {
        ++it;
      }
    }

    // The best live active peer, and whether any live peer outranks this member.
    const auto mine = std::make_tuple(priority_, id_);
    const std::string* active_peer = nullptr;
    bool outranked = false;
    for (const auto& [id, p] : peers_) {
      if (p.active && (!active_peer || std::make_tuple(p.priority, id) >
                                           std::make_tuple(peers_[*active_peer].priority, *active_peer)))
        active_peer = &id;
      if (std::make_tuple(p.priority, id) > mine) outranked = true;
    }
    if (active_peer) last_active_seen = now;
    if (active_.load()) {
      if (active_peer && std::make_tuple(peers_[*active_peer].priority, *active_peer) > mine) {
        active_ = false;
        spdlog::warn("failover: '{}' (priority {}) is active too and outranks this member: standing by",
                     *active_peer, peers_[*active_peer].priority);
      }
    } else if (active_peer) {
      if (followed != *active_peer) {
        followed = *active_peer;
        spdlog::info("failover: standing by; '{}' (priority {}) is answering", followed,
                     peers_[followed].priority);
      }
    } else if (now - started >= lease_ && !outranked) {
      active_ = true;
      const double silent_ms = std::chrono::duration<double, std::milli>(now - last_active_seen).count();
      if (followed.empty())
        spdlog::info("failover: active: answering requests (no active member heard in {} ms)",
                     lease_.count());
      else
        spdlog::warn("failover: active: taking over answering from '{}' (last heard {:.0f} ms ago)", followed,
                     silent_ms);
      followed.clear();
    }
    std::this_thread::sleep_until(now + heartbeat_);
  }
}

}  // namespace occ4d::persist
