#pragma once
// The result that says "ok, or why not" (docs/ARCHITECTURE.md "Ok or why not"): a message, empty
// when ok, in the manner of Ceres' and Abseil's status. Every check and action returns a Status
// (`Status isValid() const`, `Status writePly(...)`); a function that returns a value or why not
// returns a StatusOr<T>, which holds either the value or a failed Status.

#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace occ4d {

struct [[nodiscard]] Status {
  std::string message;  ///< why not; empty when ok

  bool ok() const { return message.empty(); }
  static Status success() { return {}; }
  /// A failure; an empty reason still fails (it reads "unspecified error").
  static Status error(std::string why) { return {why.empty() ? "unspecified error" : std::move(why)}; }
};

/// A value, or the failed Status that says why there is none (Abseil's StatusOr). Built
/// implicitly from a T (ok) or from a failed Status, so a function returns either `value` or
/// `Status::error(why)`. Built from an ok Status it holds no value and is not ok: it fails with
/// "StatusOr built from an ok Status without a value" (a programming error, reported, never UB).
/// value(), operator* and operator-> on a failed one throw std::logic_error with its message:
/// checking ok() first is the caller's job, and forgetting it is a bug that must not read
/// uninitialized memory (an assert would vanish in the release builds).
template <class T>
class [[nodiscard]] StatusOr {
  static_assert(!std::is_same_v<std::decay_t<T>, Status>, "StatusOr<Status> is a Status");

 public:
  // NOLINTNEXTLINE(google-explicit-constructor): `return value;` is the point
  StatusOr(T value) : value_(std::move(value)) {}
  // NOLINTNEXTLINE(google-explicit-constructor): `return Status::error(why);` is the point
  StatusOr(Status status) : status_(std::move(status)) {
    if (status_.ok()) status_ = Status::error("StatusOr built from an ok Status without a value");
  }

  bool ok() const { return value_.has_value(); }
  /// Success when it holds a value, else why not.
  const Status& status() const& { return status_; }
  Status status() && { return std::move(status_); }

  const T& value() const& {
    check();
    return *value_;
  }
  T& value() & {
    check();
    return *value_;
  }
  T&& value() && {
    check();
    return std::move(*value_);
  }
  const T& operator*() const& { return value(); }
  T& operator*() & { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  const T* operator->() const { return &value(); }
  T* operator->() { return &value(); }

 private:
  void check() const {
    if (!value_) throw std::logic_error("StatusOr::value() on a failed result: " + status_.message);
  }

  Status status_;  ///< success when value_ is set
  std::optional<T> value_;
};

}  // namespace occ4d
