#pragma once
// A fixed pool of worker threads taking jobs from one queue. Planning gets its own pool so that
// long plans never hold up occupancy queries.

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace occ4d::server {

class WorkQueue {
 public:
  using Job = std::function<void()>;
  /// `nice` > 0 lowers the workers' scheduling priority by that much (Linux: per thread).
  WorkQueue(std::string name, int threads, int nice = 0);
  ~WorkQueue();
  WorkQueue(const WorkQueue&) = delete;
  WorkQueue& operator=(const WorkQueue&) = delete;

  void push(Job job);
  /// Finishes queued jobs, then joins the threads.
  void stop();
  size_t pending() const;

 private:
  void run(int nice);
  std::string name_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Job> jobs_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace occ4d::server
