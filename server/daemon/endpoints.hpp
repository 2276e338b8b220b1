#pragma once
// Request endpoints of occ4d-server. registerEndpoints (endpoints.cpp) adds every one of them, in
// one place, before the server starts; each register* function below adds one family of
// request/reply topics (endpoints_<family>.cpp).

#include <chrono>
#include <memory>
#include <string>

#include "cancel_book.hpp"
#include "occ4d/transport/reply_status.hpp"
#include "occ4d_common.h"
#include "request_validation.hpp"
#include "server.hpp"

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

}  // namespace occ4d::server
