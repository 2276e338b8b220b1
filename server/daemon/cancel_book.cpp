#include "cancel_book.hpp"

namespace occ4d::server {

const char* cancelOutcomeName(CancelOutcome o) {
  switch (o) {
    case CancelOutcome::kDropped:
      return "dropped before it ran";
    case CancelOutcome::kStopping:
      return "stopping while it runs";
    case CancelOutcome::kNotFound:
      return "not found (already answered, or not received yet)";
    case CancelOutcome::kRefused:
      return "refused (the request came from another participant)";
  }
  return "?";
}

RequestControl::~RequestControl() { book_->forget(*this); }

bool RequestControl::start() {
  std::lock_guard lock(book_->mutex_);
  if (cancelled_.load(std::memory_order_relaxed)) return false;
  started_ = true;
  return true;
}

namespace {
// Participants are compared exactly: an unknown (0) one matches only another unknown one.
bool sameSender(uint64_t a, uint64_t b) { return a == b; }
}  // namespace

std::shared_ptr<RequestControl> CancelBook::track(const std::string& client_id, uint64_t seq,
                                                  uint64_t participant) {
  // make_shared cannot reach the private constructor.
  std::shared_ptr<RequestControl> control(new RequestControl(this, client_id, seq, participant));
  std::lock_guard lock(mutex_);
  Key key{client_id, seq};
  auto early = early_.find(key);
  if (early != early_.end()) {
    if (sameSender(early->second.participant, participant))
      control->cancelled_.store(true, std::memory_order_release);
    early_.erase(early);
  }
  live_[std::move(key)] = control.get();
  return control;
}

CancelOutcome CancelBook::cancel(const std::string& client_id, uint64_t seq, uint64_t participant) {
  std::lock_guard lock(mutex_);
  const Key key{client_id, seq};
  auto it = live_.find(key);
  if (it == live_.end()) {
    const auto now = std::chrono::steady_clock::now();
    pruneEarlyLocked(now);
    if (early_.size() < kMaxEarlyCancels) early_[key] = {now, participant};
    return CancelOutcome::kNotFound;
  }
  RequestControl& c = *it->second;
  if (!sameSender(c.participant_, participant)) return CancelOutcome::kRefused;
  c.cancelled_.store(true, std::memory_order_release);
  return c.started_ ? CancelOutcome::kStopping : CancelOutcome::kDropped;
}

size_t CancelBook::tracked() const {
  std::lock_guard lock(mutex_);
  return live_.size();
}

std::pair<size_t, size_t> CancelBook::queuedAndRunning() const {
  std::lock_guard lock(mutex_);
  size_t running = 0;
  for (const auto& [key, control] : live_) running += control->started_ ? 1 : 0;
  return {live_.size() - running, running};
}

void CancelBook::forget(const RequestControl& control) {
  std::lock_guard lock(mutex_);
  auto it = live_.find(Key{control.client_id_, control.seq_});
  if (it != live_.end() && it->second == &control) live_.erase(it);
}

void CancelBook::pruneEarlyLocked(std::chrono::steady_clock::time_point now) {
  for (auto it = early_.begin(); it != early_.end();) {
    if (now - it->second.when > kEarlyCancelMemory)
      it = early_.erase(it);
    else
      ++it;
  }
}

}  // namespace occ4d::server
