#pragma once
// Joining an occ4d DDS domain, and the QoS and names every occ4d endpoint agrees on.
//
// Cyclone DDS 0.10 has no request/reply API: requests carry (client_id, session, seq, nonce), and
// each client reads replies in its own partition "occ4d.client.<client_id>.<session>", into which
// the server publishes only that client's replies, on volatile writers (no reply history is kept
// for a later reader). So a reply is delivered to its sender alone, by the middleware; the
// client still checks session, seq, nonce and the replying participant (docs/PROTOCOL.md "Isolation").

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

#include "occ4d/model/status.hpp"

namespace occ4d::transport {

inline constexpr const char* kForecastTopic = "occ4d_forecast";
inline constexpr const char* kObservationTopic = "occ4d_observation";
inline constexpr const char* kFrameAckTopic = "occ4d_frame_ack";
inline constexpr const char* kOccupancyRequestTopic = "occ4d_occupancy_request";
inline constexpr const char* kOccupancyReplyTopic = "occ4d_occupancy_reply";
inline constexpr const char* kBoxRequestTopic = "occ4d_box_request";
inline constexpr const char* kBoxReplyTopic = "occ4d_box_reply";
inline constexpr const char* kFlowRequestTopic = "occ4d_flow_request";
inline constexpr const char* kFlowReplyTopic = "occ4d_flow_reply";
inline constexpr const char* kStatusRequestTopic = "occ4d_status_request";
inline constexpr const char* kStatusReplyTopic = "occ4d_status_reply";
inline constexpr const char* kPlanRequestTopic = "occ4d_plan_request";
inline constexpr const char* kPlanReplyTopic = "occ4d_plan_reply";
inline constexpr const char* kCheckRequestTopic = "occ4d_check_request";
inline constexpr const char* kCheckReplyTopic = "occ4d_check_reply";
inline constexpr const char* kRolloutRequestTopic = "occ4d_rollout_request";
inline constexpr const char* kRolloutReplyTopic = "occ4d_rollout_reply";
inline constexpr const char* kCancelRequestTopic = "occ4d_cancel_request";
inline constexpr const char* kCancelReplyTopic = "occ4d_cancel_reply";

/// The reply partition of one client process: its id and its random session (16 hex digits).
std::string replyPartition(const std::string& client_id, uint64_t session);

/// Client ids become part of a partition name: 1..128 of [A-Za-z0-9._-], not starting with '.',
/// no "..". So no partition wildcards (* ? [ ]), no path separators. Why not otherwise.
inline constexpr size_t kMaxClientIdLength = 128;
Status isValidClientId(std::string_view id);

/// Who a participant is to discovery. A server takes a participant index: a fixed port pair on
/// this host that every other participant sends its discovery to. A client (client, publisher,
/// probe) takes ephemeral ports: it finds the servers and they find it, but clients never find
/// each other, so discovery grows with clients x servers rather than clients squared, and the
/// index limit below bounds only the servers.
enum class ParticipantRole { kClient, kServer };

/// occ4d's built-in Cyclone DDS configuration: loopback only, unicast discovery with room for
/// many servers on one host (Cyclone's default MaxAutoParticipantIndex admits only ~9),
/// messages/fragments large enough for multi-megabyte frames, receive buffers up to 4 MiB.
/// max_sample_bytes > 0 sets Internal/MaxSampleSize (capped at Cyclone's 2147483647): Cyclone
/// drops larger samples, in and out, before reassembling them (0: Cyclone's default, 2 GiB).
std::string builtinConfigXml(ParticipantRole role, uint64_t max_sample_bytes = 0);
/// Server participants per domain and host the built-in config admits (indices 0..this).
inline constexpr int kMaxAutoParticipantIndex = 160;
/// What to change when every participant index is taken (the 162nd server's error).
std::string participantLimitAdvice(int domain_id);

/// A participant on `domain_id`. With builtin_config (and CYCLONEDDS_URI unset) the domain is
/// created with builtinConfigXml(role); otherwise Cyclone's own configuration rules apply. The
/// first participant of a process fixes its domain's config (a server and a client in one
/// process share the server's only if the server joins first).
/// The participant (a positive entity), or why not.
/// participant_qos (may be null) is applied to the participant, e.g. makeSecureParticipantQos().
/// max_sample_bytes: see builtinConfigXml (ignored when CYCLONEDDS_URI is set: that config rules).
StatusOr<dds_entity_t> joinDomain(int domain_id, bool builtin_config,
                                  const dds_qos_t* participant_qos = nullptr,
                                  ParticipantRole role = ParticipantRole::kClient,
                                  uint64_t max_sample_bytes = 0);

/// DDS Security files of one participant (PEM certificates and key, S/MIME-signed XML).
struct SecurityFiles {
  std::string identity_ca, identity_certificate, private_key, permissions_ca, governance, permissions;
};
/// Participant QoS enabling DDS Security with Cyclone's built-in plugins (authentication, access
/// control, cryptography) on these files; plain paths get the "file:" prefix. Caller owns it.
dds_qos_t* makeSecureParticipantQos(const SecurityFiles& files);

enum class Stream { kFrames, kRequests, kReplies, kFrameAcks };
/// QoS for each kind of endpoint; caller owns the result (dds_delete_qos).
dds_qos_t* makeQos(Stream stream);

/// How long a request stays in its writer's history for a server whose reader matches late (a
/// failover standby, a server restarted while the client waits, discovery that lags on a busy
/// host): as long as its caller waits for the answer, within these bounds.
inline constexpr std::chrono::milliseconds kMinRequestLifespan{2000};
inline constexpr std::chrono::milliseconds kMaxRequestLifespan{60000};
/// Request-writer QoS whose requests live as long as a caller waiting `caller_wait` for each
/// answer (clamped to the bounds above); caller owns the result.
dds_qos_t* makeRequestQos(std::chrono::milliseconds caller_wait);

/// A fresh client id: "<host>-<pid>-<random hex>" (host trimmed to valid characters).
std::string makeClientId();
/// 64 random bits (std::random_device), for sessions and request nonces.
uint64_t randomU64();

}  // namespace occ4d::transport
