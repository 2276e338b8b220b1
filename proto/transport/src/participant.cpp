#include "occ4d/transport/participant.hpp"

#include <unistd.h>

#include <cstdlib>
#include <random>
#include <sstream>

namespace occ4d::transport {

std::string builtinConfigXml() {
  return R"(<CycloneDDS><Domain id="any">
  <General>
    <Interfaces><NetworkInterface name="lo"/></Interfaces>
    <AllowMulticast>false</AllowMulticast>
    <MaxMessageSize>65500B</MaxMessageSize>
    <FragmentSize>62000B</FragmentSize>
  </General>
  <Discovery>
    <ParticipantIndex>auto</ParticipantIndex>
    <MaxAutoParticipantIndex>160</MaxAutoParticipantIndex>
    <Peers><Peer address="127.0.0.1"/></Peers>
  </Discovery>
  <Internal>
    <SocketReceiveBufferSize min="default"/>
  </Internal>
</Domain></CycloneDDS>)";
}

dds_entity_t joinDomain(int domain_id, bool builtin_config, std::string* error, const dds_qos_t* participant_qos) {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  if (builtin_config && !(uri && *uri)) {
    const dds_entity_t domain = dds_create_domain(dds_domainid_t(domain_id), builtinConfigXml().c_str());
    // PRECONDITION_NOT_MET: this process already created the domain (server and client in one process).
    if (domain < 0 && domain != DDS_RETCODE_PRECONDITION_NOT_MET) {
      if (error) *error = std::string("cannot create DDS domain: ") + dds_strretcode(domain);
      return domain;
    }
  }
  const dds_entity_t participant = dds_create_participant(dds_domainid_t(domain_id), participant_qos, nullptr);
  if (participant < 0 && error)
    *error = "cannot join DDS domain " + std::to_string(domain_id) + ": " + dds_strretcode(participant);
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
    case Stream::kFrames:
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 8);
      break;
    case Stream::kRequests:
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 256);
      // A client is "connected" once one server's reader matched; with a failover group (or a
      // server restarted while the client lived) the active server's reader may match a moment
      // later, and a volatile request would never reach it. Transient-local with a short lifespan
      // hands the requests of the last seconds to a reader that matches late; older ones expire.
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_lifespan(qos, DDS_SECS(2));
      break;
    case Stream::kReplies:
      // Transient-local: a reply written before the server's new per-client writer matched the
      // client's reader still reaches it when the match completes.
      dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
      dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 64);
      break;
  }
  return qos;
}

std::string makeClientId() {
  char host[64] = {0};
  gethostname(host, sizeof(host) - 1);
  std::random_device rd;
  std::ostringstream id;
  id << host << "-" << getpid() << "-" << std::hex << (uint64_t(rd()) << 32 | rd());
  return id.str();
}

}  // namespace occ4d::transport
