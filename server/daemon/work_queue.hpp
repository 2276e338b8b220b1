#pragma once
// A fixed pool of worker threads taking jobs from one queue. Planning gets its own pool so that
// long plans never hold up occupancy queries.

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "thread_setup.hpp"

namespace occ4d::server {

/// Requests waiting in a worker pool's queue, and running on its workers now (status replies).
struct QueueLoad {
  uint32_t queued = 0, running = 0;
};

class WorkQueue {
 public:
  using Job = std::function<void()>;
  /// The workers are named "occ4d-<name>"; `nice` > 0 lowers their priority by that much,
  /// `slice_us` > 0 gives them that scheduler slice (Linux: per thread; thread_setup.hpp).
  WorkQueue(std::string name, int threads, int nice = 0, int slice_us = 0);
  ~WorkQueue();
  WorkQueue(const WorkQueue&) = delete;
  WorkQueue& operator=(const WorkQueue&) = delete;

  void push(Job job);
  /// Queues `job` unless `max_pending` jobs already wait for a worker (then false: the caller
  /// refuses the request; a queue without bound let a flood hold honest requests for minutes).
  bool tryPush(Job job, size_t max_pending);
  /// Runs the queued jobs (the server's jobs answer "shutting down" at once when it stops), then
  /// joins the threads.
  void stop();
  /// Jobs waiting for a worker.
  size_t pending() const;
  /// Jobs a worker is running now.
  size_t running() const { return running_.load(); }
  /// Jobs whose exception escaped them (each is logged; the worker goes on).
  uint64_t failures() const { return failures_.load(); }

 private:
  void run(int nice, int slice_us);
  std::string name_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  bool stopping_ = false;
  std::atomic<uint64_t> failures_{0};
  std::atomic<size_t> running_{0};
  std::vector<std::thread> threads_;
};

}  // namespace occ4d::server
