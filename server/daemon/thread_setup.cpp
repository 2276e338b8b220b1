#include "thread_setup.hpp"

#include <pthread.h>
#include <sched.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>

namespace occ4d::server {

void nameThisThread(const std::string& what) {
  const std::string name = ("occ4d-" + what).substr(0, 15);
  pthread_setname_np(pthread_self(), name.c_str());
}

void lowerThisThread(int nice, const std::string& who) {
  // On Linux a thread is a task with its own nice value; raising it needs no privilege.
  if (nice > 0 && setpriority(PRIO_PROCESS, id_t(gettid()), getpriority(PRIO_PROCESS, 0) + nice) != 0)
    spdlog::warn("{}: cannot lower its priority: {}", who, std::strerror(errno));
}

namespace {
/// struct sched_attr of sched_setattr(2) (glibc 2.36 has no wrapper).
struct SchedAttr {
  uint32_t size = sizeof(SchedAttr);
  uint32_t sched_policy = 0;
  uint64_t sched_flags = 0;
  int32_t sched_nice = 0;
  uint32_t sched_priority = 0;
  uint64_t sched_runtime = 0, sched_deadline = 0, sched_period = 0;
  uint32_t sched_util_min = 0, sched_util_max = 0;
};
}  // namespace

bool setThreadSlice(pid_t tid, int us) {
#if defined(SYS_sched_setattr) && defined(SYS_sched_getattr)
  SchedAttr attr;
  if (syscall(SYS_sched_getattr, tid, &attr, sizeof attr, 0) != 0) return false;
  if (attr.sched_policy != SCHED_OTHER && attr.sched_policy != SCHED_BATCH) return false;
  attr.size = sizeof attr;
  attr.sched_flags = 0;
  attr.sched_runtime = uint64_t(us) * 1000;
  return syscall(SYS_sched_setattr, tid, &attr, 0) == 0;
#else
  (void)tid;
  (void)us;
  return false;
#endif
}

std::vector<pid_t> threadsNamed(const std::string& prefix) {
  std::vector<pid_t> tids;
  std::error_code ec;
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task", ec)) {
    std::ifstream comm(task.path() / "comm");
    std::string name;
    if (std::getline(comm, name) && name.rfind(prefix, 0) == 0)
      tids.push_back(pid_t(std::stol(task.path().filename().string())));
  }
  return tids;
}

}  // namespace occ4d::server
