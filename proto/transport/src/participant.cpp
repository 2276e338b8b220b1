#include "occ4d/transport/participant.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <sstream>

namespace occ4d::transport {

std::string builtinConfigXml(ParticipantRole role, uint64_t max_sample_bytes) {
  // A server takes a participant index (a fixed port pair that others send discovery to); a
  // client takes ephemeral ports and sends its discovery to every index port, so servers find it
  // and answer, but clients never discover each other: discovery grows with clients x servers,
  // not clients^2 (128 client processes that all discovered each other lost millions of UDP
  // packets to full receive buffers and most never matched the server).
  const char* index = role == ParticipantRole::kServer ? "auto" : "none";
  const std::string max_sample = max_sample_bytes == 0
                                     ? std::string()
                                     : "\n    <MaxSampleSize>" +
                                           std::to_string(std::min<uint64_t>(max_sample_bytes, 2147483647u)) +
                                           "B</MaxSampleSize>";
  return R"(<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface name="lo"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
    <MaxMessageSize>65500B</MaxMessageSize>
    <FragmentSize>62000B</FragmentSize>
  </General>
  <Discovery>
    <ParticipantIndex>)" +
         std::string(index) + R"(</ParticipantIndex>
    <MaxAutoParticipantIndex>)" +
         std::to_string(kMaxAutoParticipantIndex) + R"(</MaxAutoParticipantIndex>
    <Peers><Peer address="127.0.0.1"/></Peers>
  </Discovery>
  <Internal>
    <!-- Up to 4 MiB, as far as net.core.rmem_max allows (Debian's default is 208 KiB): with a
         hundred participants on one host the discovery bursts overflow smaller buffers and the
         lost packets wait for retransmission (128 client processes: 6 M UDP receive-buffer drops). -->
    <SocketReceiveBufferSize min="default" max="4MiB"/>)" +
         max_sample + R"(
  </Internal>
</Domain></CycloneDDS>)";
}

namespace {

/// True if every participant index of the built-in config is taken on this host: each index
/// holds the unicast discovery port 7400 + 250 * domain + 10 + 2 * index (RTPS port mapping).
bool participantIndicesExhausted(int domain_id) {
  for (int index = 0; index <= kMaxAutoParticipantIndex; ++index) {
    const int port = 7400 + 250 * domain_id + 10 + 2 * index;
    if (port > 65535) return false;
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0) return false;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    const bool free_port = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    ::close(fd);
    if (free_port) return false;
  }
  return true;
}

}  // namespace

std::string participantLimitAdvice(int domain_id) {
  return "all " + std::to_string(kMaxAutoParticipantIndex + 1) + " DDS participant indices of domain " +
         std::to_string(domain_id) +
         " are taken on this host (occ4d's built-in Cyclone config gives one to every occ4d-server process, "
         "primary or standby; clients and publishers take none). Stop servers you do not need, "
         "use another --domain, or set CYCLONEDDS_URI to a Cyclone config with a larger "
         "Discovery/MaxAutoParticipantIndex";
}

StatusOr<dds_entity_t> joinDomain(int domain_id, bool builtin_config, const dds_qos_t* participant_qos,
                                  ParticipantRole role, uint64_t max_sample_bytes) {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  if (builtin_config && !(uri && *uri)) {
    const dds_entity_t domain =
        dds_create_domain(dds_domainid_t(domain_id), builtinConfigXml(role, max_sample_bytes).c_str());
    // PRECONDITION_NOT_MET: this process already created the domain (server and client in one process).
    if (domain < 0 && domain != DDS_RETCODE_PRECONDITION_NOT_MET) {
      // Cyclone logs its reason but returns only "Error": find the usual one ourselves.
      return Status::error(
          "cannot create DDS domain " + std::to_string(domain_id) + ": " +
          (participantIndicesExhausted(domain_id)
               ? participantLimitAdvice(domain_id)
               : std::string(dds_strretcode(domain)) + " (Cyclone's log above names the cause)"));
    }
  }
  const dds_entity_t participant =
      dds_create_participant(dds_domainid_t(domain_id), participant_qos, nullptr);
  if (participant < 0)
    return Status::error("cannot join DDS domain " + std::to_string(domain_id) + ": " +
                         dds_strretcode(participant));
  return participant;
}

dds_qos_t* makeSecureParticipantQos(const SecurityFiles& files) {
  auto uri = [](const std::string& path) {
    return path.rfind("file:", 0) == 0 || path.rfind("data:", 0) == 0 ? path : "file:" + path;
  };
  dds_qos_t* qos = dds_create_qos();
  // The plugins by their default names (Debian ships them with libddsc).
  dds_qset_prop(qos, "dds.sec.auth.library.path", "dds_security_auth");
  dds_qset_prop(qos, "dds.sec.auth.library.init", "init_authentication");
  dds_qset_prop(qos, "dds.sec.auth.library.finalize", "finalize_authentication");
  dds_qset_prop(qos, "dds.sec.access.library.path", "dds_security_ac");
  dds_qset_prop(qos, "dds.sec.access.library.init", "init_access_control");
  dds_qset_prop(qos, "dds.sec.access.library.finalize", "finalize_access_control");
  dds_qset_prop(qos, "dds.sec.crypto.library.path", "dds_security_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.init", "init_crypto");
  dds_qset_prop(qos, "dds.sec.crypto.library.finalize", "finalize_crypto");
  dds_qset_prop(qos, "dds.sec.auth.identity_ca", uri(files.identity_ca).c_str());
  dds_qset_prop(qos, "dds.sec.auth.identity_certificate", uri(files.identity_certificate).c_str());
  dds_qset_prop(qos, "dds.sec.auth.private_key", uri(files.private_key).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions_ca", uri(files.permissions_ca).c_str());
  dds_qset_prop(qos, "dds.sec.access.governance", uri(files.governance).c_str());
  dds_qset_prop(qos, "dds.sec.access.permissions", uri(files.permissions).c_str());
  return qos;
}

dds_qos_t* makeQos(Stream stream) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
  switch (stream) {
    case Stream::kFrameAcks:
      // Volatile, a deep history: a producer's burst of frames gets a verdict for each.
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1024);
      break;
    case Stream::kFrames:
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 8);
      break;
    case Stream::kRequests:
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 256);
      // A client is "connected" once one server's reader matched; with a failover group (or a
      // server restarted while the client lived) the active server's reader may match a moment
      // later, and a volatile request would never reach it. Transient-local with a lifespan
      // hands the requests of the last seconds to a reader that matches late; older ones expire.
      // Clients set the lifespan to their calls' timeout (makeRequestQos); this is the shortest.
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_lifespan(qos, DDS_MSECS(kMinRequestLifespan.count()));
      break;
    case Stream::kReplies:
      // Volatile: the server keeps no reply once its reader acknowledged it (no history for a
      // later reader in the same partition, no streamed export held in memory). The server waits
      // for the client's reader to match a new per-client writer before its first reply.
      dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 64);
      break;
  }
  return qos;
}

dds_qos_t* makeRequestQos(std::chrono::milliseconds caller_wait) {
  dds_qos_t* qos = makeQos(Stream::kRequests);
  // A lifespan of 2 s lost the requests of CLI clients (240 s timeout) when 128 of them started
  // at once on a loaded host: the server matched their writers more than 2 s after they wrote.
  const auto lifespan = std::clamp(caller_wait, kMinRequestLifespan, kMaxRequestLifespan);
  dds_qset_lifespan(qos, DDS_MSECS(lifespan.count()));
  return qos;
}

std::string replyPartition(const std::string& client_id, uint64_t session) {
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(session));
  return "occ4d.client." + client_id + "." + hex;
}

Status isValidClientId(std::string_view id) {
  auto fail = [](std::string w) { return Status::error(std::move(w)); };
  if (id.empty()) return fail("client id is empty");
  if (id.size() > kMaxClientIdLength)
    return fail("client id is " + std::to_string(id.size()) + " characters long; at most " +
                std::to_string(kMaxClientIdLength));
  for (size_t i = 0; i < id.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(id[i]);
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
                    c == '_' || c == '-';
    if (!ok) {
      const std::string shown =
          (c >= 0x21 && c < 0x7f) ? std::string("'") + char(c) + "'" : "byte " + std::to_string(int(c));
      return fail("client id has " + shown + " at position " + std::to_string(i) +
                  "; use only letters, digits, '.', '_' and '-' (no partition wildcards * ? [ ], no path "
                  "separators)");
    }
  }
  if (id.front() == '.') return fail("client id must not start with '.'");
  if (id.find("..") != std::string_view::npos) return fail("client id must not contain '..'");
  return Status::success();
}

uint64_t randomU64() {
  static thread_local std::random_device rd;
  return uint64_t(rd()) << 32 | rd();
}

std::string makeClientId() {
  char host[64] = {0};
  gethostname(host, sizeof(host) - 1);
  std::string h;
  for (const char* c = host; *c && h.size() < 48; ++c)
    h += (std::isalnum(static_cast<unsigned char>(*c)) || *c == '-' || *c == '_') ? *c : '-';
  if (h.empty()) h = "host";
  std::ostringstream id;
  id << h << "-" << getpid() << "-" << std::hex << randomU64();
  return id.str();
}

}  // namespace occ4d::transport
