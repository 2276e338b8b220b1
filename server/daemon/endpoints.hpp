#pragma once
// Request endpoints of occ4d-server. Each register* function adds one family of request/reply
// topics to the server before it starts.

#include <chrono>
#include <memory>
#include <string>

#include "cancel_book.hpp"
#include "occ4d_common.h"
#include "request_validation.hpp"
#include "server.hpp"

namespace occ4d::server {

void registerQueryEndpoints(Occ4dServer& server);
class ForecastRunner;
/// plan / check / rollout; rollout needs `forecaster` (may be null: rollout then says why not).
void registerPlanEndpoints(Occ4dServer& server, ForecastRunner* forecaster);

/// Reply status codes (proto/occ4d_common.idl).
enum ReplyStatus : int32_t { kOk = 0, kBadRequest = 1, kServerError = 2, kNotReady = 3, kCancelled = 4 };

/// A reply header pointing into `meta` and `error` (both must outlive the write).
inline occ4d_msgs_ReplyHeader replyHeader(const RequestMeta& meta, int32_t status, const std::string& error) {
  occ4d_msgs_ReplyHeader h{};
  h.client_id = const_cast<char*>(meta.client_id.c_str());
  h.session = meta.session;
  h.seq = meta.seq;
  h.nonce = meta.nonce;
  h.status = status;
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
