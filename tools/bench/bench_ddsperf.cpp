#include "bench_ddsperf.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <vector>

#include "occ4d/transport/participant.hpp"

extern char** environ;

namespace occ4d::bench {

namespace {

/// $OCC4D_DDSPERF, else the first executable `ddsperf` on PATH; empty if none.
std::string findDdsperf() {
  if (const char* e = std::getenv("OCC4D_DDSPERF"); e && *e) return access(e, X_OK) == 0 ? e : "";
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "/usr/bin:/bin");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const std::string exe = (dir.empty() ? "." : dir) + "/ddsperf";
    if (access(exe.c_str(), X_OK) == 0) return exe;
  }
  return "";
}

/// The environment with CYCLONEDDS_URI set to occ4d's built-in config for `role`.
std::vector<std::string> environmentFor(transport::ParticipantRole role) {
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e)
    if (std::strncmp(*e, "CYCLONEDDS_URI=", 15) != 0) env.emplace_back(*e);
  env.push_back("CYCLONEDDS_URI=" + transport::builtinConfigXml(role));
  return env;
}

std::vector<char*> pointers(std::vector<std::string>& strings) {
  std::vector<char*> p;
  for (auto& s : strings) p.push_back(s.data());
  p.push_back(nullptr);
  return p;
}

/// Starts `args` with `env`, its stdout into `out_fd` (or /dev/null when -1), stderr to /dev/null.
pid_t spawn(std::vector<std::string> args, std::vector<std::string> env, int out_fd) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (out_fd >= 0)
    posix_spawn_file_actions_adddup2(&actions, out_fd, 1);
  else
    posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = -1;
  const std::vector<char*> argv = pointers(args), envp = pointers(env);
  if (posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), envp.data()) != 0) pid = -1;
  posix_spawn_file_actions_destroy(&actions);
  return pid;
}

/// The microseconds after `label` ("50% 8.863us") in a ddsperf latency line, or -1.
double figureAfter(const std::string& line, const char* label) {
  const size_t at = line.find(label);
  return at == std::string::npos ? -1.0 : std::atof(line.c_str() + at + std::strlen(label));
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? -1.0 : v[v.size() / 2];
}

}  // namespace

bool Ddsperf::start(int domain) {
  domain_ = domain;
  exe_ = findDdsperf();
  if (exe_.empty()) {
    why_ =
        "ddsperf not found (install Debian's cyclonedds-tools: tools/setup-debian.sh, or set OCC4D_DDSPERF "
        "to "
        "it); the query suite reports no ddsperf figures";
    return false;
  }
  // -D bounds its life should the bench die without stopping it.
  pong_ = spawn({exe_, "-i", std::to_string(domain), "-D", "7200", "pong"},
                environmentFor(transport::ParticipantRole::kServer), -1);
  if (pong_ <= 0) {
    why_ = "cannot start " + exe_ + " pong";
    return false;
  }
  if (!ping(3.0)) {  // the pong answers (and the first ping's discovery is out of the way)
    why_ = exe_ + " ping printed no round trips against its pong on domain " + std::to_string(domain) +
           (why_.empty() ? "" : ": " + why_);
    stop();
    return false;
  }
  return true;
}

std::optional<DdsperfRtt> Ddsperf::ping(double seconds) {
  if (pong_ <= 0) return std::nullopt;
  int fds[2];
  if (pipe(fds) != 0) return std::nullopt;
  char duration[32];
  std::snprintf(duration, sizeof duration, "%.1f", std::max(3.0, seconds));
  const pid_t pid =
      spawn({exe_, "-i", std::to_string(domain_), "-Qminmatch:1", "-Qinitwait:20", "-D", duration, "ping"},
            environmentFor(transport::ParticipantRole::kClient), fds[1]);
  close(fds[1]);
  std::string out;
  char buf[4096];
  for (ssize_t n; pid > 0 && (n = read(fds[0], buf, sizeof buf)) > 0;) out.append(buf, size_t(n));
  close(fds[0]);
  if (pid <= 0) return std::nullopt;
  waitpid(pid, nullptr, 0);
  // Per-second lines: "[pid] 2.000  host:pid size 12 mean ..us min ..us 50% ..us 90% ..us 99% ..us max ..us
  // cnt N".
  std::vector<double> half_p50, half_p99;
  DdsperfRtt r;
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    const double p50 = figureAfter(line, " 50% "), p99 = figureAfter(line, " 99% ");
    if (p50 <= 0 || p99 <= 0 || line.find(" cnt ") == std::string::npos) continue;
    half_p50.push_back(p50);
    half_p99.push_back(p99);
    r.pings += std::atol(line.c_str() + line.find(" cnt ") + 5);
  }
  if (half_p50.empty()) {
    why_ = "no latency lines in its output";
    return std::nullopt;
  }
  r.half_rtt_p50_us = median(half_p50);
  r.rtt_p50_us = 2.0 * r.half_rtt_p50_us;
  r.rtt_p99_us = 2.0 * median(half_p99);
  return r;
}

void Ddsperf::stop() {
  if (pong_ > 0) {
    kill(pong_, SIGTERM);
    waitpid(pong_, nullptr, 0);
    pong_ = -1;
  }
}

}  // namespace occ4d::bench
