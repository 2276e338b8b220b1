#pragma once
// occ4d-bench suites: each suite_<name>.cpp registers Google Benchmark cases named
// "<name>/<case>" and may add a summary that turns the collected runs into ratios
// (fast path vs a baseline measured in the same run).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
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

/// One named figure of a suite for `occ4d-bench all` (key without the suite's prefix). Flags
/// (targets met) are printed as JSON true/false.
struct Figure {
  std::string key;
  double value = 0.0;
  bool flag = false;  ///< value is 0 or 1, printed as false/true
};
using Figures = std::vector<Figure>;
using FigureFn = std::function<Figures(const std::vector<RunResult>& runs)>;

/// A suite: its name, a one-line description for --help, and an optional summary.
/// `setup` runs before benchmarks (e.g. to start a server process) and returns false on failure.
struct Suite {
  std::string name;
  std::string description;
  Summary summary;
  std::function<bool()> setup;
  std::function<void()> teardown;
  /// The suite's figures for `all` (its keys under "<name>."); null: the suite is not in `all`.
  FigureFn figures;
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

/// {"summary": {key: value, ...}} on one line (a single suite's --json summary).
inline void printFiguresJson(const Figures& f) {
  std::printf("{\"summary\": {");
  for (size_t i = 0; i < f.size(); ++i) {
    std::printf("%s\"%s\": ", i ? ", " : "", f[i].key.c_str());
    if (f[i].flag)
      std::printf("%s", f[i].value != 0.0 ? "true" : "false");
    else
      std::printf("%.6g", f[i].value);
  }
  std::printf("}}\n");
}

/// A counter of a run, or `fallback` when the run or the counter is absent.
inline double counterOf(const std::vector<RunResult>& runs, const std::string& name, const std::string& key,
                        double fallback = -1.0) {
  const RunResult* r = findRun(runs, name);
  if (!r) return fallback;
  auto it = r->counters.find(key);
  return it == r->counters.end() ? fallback : it->second;
}

/// Least-squares line y = a + b x and its coefficient of determination R^2.
struct LineFit {
  double intercept = 0.0, slope = 0.0, r2 = 0.0;
};
inline LineFit fitLine(const std::vector<double>& x, const std::vector<double>& y) {
  LineFit f;
  const size_t n = std::min(x.size(), y.size());
  if (n < 2) return f;
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) mx += x[i], my += y[i];
  mx /= double(n);
  my /= double(n);
  double sxx = 0, sxy = 0, syy = 0;
  for (size_t i = 0; i < n; ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
    syy += (y[i] - my) * (y[i] - my);
  }
  if (sxx <= 0) return f;
  f.slope = sxy / sxx;
  f.intercept = my - f.slope * mx;
  double sse = 0;
  for (size_t i = 0; i < n; ++i) {
    const double e = y[i] - (f.intercept + f.slope * x[i]);
    sse += e * e;
  }
  f.r2 = syy > 0 ? 1.0 - sse / syy : 1.0;
  return f;
}

}  // namespace occ4d::bench
