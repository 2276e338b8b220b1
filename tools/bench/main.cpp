// occ4d-bench: speed and memory benchmarks (Google Benchmark). Usage:
//   occ4d-bench <suite> [--json] [--benchmark_* flags]
//   occ4d-bench all [--json]     the suites with figures (fusion, plan, query) in one run; --json
//                                prints only their figures as one JSON object on stdout
// Figures are reported beside a baseline measured in the same process, as ratios, because
// these machines are noisy.

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <memory>

#include "bench_raw_dds.hpp"
#include "bench_registry.hpp"

namespace occ4d::bench {

std::map<std::string, Suite>& suites() {
  static std::map<std::string, Suite> s;
  return s;
}

const RunResult* findRun(const std::vector<RunResult>& runs, const std::string& name) {
  // Google Benchmark appends "/min_time:..", "/iterations:.." etc. to names; match the stem.
  for (const auto& r : runs)
    if (r.name == name || r.name.rfind(name + "/", 0) == 0) return &r;
  return nullptr;
}

namespace {

// Forwards to the normal display reporter and keeps the runs for the suite's summary.
class CollectingReporter : public benchmark::BenchmarkReporter {
 public:
  explicit CollectingReporter(benchmark::BenchmarkReporter* display) : display_(display) {}
  bool ReportContext(const Context& context) override { return display_->ReportContext(context); }
  void ReportRuns(const std::vector<Run>& runs) override {
    display_->ReportRuns(runs);
    for (const Run& run : runs) {
      if (run.error_occurred || run.run_type != Run::RT_Iteration) continue;
      RunResult r;
      r.name = run.benchmark_name();
      const double iters = double(run.iterations);
      r.real_time_ms = run.real_accumulated_time / iters * 1e3;
      r.cpu_time_ms = run.cpu_accumulated_time / iters * 1e3;
      // Counters reach reporters already finished (rates divided by time, averages taken).
      for (const auto& [k, c] : run.counters) r.counters[k] = c.value;
      collected.push_back(std::move(r));
    }
  }
  void Finalize() override { display_->Finalize(); }
  std::vector<RunResult> collected;

 private:
  benchmark::BenchmarkReporter* display_;
};

void usage() {
  std::cout << "usage: occ4d-bench <suite> [--json] [--benchmark_repetitions=N ...]\n\nsuites:\n";
  for (const auto& [name, s] : suites()) std::cout << "  " << name << "  " << s.description << "\n";
  std::cout << "  all  every suite with figures (";
  const char* sep = "";
  for (const auto& [name, s] : suites())
    if (s.figures) std::cout << sep << name, sep = ", ";
  std::cout << ") in one run, then their figures\n";
  std::cout << "\n--json prints Google Benchmark's JSON, then the summary as JSON; with `all`, only the\n"
               "figures as one JSON object (the benchmarks' own output goes to stderr).\n";
}

void printNumber(double v) {
  if (!std::isfinite(v))
    std::cout << "null";
  else
    std::cout << v;
}

/// `occ4d-bench all`: the suites with figures, one Google Benchmark run, their figures at the end.
int runAll(int argc, char** argv) {
  bool json = false;
  std::string filter = "--benchmark_filter=^(";
  std::vector<Suite*> members;
  for (auto& [name, s] : suites())
    if (s.figures) {
      filter += (members.empty() ? "" : "|") + name;
      members.push_back(&s);
    }
  filter += ")/";
  std::vector<std::string> args_storage = {argv[0], filter};
  for (int i = 2; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json"))
      json = true;
    else
      args_storage.push_back(argv[i]);  // a later --benchmark_filter narrows the run
  }
  std::vector<char*> args;
  for (auto& s : args_storage) args.push_back(s.data());
  int bargc = int(args.size());
  benchmark::Initialize(&bargc, args.data());
  if (benchmark::ReportUnrecognizedArguments(bargc, args.data())) return 2;
  std::vector<Suite*> started;
  bool ok = true;
  for (Suite* s : members) {
    if (s->setup && !s->setup()) {
      std::cerr << "occ4d-bench: setup of suite '" << s->name << "' failed\n";
      ok = false;
      break;
    }
    started.push_back(s);
  }
  std::vector<RunResult> collected;
  if (ok) {
    benchmark::ConsoleReporter display;
    if (json) {
      display.SetOutputStream(&std::cerr);
      display.SetErrorStream(&std::cerr);
    }
    CollectingReporter reporter(&display);
    if (json) {
      reporter.SetOutputStream(&std::cerr);
      reporter.SetErrorStream(&std::cerr);
    }
    benchmark::RunSpecifiedBenchmarks(&reporter);
    collected = std::move(reporter.collected);
  }
  for (Suite* s : started)
    if (s->teardown) s->teardown();
  benchmark::Shutdown();
  if (!ok) return 1;
  std::cout.precision(6);
  if (json) std::cout << "{\n";
  for (size_t m = 0; m < members.size(); ++m) {
    const Figures figures = members[m]->figures(collected);
    if (json) std::cout << "  \"" << members[m]->name << "\": {";
    for (size_t i = 0; i < figures.size(); ++i) {
      const Figure& f = figures[i];
      if (json) {
        std::cout << (i ? ", " : "") << "\"" << f.key << "\": ";
        if (f.flag)
          std::cout << (f.value != 0.0 ? "true" : "false");
        else
          printNumber(f.value);
      } else {
        std::cout << members[m]->name << "." << f.key << " = ";
        if (f.flag)
          std::cout << (f.value != 0.0 ? "met" : "NOT met");
        else
          std::cout << f.value;
        std::cout << "\n";
      }
    }
    if (json) std::cout << "}" << (m + 1 < members.size() ? "," : "") << "\n";
  }
  if (json) std::cout << "}\n";
  return 0;
}

}  // namespace
}  // namespace occ4d::bench

int main(int argc, char** argv) {
  using namespace occ4d::bench;
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    usage();
    return argc < 2 ? 2 : 0;
  }
  const std::string suite_name = argv[1];
  if (suite_name == "__pong") return argc > 2 ? runPong(std::atoi(argv[2])) : 2;  // bench_raw_dds.hpp
  if (suite_name == "all") return runAll(argc, argv);
  auto it = suites().find(suite_name);
  if (it == suites().end()) {
    std::cerr << "occ4d-bench: no suite '" << suite_name << "'\n";
    usage();
    return 2;
  }
  bool json = false;
  std::vector<std::string> args_storage = {argv[0], "--benchmark_filter=^" + suite_name + "/"};
  for (int i = 2; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) {
      json = true;
      args_storage.push_back("--benchmark_format=json");
    } else {
      args_storage.push_back(argv[i]);
    }
  }
  std::vector<char*> args;
  for (auto& s : args_storage) args.push_back(s.data());
  int bargc = int(args.size());
  benchmark::Initialize(&bargc, args.data());
  if (benchmark::ReportUnrecognizedArguments(bargc, args.data())) return 2;

  Suite& suite = it->second;
  if (suite.setup && !suite.setup()) {
    std::cerr << "occ4d-bench: setup of suite '" << suite_name << "' failed\n";
    return 1;
  }
  std::unique_ptr<benchmark::BenchmarkReporter> display;
  if (json)
    display = std::make_unique<benchmark::JSONReporter>();
  else
    display = std::make_unique<benchmark::ConsoleReporter>();
  CollectingReporter reporter(display.get());
  benchmark::RunSpecifiedBenchmarks(&reporter);
  if (suite.teardown) suite.teardown();
  if (suite.summary) suite.summary(reporter.collected, json);
  benchmark::Shutdown();
  return 0;
}
