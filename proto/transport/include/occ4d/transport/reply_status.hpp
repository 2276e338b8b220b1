#pragma once
// The reply status on the wire: occ4d::ReplyStatus (model/core) is the IDL's ReplyStatus
// (proto/occ4d_common.idl), checked here.

#include <cstdint>

#include "occ4d/model/reply_status.hpp"
#include "occ4d_common.h"

namespace occ4d::transport {

static_assert(int32_t(ReplyStatus::kOk) == occ4d_msgs_REPLY_OK);
static_assert(int32_t(ReplyStatus::kBadRequest) == occ4d_msgs_REPLY_BAD_REQUEST);
static_assert(int32_t(ReplyStatus::kServerError) == occ4d_msgs_REPLY_SERVER_ERROR);
static_assert(int32_t(ReplyStatus::kNotReady) == occ4d_msgs_REPLY_NOT_READY);
static_assert(int32_t(ReplyStatus::kCancelled) == occ4d_msgs_REPLY_CANCELLED);

/// ReplyHeader.status of `s`.
constexpr int32_t toWire(ReplyStatus s) { return int32_t(s); }

}  // namespace occ4d::transport
