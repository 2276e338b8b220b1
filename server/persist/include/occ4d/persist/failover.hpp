#pragma once
// A hot-standby group of occ4d-servers, on a lease of occ4d's own over DDS.
//
// Every member (failover.priority > 0) fuses the same frames and computes its answers, but only
// the active one publishes replies (Occ4dServer's reply gate). Members announce themselves on
// topic occ4d_failover_heartbeat every failover.heartbeat_ms; one not heard from for
// failover.lease_ms is taken for dead. A member becomes active when no live member is active and
// it has the highest (priority, server id) of the live ones, after one lease of listening since
// it started (so that it learns of an active member before it answers). An active member stays
// active while it lives: a restarted primary does not take answering back (no pre-emption, so no
// window in which both answer). Two members that became active at once (a partition, or
// discovery slower than a lease) settle on the higher one within a heartbeat.
//
// Why not DDS exclusive ownership: ownership picks the reply writer per reader instance, so a
// client's first reply from a fresh standby writer could be taken before the primary's, and the
// switch-over time would be the participant lease of the middleware (seconds); a lease of our own
// bounds the takeover at lease + one heartbeat with any Cyclone configuration.

#include <dds/dds.h>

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
  /// Installs the reply gate on `server` (closed until this member becomes active). Does
  /// nothing when failover.priority is 0: the server then answers alone, always.
  explicit FailoverMember(server::Occ4dServer& server);
  ~FailoverMember();
  FailoverMember(const FailoverMember&) = delete;
  FailoverMember& operator=(const FailoverMember&) = delete;

  bool enabled() const { return priority_ > 0; }
  bool active() const { return active_.load(); }

  /// After server.start(): creates the heartbeat topic on the server's participant and starts
  /// announcing and listening. Why not on DDS errors.
  Status start();
  void stop();

 private:
  struct Peer {
    int priority = 0;
    bool active = false;
    std::chrono::steady_clock::time_point last_heard;
  };
  void loop();

  server::Occ4dServer& server_;
  int priority_;
  std::chrono::milliseconds lease_, heartbeat_;
  std::string id_;
  std::atomic<bool> active_{false};
  std::atomic<bool> running_{false};
  dds_entity_t writer_ = 0, reader_ = 0;
  std::map<std::string, Peer> peers_;
  std::thread thread_;
};

}  // namespace occ4d::persist
