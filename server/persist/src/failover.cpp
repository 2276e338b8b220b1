#include "occ4d/persist/failover.hpp"

#include <spdlog/spdlog.h>

#include <cstring>
#include <tuple>

#include "occ4d/server/config.hpp"
#include "occ4d_failover.h"

namespace occ4d::persist {

namespace {
constexpr const char* kHeartbeatTopic = "occ4d_failover_heartbeat";
constexpr uint32_t kTakeBatch = 32;
// Batches read per heartbeat period at most: a flood of heartbeats cannot keep the loop from
// announcing this member (the reader keeps 64 samples; the rest waits for the next period).
constexpr int kMaxTakeBatches = 8;
constexpr std::chrono::seconds kIgnoredLogPeriod{10};

std::string hexGuid(const std::array<uint8_t, 16>& g) {
  static const char* hex = "0123456789abcdef";
  std::string s;
  for (uint8_t b : g) {
    s += hex[b >> 4];
    s += hex[b & 15];
  }
  return s;
}

std::string printable(const std::string& s) { return server::printableFailoverId(s); }
}  // namespace

FailoverMember::FailoverMember(server::Occ4dServer& server)
    : server_(server),
      id_(server.config().failover_id),
      lease_(server.config().failover_lease_ms),
      heartbeat_(server.config().failover_heartbeat_ms) {
  if (!enabled()) return;
  // The config was checked (ServerConfig::isValid): the list parses and names this member.
  if (StatusOr<std::map<std::string, int>> m = server::parseFailoverMembers(server.config().failover_members);
      m.ok())
    members_ = std::move(*m);
  priority_ = members_.count(id_) ? members_.at(id_) : 0;
  server_.setReplyGate([this] { return active_.load(std::memory_order_relaxed); });
}

FailoverMember::~FailoverMember() { stop(); }

Status FailoverMember::start() {
  if (!enabled()) return Status::success();
  if (priority_ <= 0)
    return Status::error("failover.id '" + printable(id_) + "' is not one of failover.members");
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
  dds_guid_t g;
  if (dds_get_guid(writer_, &g) != DDS_RETCODE_OK)
    return Status::error("cannot read the heartbeat writer's GUID");
  std::memcpy(own_guid_.data(), g.v, own_guid_.size());
  running_ = true;
  thread_ = std::thread([this] { loop(); });
  spdlog::info(
      "failover: member '{}' with priority {} of {} configured, lease {} ms, heartbeat {} ms: listening one "
      "lease before answering",
      id_, priority_, members_.size(), lease_.count(), heartbeat_.count());
  return Status::success();
}

void FailoverMember::stop() {
  if (!running_.exchange(false)) return;
  if (thread_.joinable()) thread_.join();
  active_ = false;
}

bool FailoverMember::writerGuid(dds_instance_handle_t publication, Guid* out) {
  if (auto it = writer_guids_.find(publication); it != writer_guids_.end()) {
    *out = it->second;
    return true;
  }
  dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader_, publication);
  if (!ep) return false;
  std::memcpy(out->data(), ep->key.v, out->size());
  dds_builtintopic_free_endpoint(ep);
  if (writer_guids_.size() > 4096) writer_guids_.clear();  // writers come and go; asked again
  writer_guids_[publication] = *out;
  return true;
}

void FailoverMember::ignore(server::IgnoredHeartbeat reason, const std::string& why, Clock::time_point now) {
  ++server_.stats().heartbeats_ignored[size_t(reason)];
  ++ignored_total_;
  ++ignored_unlogged_;
  ignored_last_why_ = why;
  if (ignored_total_ == 1 || now - ignored_logged_ >= kIgnoredLogPeriod) {
    spdlog::warn("failover: ignored {} heartbeat{} ({} in all), the last {}", ignored_unlogged_,
                 ignored_unlogged_ == 1 ? "" : "s", ignored_total_.load(), ignored_last_why_);
    ignored_unlogged_ = 0;
    ignored_logged_ = now;
  }
}

void FailoverMember::takeHeartbeats(Clock::time_point now) {
  void* samples[kTakeBatch];
  dds_sample_info_t infos[kTakeBatch];
  for (int batch = 0; batch < kMaxTakeBatches; ++batch) {
    samples[0] = nullptr;
    const int n = dds_take(reader_, samples, infos, kTakeBatch, kTakeBatch);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* s = static_cast<const occ4d_msgs_ServerHeartbeat*>(samples[i]);
      Guid guid;
      if (!writerGuid(infos[i].publication_handle, &guid) || guid == own_guid_) continue;
      const std::string id = s->server_id ? s->server_id : "";
      const auto member = members_.find(id);
      if (member == members_.end()) {
        ignore(server::IgnoredHeartbeat::kNotMember,
               "from '" + printable(id) + "' (priority " + std::to_string(s->priority) +
                   "): not in failover.members",
               now);
        continue;
      }
      if (s->priority != member->second) {
        ignore(server::IgnoredHeartbeat::kWrongPriority,
               "from '" + printable(id) + "' with priority " + std::to_string(s->priority) +
                   ": failover.members gives it " + std::to_string(member->second),
               now);
        // A member configured unlike this one that answers: no takeover beside it.
        if (s->active) {
          untrusted_active_heard_ = now;
          untrusted_active_ever_ = true;
        }
        continue;
      }
      auto [it, is_new] = peers_.try_emplace(guid);
      Peer& p = it->second;
      if (is_new) {
        p.id = id;
        p.first_heard = now;
      }
      p.priority = s->priority;
      p.active = s->active;
      p.last_heard = now;
      if (is_new) {  // once per writer while it lives: is it a second participant with this id?
        if (id == id_) {
          spdlog::error(
              "failover: another participant (heartbeat writer {}) announces this member's id '{}': two "
              "servers with one failover.id? Told apart by writer GUID (this one's {})",
              hexGuid(guid), id_, hexGuid(own_guid_));
        } else {
          for (const auto& [g, other] : peers_)
            if (g != guid && other.id == id) {
              spdlog::error(
                  "failover: two participants announce member '{}' (heartbeat writers {} and {}): "
                  "two servers with one failover.id? Told apart by writer GUID",
                  id, hexGuid(g), hexGuid(guid));
              break;
            }
        }
      }
    }
    dds_return_loan(reader_, samples, n);
  }
}

void FailoverMember::loop() {
  const auto started = Clock::now();
  uint64_t seq = 0;
  auto last_active_seen = started;
  std::string followed;
  bool held_back_logged = false;
  const auto rank = [](int priority, const std::string& id, const Guid& g) {
    return std::tuple<int, const std::string&, const Guid&>(priority, id, g);
  };
  while (running_) {
    const auto now = Clock::now();
    occ4d_msgs_ServerHeartbeat hb{};
    hb.server_id = const_cast<char*>(id_.c_str());
    hb.priority = priority_;
    hb.active = active_.load();
    hb.seq = ++seq;
    dds_write(writer_, &hb);

    takeHeartbeats(now);
    for (auto it = peers_.begin(); it != peers_.end();) {
      if (now - it->second.last_heard > lease_) {
        spdlog::warn("failover: member '{}' (priority {}{}) silent for {} ms: taken for dead", it->second.id,
                     it->second.priority, it->second.active ? ", active" : "", lease_.count());
        it = peers_.erase(it);
      } else {
        ++it;
      }
    }

    // The best trusted live active peer, and whether a trusted live peer outranks this member and
    // may still become active.
    const auto mine = rank(priority_, id_, own_guid_);
    const Peer* active_peer = nullptr;
    Guid active_guid{};
    for (const auto& [g, p] : peers_)
      if (p.active && (!active_peer || rank(p.priority, p.id, g) >
                                           rank(active_peer->priority, active_peer->id, active_guid))) {
        active_peer = &p;
        active_guid = g;
      }
    if (active_peer) last_active_seen = now;
    const Peer* outranking = nullptr;
    for (const auto& [g, p] : peers_) {
      if (rank(p.priority, p.id, g) <= mine) continue;
      const auto waiting_since = std::max(p.first_heard, last_active_seen);
      if (now - waiting_since < kStuckLeases * lease_) {
        outranking = &p;
        break;
      }
    }
    const bool untrusted_active = untrusted_active_ever_ && now - untrusted_active_heard_ <= lease_;

    if (active_.load()) {
      if (active_peer && rank(active_peer->priority, active_peer->id, active_guid) > mine) {
        active_ = false;
        spdlog::warn("failover: '{}' (priority {}) is active too and outranks this member: standing by",
                     active_peer->id, active_peer->priority);
      }
    } else if (active_peer) {
      if (followed != active_peer->id) {
        followed = active_peer->id;
        spdlog::info("failover: standing by; '{}' (priority {}) is answering", followed,
                     active_peer->priority);
      }
    } else if (now - started >= lease_ && !outranking) {
      if (untrusted_active) {
        if (!held_back_logged)
          spdlog::error(
              "failover: not taking over: a member configured otherwise (another priority for a "
              "failover.members "
              "id) claims to be answering; check that every member has the same failover.members");
        held_back_logged = true;
      } else {
        active_ = true;
        held_back_logged = false;
        const double silent_ms = std::chrono::duration<double, std::milli>(now - last_active_seen).count();
        if (followed.empty())
          spdlog::info("failover: active: answering requests (no active member heard in {} ms)",
                       lease_.count());
        else
          spdlog::warn("failover: active: taking over answering from '{}' (last heard {:.0f} ms ago)",
                       followed, silent_ms);
        followed.clear();
      }
    }
    std::this_thread::sleep_until(now + heartbeat_);
  }
}

}  // namespace occ4d::persist
