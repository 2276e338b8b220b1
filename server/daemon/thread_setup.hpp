#pragma once
// Names and scheduling of the server's own threads (Linux: both are per thread). Names show in
// top -H, perf and /proc/<pid>/task/*/comm; nice values and time slices are how long requests
// (planning, export) are kept from delaying short ones (queries) on a saturated machine.

#include <sys/types.h>

#include <string>
#include <vector>

namespace occ4d::server {

/// Names the calling thread "occ4d-<what>" (cut to the kernel's 15 characters).
void nameThisThread(const std::string& what);

/// Lowers the calling thread's priority by `nice` (> 0; Linux: per thread, no privilege). Logs a
/// warning and goes on where the system refuses (the thread then runs as before).
void lowerThisThread(int nice, const std::string& who);

/// Gives thread `tid` (0: the calling one) a scheduler time slice of `us` microseconds, its
/// policy and nice kept (sched_setattr's sched_runtime; Linux >= 6.12 EEVDF, no privilege). A
/// waking thread with a shorter slice than the running one preempts it at once, where one with
/// the default slice (0.7-3 ms) may wait for the running thread's slice to end: the short slice
/// is for threads that wake for a few microseconds of work (a query's hops). The kernel clamps `us`
/// to 100..100000. False where refused or unsupported (the thread keeps its slice).
bool setThreadSlice(pid_t tid, int us);

/// This process's threads whose names begin with `prefix` (/proc/self/task/*/comm).
std::vector<pid_t> threadsNamed(const std::string& prefix);

}  // namespace occ4d::server
