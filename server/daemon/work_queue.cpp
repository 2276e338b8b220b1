#include "work_queue.hpp"

#include <spdlog/spdlog.h>

namespace occ4d::server {

WorkQueue::WorkQueue(std::string name, int threads, int nice, int slice_us) : name_(std::move(name)) {
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this, nice, slice_us] { run(nice, slice_us); });
}

WorkQueue::~WorkQueue() { stop(); }

void WorkQueue::push(Job job) {
  {
    std::lock_guard lock(mutex_);
    jobs_.push_back(std::move(job));
  }
  cv_.notify_one();
}

bool WorkQueue::tryPush(Job job, size_t max_pending) {
  {
    std::lock_guard lock(mutex_);
    if (jobs_.size() >= max_pending) return false;
    jobs_.push_back(std::move(job));
  }
  cv_.notify_one();
  return true;
}

void WorkQueue::stop() {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  for (auto& t : threads_) t.join();
  threads_.clear();
}

size_t WorkQueue::pending() const {
  std::lock_guard lock(mutex_);
  return jobs_.size();
}

void WorkQueue::run(int nice, int slice_us) {
  nameThisThread(name_);
  lowerThisThread(nice, name_ + " worker");
  if (slice_us > 0 && !setThreadSlice(0, slice_us))
    spdlog::debug("{} worker: the scheduler refused a {} us slice", name_, slice_us);
  for (;;) {
    Job job;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;
      job = std::move(jobs_.front());
      jobs_.pop_front();
      ++running_;  // under the lock: pending() + running() never misses a job between the two
    }
    try {
      job();
    } catch (const std::exception& e) {
      // A job must never take the server down; the failure is logged and the worker goes on.
      ++failures_;
      spdlog::error("{} worker: job failed: {}", name_, e.what());
    } catch (...) {
      ++failures_;
      spdlog::error("{} worker: job failed with an unknown exception", name_);
    }
    --running_;
  }
}

}  // namespace occ4d::server
