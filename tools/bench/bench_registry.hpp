#pragma once
// occ4d-bench suites: each suite_<name>.cpp registers Google Benchmark cases named
// "<name>/<case>" and may add a summary that turns the collected runs into ratios
// (fast path vs a baseline measured in the same run).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace occ4d::bench {

struct RunResult {
  std::string name;
  double real_time_ms = 0.0;  ///< per iteration
  double cpu_time_ms = 0.0;
  std::map<std::string, double> counters;
};

/// Gets every finished run of the suite; prints ratios or target checks (to stdout).
using Summary = std::function<void(const std::vector<RunResult>& runs, bool json)>;

/// A suite: its name, a one-line description for --help, and an optional summary.
/// `setup` runs before benchmarks (e.g. to start a server process) and returns false on failure.
struct Suite {
  std::string name;
  std::string description;
  Summary summary;
  std::function<bool()> setup;
  std::function<void()> teardown;
};

std::map<std::string, Suite>& suites();

struct SuiteRegistrar {
  explicit SuiteRegistrar(Suite s) { suites()[s.name] = std::move(s); }
};

/// The q-quantile of `v` (the element at floor(q * n) once sorted); -1 when empty.
inline double percentile(std::vector<double> v, double q) {
  if (v.empty()) return -1.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(double(v.size()) * q))];
}

/// Finds a run by exact name ("" if absent).
const RunResult* findRun(const std::vector<RunResult>& runs, const std::string& name);

}  // namespace occ4d::bench
