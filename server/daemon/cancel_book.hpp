#pragma once
// Cancellation of planning requests (plan, check, rollout). A client that stops waiting - it was
// cancelled or timed out - asks the server to drop the request, so that a queue of abandoned
// plans does not delay the requests someone still waits for.
//
// Each heavy request is tracked from dispatch until its job is destroyed. A cancel marks it: a
// queued job then answers "cancelled" without running; a running rollout stops before its next
// step; a running plan or check (a few ms) finishes but is answered as cancelled.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>

namespace occ4d::server {

class CancelBook;

/// What a cancel did (proto/occ4d_plan.idl CancelReply.outcome).
enum class CancelOutcome : int8_t { kDropped = 0, kStopping = 1, kNotFound = 2, kRefused = 3 };
const char* cancelOutcomeName(CancelOutcome o);

/// One tracked request, shared by its job. Leaves the book when the job lets go of it.
class RequestControl {
 public:
  ~RequestControl();
  RequestControl(const RequestControl&) = delete;
  RequestControl& operator=(const RequestControl&) = delete;

  /// Marks the request running; false if it was cancelled before (then it must not run).
  [[nodiscard]] bool start();
  bool cancelled() const { return cancelled_.load(std::memory_order_acquire); }

 private:
  friend class CancelBook;
  RequestControl(CancelBook* book, std::string client_id, uint64_t seq, uint64_t participant)
      : book_(book), client_id_(std::move(client_id)), seq_(seq), participant_(participant) {}
  CancelBook* book_;
  std::string client_id_;
  uint64_t seq_;
  uint64_t participant_;
  std::atomic<bool> cancelled_{false};
  bool started_ = false;  // guarded by the book's mutex
};

class CancelBook {
 public:
  /// How long a cancel that arrived before its request is remembered (request and cancel travel
  /// on different topics, so the cancel can overtake its request).
  static constexpr std::chrono::seconds kEarlyCancelMemory{5};
  static constexpr size_t kMaxEarlyCancels = 4096;

  /// Starts tracking request `seq` of `client_id` (the server passes its client key: id and
  /// session) sent by DDS participant `participant` (0 = unknown); already cancelled if its cancel
  /// came first from the same participant.
  [[nodiscard]] std::shared_ptr<RequestControl> track(const std::string& client_id, uint64_t seq,
                                                      uint64_t participant = 0);
  /// Cancels request `seq` of `client_id` (only the sender's own requests can be reached): a cancel
  /// from another participant than the request's is refused, whatever client id it names.
  [[nodiscard]] CancelOutcome cancel(const std::string& client_id, uint64_t seq, uint64_t participant = 0);
  size_t tracked() const;
  /// Tracked requests still waiting in a queue, and those running (for status).
  std::pair<size_t, size_t> queuedAndRunning() const;

 private:
  friend class RequestControl;
  using Key = std::pair<std::string, uint64_t>;
  void forget(const RequestControl& control);
  void pruneEarlyLocked(std::chrono::steady_clock::time_point now);

  mutable std::mutex mutex_;
  std::map<Key, RequestControl*> live_;
  struct Early {
    std::chrono::steady_clock::time_point when;
    uint64_t participant;
  };
  std::map<Key, Early> early_;
};

}  // namespace occ4d::server
