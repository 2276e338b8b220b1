// Issue 29: the server's threads are named, the threads a query crosses get the scheduler slice
// of query_slice_us, and the planning workers run plan_nice lower. Checked on a real occ4d-server
// process from the outside (/proc, getpriority and sched_getattr of its threads), as an operator
// would with top -H or chrt -p.

#include <gtest/gtest.h>
#include <sched.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include "process.hpp"
#include "test_domains.hpp"

using namespace occ4d::testing;
using namespace std::chrono_literals;

namespace {

constexpr int kDomain = occ4d::testing::domains::kThreadPriorities;

struct SchedAttr {
  uint32_t size = sizeof(SchedAttr);
  uint32_t sched_policy = 0;
  uint64_t sched_flags = 0;
  int32_t sched_nice = 0;
  uint32_t sched_priority = 0;
  uint64_t sched_runtime = 0, sched_deadline = 0, sched_period = 0;
  uint32_t sched_util_min = 0, sched_util_max = 0;
};

struct ThreadInfo {
  int policy = -1;
  int nice = 0;
  uint64_t slice_ns = 0;  // sched_runtime: the thread's slice (the kernel's default unless set)
};

/// The threads of `pid` by name (several of one name: all of them).
std::multimap<std::string, ThreadInfo> threadsOf(pid_t pid) {
  std::multimap<std::string, ThreadInfo> out;
  for (const auto& task : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task")) {
    std::ifstream comm(task.path() / "comm");
    std::string name;
    if (!std::getline(comm, name)) continue;
    const pid_t tid = pid_t(std::stol(task.path().filename().string()));
    ThreadInfo info;
    SchedAttr attr;
    if (syscall(SYS_sched_getattr, tid, &attr, sizeof attr, 0) == 0) {
      info.policy = int(attr.sched_policy);
      info.nice = attr.sched_nice;
      info.slice_ns = attr.sched_runtime;
    }
    out.emplace(name, info);
  }
  return out;
}

/// The kernel's default slice (ns), as a new thread of the test itself has it.
uint64_t defaultSlice() {
  uint64_t ns = 0;
  std::thread([&] {
    SchedAttr attr;
    if (syscall(SYS_sched_getattr, 0, &attr, sizeof attr, 0) == 0) ns = attr.sched_runtime;
  }).join();
  return ns;
}

/// Whether this kernel takes a custom slice for a normal thread (Linux >= 6.12): tried on a
/// thread of the test itself.
bool kernelHasCustomSlices() {
  bool ok = false;
  std::thread([&] {
    SchedAttr attr;
    if (syscall(SYS_sched_getattr, 0, &attr, sizeof attr, 0) != 0) return;
    attr.sched_runtime = 200000;
    attr.sched_flags = 0;
    if (syscall(SYS_sched_setattr, 0, &attr, 0) != 0) return;
    SchedAttr back;
    ok = syscall(SYS_sched_getattr, 0, &back, sizeof back, 0) == 0 && back.sched_runtime == 200000;
  }).join();
  return ok;
}

using Threads = std::multimap<std::string, ThreadInfo>;

/// A server's threads once `settled` holds for them (each thread names and schedules itself when
/// it starts, which can be just after "ready"), or as they are after 30 s.
Threads serverThreads(const std::vector<std::string>& settings,
                      const std::function<bool(const Threads&)>& settled) {
  std::vector<std::string> argv = {OCC4D_SERVER_EXE, "--domain", std::to_string(kDomain),
                                   "--log-level",    "warn",     "--set",
                                   "plan_threads=2", "--set",    "query_threads=2"};
  for (const std::string& s : settings) argv.insert(argv.end(), {"--set", s});
  ChildProcess server(argv);
  EXPECT_TRUE(server.waitForOutput("ready", 120s)) << server.output();
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  Threads threads = threadsOf(server.pid());
  while (!settled(threads) && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(10ms);
    threads = threadsOf(server.pid());
  }
  return threads;
}

/// Every worker started and named (two of each pool, as serverThreads configures them).
bool allStarted(const Threads& t) {
  return t.count("occ4d-plan") == 2 && t.count("occ4d-query") == 2 && t.count("occ4d-dispatch") == 1 &&
         t.count("occ4d-ingest") == 1;
}

/// ... and the threads named `names` have a slice of `ns`.
bool slicesAre(const Threads& t, std::initializer_list<const char*> names, uint64_t ns) {
  for (const char* name : names)
    for (auto [it, end] = t.equal_range(name); it != end; ++it)
      if (it->second.slice_ns != ns) return false;
  return true;
}

TEST(ServerThreads, QueryPathShortSlicesPlanningLowerNice) {
  const bool slices = kernelHasCustomSlices();
  const auto threads = serverThreads({"query_slice_us=150", "plan_nice=7"}, [&](const Threads& t) {
    return allStarted(t) && (!slices || slicesAre(t, {"occ4d-query", "occ4d-dispatch", "recvUC"}, 150000));
  });
  ASSERT_EQ(threads.count("occ4d-plan"), 2u);
  ASSERT_EQ(threads.count("occ4d-query"), 2u);
  ASSERT_EQ(threads.count("occ4d-dispatch"), 1u);
  ASSERT_EQ(threads.count("occ4d-ingest"), 1u);
  ASSERT_GE(threads.count("recvUC"), 1u) << "Cyclone's unicast receive thread";
  const int base_nice = threads.find("occ4d-ingest")->second.nice;
  for (auto [it, end] = threads.equal_range("occ4d-plan"); it != end; ++it) {
    EXPECT_EQ(it->second.policy, SCHED_OTHER);
    EXPECT_EQ(it->second.nice, std::min(base_nice + 7, 19));
  }
  for (const char* name : {"occ4d-query", "occ4d-dispatch", "recvUC"})
    for (auto [it, end] = threads.equal_range(name); it != end; ++it) {
      EXPECT_EQ(it->second.policy, SCHED_OTHER) << name;
      EXPECT_EQ(it->second.nice, base_nice) << name;
    }
  const uint64_t kernel_slice = defaultSlice();
  // A kernel without custom slices (Linux < 6.12) refuses them: the server runs on, every
  // thread with the kernel's slice.
  const uint64_t query_slice = slices ? 150000u : kernel_slice;
  for (const char* name : {"occ4d-query", "occ4d-dispatch", "recvUC"})
    for (auto [it, end] = threads.equal_range(name); it != end; ++it)
      EXPECT_EQ(it->second.slice_ns, query_slice) << name;
  // Fusion and planning keep the kernel's slice: they run long, and a short one only adds switches.
  if (slices) {
    ASSERT_NE(kernel_slice, 150000u);
  }
  for (const char* name : {"occ4d-plan", "occ4d-ingest"})
    for (auto [it, end] = threads.equal_range(name); it != end; ++it)
      EXPECT_EQ(it->second.slice_ns, kernel_slice) << name;
}

TEST(ServerThreads, KernelSlicesWithQuerySliceZero) {
  const auto threads = serverThreads({"query_slice_us=0"}, allStarted);
  ASSERT_EQ(threads.count("occ4d-query"), 2u);
  const uint64_t kernel_slice = defaultSlice();
  for (const char* name : {"occ4d-query", "occ4d-dispatch", "recvUC"})
    for (auto [it, end] = threads.equal_range(name); it != end; ++it)
      EXPECT_EQ(it->second.slice_ns, kernel_slice) << name;
}

TEST(ServerThreads, AnOutOfRangeSliceIsAConfigError) {
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomain), "--set", "query_slice_us=-5"});
  EXPECT_NE(server.wait(60s), 0);
  EXPECT_NE(server.output().find("query_slice_us"), std::string::npos) << server.output();
}

}  // namespace
