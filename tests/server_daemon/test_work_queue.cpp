// WorkQueue::tryPush: a pool's queue holds at most the bound it is given; the job beyond it is
// refused (the server answers "server busy"), and one fits again once a worker took a job.

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "work_queue.hpp"

using occ4d::server::WorkQueue;

TEST(WorkQueue, TryPushRefusesBeyondItsBound) {
  WorkQueue pool("test", 1);
  std::mutex m;
  std::condition_variable cv;
  bool release = false;
  std::atomic<int> ran{0};
  auto blocker = [&] {
    std::unique_lock lock(m);
    cv.wait(lock, [&] { return release; });
    ++ran;
  };
  ASSERT_TRUE(pool.tryPush(blocker, 2));
  // The worker takes the blocker (running, no longer pending); waited for, never slept on.
  for (auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30); pool.running() == 0;) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline);
    std::this_thread::yield();
  }
  EXPECT_TRUE(pool.tryPush([&] { ++ran; }, 2));
  EXPECT_TRUE(pool.tryPush([&] { ++ran; }, 2));
  EXPECT_FALSE(pool.tryPush([&] { ++ran; }, 2)) << "a third job waited in a queue bounded at 2";
  EXPECT_EQ(pool.pending(), 2u);
  {
    std::lock_guard lock(m);
    release = true;
  }
  cv.notify_all();
  pool.stop();
  EXPECT_EQ(ran.load(), 3);
}
