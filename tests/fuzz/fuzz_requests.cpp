// libFuzzer target over every request decoder of occ4d-server: the first byte picks one of the
// server's request endpoints (query, box, flow, status, plan, check, rollout, cancel, in the order
// they are registered), the rest is that request type's CDR, decoded by Cyclone's stream code and
// handed to the endpoint's own `prepare` (what the dispatch thread runs on each sample), whose job
// is then run on an empty map (its reply cannot go anywhere: the server is not on a domain).
// Export and render endpoints are left out: their jobs write files.

#include <spdlog/spdlog.h>

#include <cstdint>

#include "cdr.hpp"
#include "endpoints.hpp"
#include "server.hpp"

using namespace occ4d;

namespace {
server::Occ4dServer& fuzzServer() {
  static server::Occ4dServer* s = [] {
    spdlog::set_level(spdlog::level::off);
    server::ServerConfig c;
    c.map.fusion_threads = 1;
    auto* srv = new server::Occ4dServer(c);
    server::registerQueryEndpoints(*srv);
    server::registerPlanEndpoints(*srv, nullptr);
    return srv;
  }();
  return *s;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  server::Occ4dServer& srv = fuzzServer();
  const server::Occ4dServer::EndpointSpec& ep = srv.endpointSpec(data[0] % srv.endpointCount());
  fuzz::DecodedSample s(*ep.request_desc, data + 1, size - 1);
  const void* sample = s.as<void>();
  if (!sample) return 0;
  // The dispatch thread fills the meta from the sample's header and DDS sample info; the decoders
  // under test read the request itself, so a fixed meta is enough.
  server::RequestMeta meta;
  meta.client_id = "fuzz-client";
  meta.session = 1;
  meta.seq = 1;
  server::Occ4dServer::Job job = ep.prepare(sample, meta);
  if (job) job();
  return 0;
}
