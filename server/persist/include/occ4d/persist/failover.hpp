#pragma once
// A hot-standby group of occ4d-servers, on a lease of occ4d's own over DDS, among members fixed by
// configuration.
//
// Every member (failover.id, one of failover.members "id=priority,...", configured alike on all)
// fuses the same frames and computes its answers, but only the active one publishes replies
// (Occ4dServer's reply gate). Members announce themselves on topic occ4d_failover_heartbeat every
// failover.heartbeat_ms; one not heard from for failover.lease_ms is taken for dead.
//
// Trust: a heartbeat counts only when its id is in failover.members and its priority is the one
// configured for that id; any other is ignored, counted and logged (escaped, rate-limited). A
// member is told apart by its heartbeat writer's DDS GUID, so two processes with one id (a
// misconfiguration, or a replay) are two members: both are logged as errors, and the election
// ranks them by (priority, id, writer GUID) like any others.
//
// Election: a member becomes active when no trusted live member is active and none outranks it,
// after one lease of listening since it started. A member that outranks it but stays inactive
// for kStuckLeases leases while none is active is not following the protocol and no longer holds
// it back. A heartbeat that names a configured id and claims to be active but is not trusted
// (another priority) holds a takeover back too: a member configured unlike the others must not
// double the service. An active member stays active while it lives (no pre-emption) and stands
// down only for a trusted active member that outranks it (two that became active at once, a
// partition or discovery slower than a lease): nothing untrusted silences it.
//
// Why not DDS exclusive ownership: ownership picks the reply writer per reader instance, so a
// client's first reply from a fresh standby writer could be taken before the primary's, and the
// switch-over time would be the participant lease of the middleware (seconds); a lease of our own
// bounds the takeover at lease + one heartbeat with any Cyclone configuration. With DDS Security,
// only identities the permissions allow (the server's) can publish heartbeats at all.

#include <dds/dds.h>

#include <array>
#include <atomic>
#include <chrono>
#include <map>
#include <string>
#include <thread>

#include "occ4d/model/status.hpp"
#include "server.hpp"

namespace occ4d::persist {

class FailoverMember {
 public:
  /// A member outranking this one, live and inactive while none is active for this many leases, is
  /// taken for one that does not follow the election (it would become active after one lease).
  static constexpr int kStuckLeases = 3;

  /// Installs the reply gate on `server` (closed until this member becomes active). Does
  /// nothing when failover.id is empty: the server then answers alone, always.
  explicit FailoverMember(server::Occ4dServer& server);
  ~FailoverMember();
  FailoverMember(const FailoverMember&) = delete;
  FailoverMember& operator=(const FailoverMember&) = delete;

  bool enabled() const { return !id_.empty(); }
  bool active() const { return active_.load(); }
  /// Heartbeats ignored so far: from ids not in failover.members, or with another priority (by
  /// reason in the server's stats: status `heartbeats_ignored`, /metrics
  /// occ4d_failover_heartbeats_ignored_total).
  uint64_t ignoredHeartbeats() const { return ignored_total_.load(); }

  /// After server.start(): creates the heartbeat topic on the server's participant and starts
  /// announcing and listening. Why not on DDS errors.
  Status start();
  void stop();

 private:
  using Guid = std::array<uint8_t, 16>;
  using Clock = std::chrono::steady_clock;
  struct Peer {
    std::string id;
    int priority = 0;
    bool active = false;
    Clock::time_point first_heard, last_heard;
  };
  void loop();
  /// Reads every heartbeat waiting into peers_ (trusted ones) and the ignored counts.
  void takeHeartbeats(Clock::time_point now);
  void ignore(server::IgnoredHeartbeat reason, const std::string& why, Clock::time_point now);
  bool writerGuid(dds_instance_handle_t publication, Guid* out);

  server::Occ4dServer& server_;
  std::string id_;
  int priority_ = 0;
  std::map<std::string, int> members_;
  std::chrono::milliseconds lease_, heartbeat_;
  std::atomic<bool> active_{false};
  std::atomic<bool> running_{false};
  dds_entity_t writer_ = 0, reader_ = 0;
  Guid own_guid_{};
  std::map<Guid, Peer> peers_;  // by heartbeat writer
  std::map<dds_instance_handle_t, Guid> writer_guids_;
  Clock::time_point untrusted_active_heard_{};  // last untrusted "active" claim with a configured id
  bool untrusted_active_ever_ = false;
  // Ignored heartbeats: the first is logged at once, then one summary per kIgnoredLogPeriod.
  std::atomic<uint64_t> ignored_total_{0};
  uint64_t ignored_unlogged_ = 0;
  std::string ignored_last_why_;
  Clock::time_point ignored_logged_{};
  std::thread thread_;
};

}  // namespace occ4d::persist
