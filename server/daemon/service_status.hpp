#pragma once
// The "ok or why not" of every endpoint service's answer (plan_service.hpp, export_service.hpp):
// the reply status and, unless ok, why. The DDS side writes both into the reply header as they are.

#include <string>
#include <utility>

#include "occ4d/model/reply_status.hpp"

namespace occ4d::server {

struct ServiceStatus {
  ReplyStatus status = ReplyStatus::kOk;
  std::string error;
  bool ok() const { return status == ReplyStatus::kOk; }
  void fail(ReplyStatus s, std::string why) {
    status = s;
    error = std::move(why);
  }
};

/// An answer of type Answer (a ServiceStatus) to a request its decoder refused: kBadRequest, why.
template <typename Answer>
Answer refusedAnswer(std::string why) {
  Answer a;
  a.fail(ReplyStatus::kBadRequest, std::move(why));
  return a;
}

}  // namespace occ4d::server
