#pragma once
// Request endpoints of occ4d-server. registerEndpoints (endpoints.cpp) adds every one of them, in
// one place, before the server starts; each register* function below adds one family of
// request/reply topics (endpoints_<family>.cpp).

#include <spdlog/spdlog.h>

#include <chrono>
#include <memory>
#include <string>
#include <utility>

#include "cancel_book.hpp"
#include "occ4d/transport/reply_status.hpp"
#include "occ4d_common.h"
#include "request_validation.hpp"
#include "server.hpp"
#include "service_status.hpp"

namespace occ4d::server {

class ForecastRunner;

/// Every request endpoint: query, plan, export and render. `forecaster` as for
/// registerPlanEndpoints.
void registerEndpoints(Occ4dServer& server, ForecastRunner* forecaster);

/// occupancy / box / flow / status (endpoints_query.cpp), on the query pool.
void registerQueryEndpoints(Occ4dServer& server);
/// plan / check / rollout on the planning pool, cancel on the query pool (endpoints_plan.cpp);
/// rollout needs `forecaster` (may be null: rollout then says why not).
void registerPlanEndpoints(Occ4dServer& server, ForecastRunner* forecaster);
/// export (endpoints_export.cpp), on the planning pool.
void registerExportEndpoint(Occ4dServer& server);
/// render (endpoints_render.cpp), on the planning pool.
void registerRenderEndpoint(Occ4dServer& server);

/// A reply header pointing into `meta` and `error` (both must outlive the write).
inline occ4d_msgs_ReplyHeader replyHeader(const RequestMeta& meta, ReplyStatus status,
                                          const std::string& error) {
  occ4d_msgs_ReplyHeader h{};
  h.client_id = const_cast<char*>(meta.client_id.c_str());
  h.session = meta.session;
  h.seq = meta.seq;
  h.nonce = meta.nonce;
  h.status = transport::toWire(status);
  h.error = const_cast<char*>(error.c_str());
  h.server_time_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - meta.received).count();
  return h;
}

/// Points a DDS sequence at `storage` without handing it ownership (the sample is written before
/// `storage` goes away).
template <typename Seq, typename Vec>
void setSeq(Seq& seq, Vec& storage) {
  seq._buffer = storage.data();
  seq._length = seq._maximum = uint32_t(storage.size());
  seq._release = false;
}

/// Adds an endpoint answered by a plain service, in the shape the export, render, occupancy, box
/// and flow endpoints share: on the dispatch thread `decode` (request_validation.hpp) reads the
/// DDS sample into its plain Query; the job answers it with `call(q)`, or `refuse(q, why)` when
/// the decoder refused it, counts a refused answer (!ok) in bad_requests (and logs it when `what`
/// names the request), then `convert(answer, meta, send)` (answer non-const: the reply may point into it)
/// fills the reply and calls send(&reply) while what the reply points into is alive (send(&reply, bytes)
/// for a streamed reply of that many bytes: the per-session bound of Occ4dServer::reply applies). `spec`
/// gives the topics, pool and inline test; its `prepare` is set here. Returns the endpoint's index.
template <typename Request, typename Query, typename Call, typename Refuse, typename Convert>
size_t addServiceEndpoint(Occ4dServer& server, Occ4dServer::EndpointSpec spec,
                          RequestVerdict (*decode)(const Request&, const RequestLimits&, Query*), Call call,
                          Refuse refuse, Convert convert, const char* what = nullptr) {
  struct Parts {
    Occ4dServer& server;
    size_t endpoint = 0;
    Call call;
    Refuse refuse;
    Convert convert;
    const char* what;
  };
  // One shared_ptr per job, whatever the three callables hold.
  auto parts =
      std::make_shared<Parts>(Parts{server, 0, std::move(call), std::move(refuse), std::move(convert), what});
  spec.prepare = [parts, decode](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
    Query q;
    RequestVerdict v = decode(*static_cast<const Request*>(sample), parts->server.config().requests, &q);
    return [parts = std::shared_ptr<const Parts>(parts), meta, q = std::move(q), v = std::move(v)]() {
      auto a = v.ok() ? parts->call(q) : parts->refuse(q, v.message);  // convert may point the reply into it
      if (!a.ok()) {
        ++parts->server.stats().bad_requests;
        if (parts->what)
          spdlog::info("{} request from '{}' refused: {}", parts->what, meta.client_id, a.error);
      }
      parts->convert(a, meta, [&](const void* reply, size_t stream_bytes = 0) {
        parts->server.reply(parts->endpoint, meta, reply, stream_bytes);
      });
    };
  };
  parts->endpoint = server.addEndpoint(std::move(spec));
  return parts->endpoint;
}

}  // namespace occ4d::server
