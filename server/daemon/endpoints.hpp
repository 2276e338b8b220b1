#pragma once
// Request endpoints of occ4d-server. Each register* function adds one family of request/reply
// topics to the server before it starts.

#include <chrono>
#include <memory>
#include <string>

#include "cancel_book.hpp"
#include "occ4d_common.h"
#include "server.hpp"

namespace occ4d::server {

void registerQueryEndpoints(Occ4dServer& server);
class ForecastRunner;
/// plan / check / rollout; rollout needs `forecaster` (may be null: rollout then says why not).
void registerPlanEndpoints(Occ4dServer& server, ForecastRunner* forecaster);

/// The sender of a request, kept until its reply is written.
struct RequestMeta {
  std::string client_id;
  uint64_t seq = 0;
  std::chrono::steady_clock::time_point received = std::chrono::steady_clock::now();
  std::shared_ptr<RequestControl> control;  ///< planning requests: lets the client cancel
};

inline RequestMeta requestMeta(const occ4d_msgs_RequestHeader& h) {
  return {h.client_id ? h.client_id : "", h.seq, std::chrono::steady_clock::now(), nullptr};
}

/// Reply status codes (proto/occ4d_common.idl).
enum ReplyStatus : int32_t { kOk = 0, kBadRequest = 1, kServerError = 2, kNotReady = 3, kCancelled = 4 };

/// A reply header pointing into `meta` and `error` (both must outlive the write).
inline occ4d_msgs_ReplyHeader replyHeader(const RequestMeta& meta, int32_t status, const std::string& error) {
  occ4d_msgs_ReplyHeader h{};
  h.client_id = const_cast<char*>(meta.client_id.c_str());
  h.seq = meta.seq;
  h.status = status;
  h.error = const_cast<char*>(error.c_str());
  h.server_time_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - meta.received).count();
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

/// Points of a request: finite and not too many, else a message for the sender.
bool checkPoints(const occ4d_msgs_Vec3* points, uint32_t n, uint32_t max_points, std::string* error);

}  // namespace occ4d::server
