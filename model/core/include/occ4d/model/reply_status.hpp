#pragma once
// The status every reply carries (ReplyHeader.status on the wire, proto/occ4d_common.idl's
// ReplyStatus; proto/transport/reply_status.hpp checks at compile time that both agree). Server
// endpoints answer with it, the client maps it to client::Error kinds.

#include <cstdint>
#include <string_view>

namespace occ4d {

enum class ReplyStatus : int32_t {
  kOk = 0,
  kBadRequest = 1,   ///< the request is refused; the error says why
  kServerError = 2,  ///< the server failed (or is shutting down) while answering
  kNotReady = 3,     ///< the server has nothing to answer from yet (no forecast fused, ...)
  kCancelled = 4,    ///< cancelled by the client
};

/// "ok", "bad request", "server error", "not ready", "cancelled"; "unknown status" otherwise.
constexpr std::string_view replyStatusName(ReplyStatus s) {
  switch (s) {
    case ReplyStatus::kOk:
      return "ok";
    case ReplyStatus::kBadRequest:
      return "bad request";
    case ReplyStatus::kServerError:
      return "server error";
    case ReplyStatus::kNotReady:
      return "not ready";
    case ReplyStatus::kCancelled:
      return "cancelled";
  }
  return "unknown status";
}

/// The status a wire value names; a value no server sends is a server error.
constexpr ReplyStatus replyStatusFromWire(int32_t v) {
  return v >= 0 && v <= int32_t(ReplyStatus::kCancelled) ? ReplyStatus(v) : ReplyStatus::kServerError;
}

}  // namespace occ4d
