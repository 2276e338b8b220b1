#pragma once
// The result that says "ok, or why not" (docs/ARCHITECTURE.md "Ok or why not"): a message, empty
// when ok, in the manner of Ceres' and Abseil's status. Forecasters return one; the planner's
// results hold one beside their payload.

#include <string>
#include <utility>

namespace occ4d {

struct [[nodiscard]] Status {
  std::string message;  ///< why not; empty when ok

  bool ok() const { return message.empty(); }
  static Status success() { return {}; }
  /// A failure; an empty reason still fails (it reads "unspecified error").
  static Status error(std::string why) { return {why.empty() ? "unspecified error" : std::move(why)}; }
};

}  // namespace occ4d
