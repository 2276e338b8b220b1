// occ4d-soak: N client PROCESSES mixing occupancy, box, flow, plan and check requests against one
// occ4d-server while frames arrive at 2 Hz, for a set time. Reports lost (no reply in time),
// crossed (a reply that answers another request), late (slower than --late-ms), not ready (a
// plan or check before the server's first frame, e.g. after a restart) and failed replies, latency
// percentiles, and the server's RSS over time. Optional faults: clients SIGKILLed mid-request and restarted,
// the server SIGKILLed and restarted while clients wait.
//
// Each client is this program again with --worker (one process per client, as a user runs
// them); it prints a cumulative progress line every second that the parent sums up.

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

namespace {

std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop = true; }

// ---- latency histogram: log buckets from 0.05 ms, x1.25 each --------------------------------

constexpr int kBuckets = 80;
double bucketUpperMs(int b) { return 0.05 * std::pow(1.25, b + 1); }
int bucketOf(double ms) {
  int b = 0;
  while (b < kBuckets - 1 && ms > bucketUpperMs(b)) ++b;
  return b;
}

struct Counts {
  uint64_t ok = 0, lost = 0, crossed = 0, late = 0, failed = 0, no_server = 0, not_ready = 0;
  std::array<uint64_t, kBuckets> hist{};
  void add(const Counts& o) {
    ok += o.ok;
    lost += o.lost;
    crossed += o.crossed;
    late += o.late;
    failed += o.failed;
    no_server += o.no_server;
    not_ready += o.not_ready;
    for (int i = 0; i < kBuckets; ++i) hist[size_t(i)] += o.hist[size_t(i)];
  }
  uint64_t requests() const { return ok + lost + crossed + failed + no_server + not_ready; }
  double percentile(double q) const {
    uint64_t n = 0;
    for (auto h : hist) n += h;
    if (n == 0) return 0.0;
    const uint64_t want = uint64_t(std::ceil(q * double(n)));
    uint64_t seen = 0;
    for (int i = 0; i < kBuckets; ++i) {
      seen += hist[size_t(i)];
      if (seen >= want) return bucketUpperMs(i);
    }
    return bucketUpperMs(kBuckets - 1);
  }
  std::string line() const {
    std::ostringstream s;
    s << "P " << ok << " " << lost << " " << crossed << " " << late << " " << failed << " " << no_server
      << " " << not_ready;
    for (auto h : hist) s << " " << h;
    return s.str();
  }
  static bool parse(const std::string& line, Counts* out) {
    std::istringstream s(line);
    std::string tag;
    s >> tag;
    if (tag != "P") return false;
    Counts c;
    s >> c.ok >> c.lost >> c.crossed >> c.late >> c.failed >> c.no_server >> c.not_ready;
    for (auto& h : c.hist) s >> h;
    if (!s) return false;
    *out = c;
    return true;
  }
};

// ---- worker: one client process ----------------------------------------------------------------

int runWorker(int index, int domain, double rate, double late_ms, int timeout_ms) {
  signal(SIGTERM, onSignal);
  signal(SIGINT, onSignal);
  occ4d::client::Options o;
  o.domain_id = domain;
  o.timeout = std::chrono::milliseconds(timeout_ms);
  o.connect_timeout = 120s;
  std::unique_ptr<occ4d::client::Client> client;
  while (!client && !g_stop) {
    try {
      client = std::make_unique<occ4d::client::Client>(o);
    } catch (const occ4d::client::Error& e) {
      std::fprintf(stderr, "occ4d-soak worker %d: %s; retrying\n", index, e.what());
    }
  }
  if (!client) return 0;
  std::mt19937 rng(uint32_t(index * 7919 + ::getpid()));
  Counts c;
  auto last_report = Clock::now();
  const auto period = rate > 0 ? std::chrono::duration<double>(1.0 / rate) : std::chrono::duration<double>(0);
  auto next = Clock::now();
  for (uint64_t i = 0; !g_stop; ++i) {
    if (rate > 0) {
      next += std::chrono::duration_cast<Clock::duration>(period);
      std::this_thread::sleep_until(next);
    }
    const auto t0 = Clock::now();
    bool right = true;
    try {
      const int kind = int(rng() % 20);
      if (kind < 9) {
        // n points in the ego frame, the last far outside every grid: the answer must have n
        // entries, the last unknown. (In the ego frame: the demo ego drives on, and a fixed world
        // point "far away" comes inside the map after kilometres, which read as crossed.)
        const size_t n = 1 + rng() % 37;
        std::vector<Eigen::Vector3d> pts;
        for (size_t k = 0; k + 1 < n; ++k)
          pts.emplace_back(double(rng() % 60) - 20.0, double(rng() % 20) - 10.0, -1.0);
        pts.emplace_back(5000.0 + double(i % 1000), 0.0, 0.0);
        occ4d::client::QueryTime now_in_ego;
        now_in_ego.points_in_ego = true;
        const auto a = client->occupancy(pts, now_in_ego);
        right = a.size() == n && a.back().state == occ4d::client::State::kUnknown;
      } else if (kind < 13) {
        // An absolute time unique to this request: the reply must echo it.
        const double t = 1.0e6 + double(index) * 1.0e3 + double(i % 1000) * 0.25;
        const auto b =
            client->box(Eigen::Vector3d(-5, -5, -2), Eigen::Vector3d(5, 5, 2), {t, false, false}, 1000);
        right = b.t_abs == t;
      } else if (kind < 17) {
        const size_t n = 1 + rng() % 23;
        std::vector<Eigen::Vector3d> pts(n, Eigen::Vector3d(20.0, 0.0, -1.0));
        const auto f = client->flow(pts, {}, 0.5);
        right = f.size() == n;
      } else if (kind < 19) {
        // m trajectories: m evaluations back.
        const size_t m = 1 + rng() % 4;
        std::vector<std::vector<occ4d::client::PlanWaypoint>> trs(m);
        for (size_t k = 0; k < m; ++k)
          for (int j = 1; j <= 4; ++j)
            trs[k].push_back({0.5 * j, 2.5 * j, double(k) - 1.5, 0.0, 5.0, false, 0.0});
        const auto r = client->check(trs, {});
        right = r.results.size() == m;
      } else {
        occ4d::client::PlanRequest pr;
        pr.command = occ4d::client::PlanCommand::kForward;
        client->plan(pr);
      }
      const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      if (!right) {
        ++c.crossed;
      } else {
        ++c.ok;
        ++c.hist[size_t(bucketOf(ms))];
        if (ms > late_ms) ++c.late;
      }
    } catch (const occ4d::client::Error& e) {
      using K = occ4d::client::Error::Kind;
      // "Not ready" (no frame fused yet, e.g. right after a server restart) is refused, not lost.
      if (e.kind() == K::kTimeout)
        ++c.lost;
      else if (e.kind() == K::kNoServer)
        ++c.no_server;
      else if (e.kind() == K::kNotReady)
        ++c.not_ready;
      else
        ++c.failed;
    }
    if (Clock::now() - last_report >= 1s) {
      last_report = Clock::now();
      std::printf("%s\n", c.line().c_str());
      std::fflush(stdout);
    }
  }
  std::printf("%s\n", c.line().c_str());
  std::fflush(stdout);
  return 0;
}

// ---- parent --------------------------------------------------------------------------------------

struct Child {
  pid_t pid = -1;
  int out = -1;
  std::string buffer;
  Counts latest;  // cumulative counts of this incarnation
};

pid_t spawn(const std::vector<std::string>& argv, int* out_fd, const std::string& log_path = "") {
  int fds[2] = {-1, -1};
  if (out_fd && pipe(fds) != 0) return -1;
  const pid_t pid = fork();
  if (pid == 0) {
    if (out_fd) {
      dup2(fds[1], STDOUT_FILENO);
      close(fds[0]);
      close(fds[1]);
    } else if (!log_path.empty()) {
      const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (fd >= 0) {
        dup2(fd, STDOUT_FILENO);
        dup2(fd, STDERR_FILENO);
        close(fd);
      }
    }
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  if (out_fd) {
    close(fds[1]);
    fcntl(fds[0], F_SETFL, O_NONBLOCK);
    *out_fd = fds[0];
  }
  return pid;
}

long rssKb(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

std::string selfExe() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof(buf) - 1);
  return n > 0 ? std::string(buf, size_t(n)) : std::string("occ4d-soak");
}

void readChild(Child& c) {
  char buf[8192];
  for (;;) {
    const ssize_t n = read(c.out, buf, sizeof buf);
    if (n <= 0) break;
    c.buffer.append(buf, size_t(n));
  }
  size_t nl;
  while ((nl = c.buffer.find('\n')) != std::string::npos) {
    Counts parsed;
    if (Counts::parse(c.buffer.substr(0, nl), &parsed)) c.latest = parsed;
    c.buffer.erase(0, nl + 1);
  }
}

struct SoakOptions {
  int clients = 8, domain = 150, worker = -1, timeout_ms = 5000;
  double duration = 60, rate = 20, frame_hz = 2, late_ms = 1000, kill_every = 0, restart_every = 0,
         warmup = 60;
  std::string server_exe, report_path, server_log = "occ4d-soak-server.log";
  int attach_pid = 0;
  std::vector<std::string> server_sets;
};

void addOptions(CLI::App& app, SoakOptions& o) {
  app.add_option("-n,--clients", o.clients, "client processes")->check(CLI::Range(1, 512));
  app.add_option("-t,--duration", o.duration, "seconds to run")->check(CLI::PositiveNumber);
  app.add_option("-d,--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 200));
  app.add_option("-r,--rate", o.rate, "requests per second per client (0 = back to back)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--frame-hz", o.frame_hz, "forecast frames per second (the demo scene)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--server", o.server_exe,
                 "start this occ4d-server (then its RSS is sampled and it can be restarted)");
  app.add_option("--server-set", o.server_sets, "--set key=value passed to the started server (repeatable)");
  app.add_option("--server-log", o.server_log, "where the started server's output goes");
  app.add_option("--attach-pid", o.attach_pid, "sample the RSS of this already running server instead");
  app.add_option("--late-ms", o.late_ms, "replies slower than this count as late")
      ->check(CLI::PositiveNumber);
  app.add_option("--timeout-ms", o.timeout_ms, "per-call timeout of the clients (a reply after it is lost)")
      ->check(CLI::Range(100, 600000));
  app.add_option("--kill-client-every", o.kill_every,
                 "SIGKILL a random client (mid-request) this often, then restart it (s; 0 = never)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--restart-server-every", o.restart_every,
                 "SIGKILL the started server this often and restart it (s; 0 = never)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--warmup", o.warmup, "RSS growth is measured from this many seconds on")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--report", o.report_path, "write the figures as JSON here");
  app.add_option("--worker", o.worker, "(internal) run as client process number N")->group("");
}

pid_t startServer(const SoakOptions& o) {
  std::vector<std::string> a = {o.server_exe, "--domain", std::to_string(o.domain), "--log-level", "warn"};
  for (const auto& s : o.server_sets) {
    a.push_back("--set");
    a.push_back(s);
  }
  return spawn(a, nullptr, o.server_log);
}

// SIGTERM, then SIGKILL after 20 s.
void stopServer(pid_t server_pid) {
  kill(server_pid, SIGTERM);
  for (auto deadline = Clock::now() + 20s; Clock::now() < deadline;) {
    if (waitpid(server_pid, nullptr, WNOHANG) == server_pid) break;
    std::this_thread::sleep_for(20ms);
  }
  kill(server_pid, SIGKILL);
}

// The client processes: this program again with --worker.
class Clients {
 public:
  explicit Clients(const SoakOptions& o) : o_(o), exe_(selfExe()), children_(static_cast<size_t>(o.clients)) {
    for (int i = 0; i < o.clients; ++i) children_[size_t(i)].pid = spawn(args(i), &children_[size_t(i)].out);
  }
  // SIGKILLs a client mid-request, keeps its counts so far and starts it again.
  void killAndRestart(Child& c) {
    kill(c.pid, SIGKILL);
    waitpid(c.pid, nullptr, 0);
    readChild(c);
    retired_.add(c.latest);
    close(c.out);
    const int idx = int(&c - children_.data());
    c = Child{};
    c.pid = spawn(args(idx), &c.out);
  }
  Child& pick(std::mt19937& rng) { return children_[rng() % children_.size()]; }
  void readAll() {
    for (auto& c : children_) readChild(c);
  }
  Counts total() const {
    Counts total = retired_;
    for (const auto& c : children_) total.add(c.latest);
    return total;
  }
  // Stops every client at once; each finishes its call in flight and prints its final counts.
  void stopAll() {
    for (auto& c : children_) kill(c.pid, SIGTERM);
    std::vector<bool> done(children_.size(), false);
    for (auto deadline = Clock::now() + std::chrono::milliseconds(o_.timeout_ms) + 10s;
         Clock::now() < deadline;) {
      size_t left = 0;
      for (size_t i = 0; i < children_.size(); ++i) {
        if (done[i]) continue;
        readChild(children_[i]);
        if (waitpid(children_[i].pid, nullptr, WNOHANG) == children_[i].pid) {
          readChild(children_[i]);
          done[i] = true;
        } else {
          ++left;
        }
      }
      if (left == 0) break;
      std::this_thread::sleep_for(10ms);
    }
    for (size_t i = 0; i < children_.size(); ++i)
      if (!done[i]) {
        kill(children_[i].pid, SIGKILL);
        waitpid(children_[i].pid, nullptr, 0);
      }
  }

 private:
  std::vector<std::string> args(int i) const {
    return {exe_,
            "--worker",
            std::to_string(i),
            "--domain",
            std::to_string(o_.domain),
            "--rate",
            std::to_string(o_.rate),
            "--late-ms",
            std::to_string(o_.late_ms),
            "--timeout-ms",
            std::to_string(o_.timeout_ms)};
  }
  const SoakOptions& o_;
  std::string exe_;
  std::vector<Child> children_;
  Counts retired_;  // counts of killed incarnations
};

struct SoakResult {
  Counts total;
  std::vector<std::pair<double, long>> rss;  // (s, kB) of the server
  uint64_t frames = 0, kills = 0, restarts = 0;
  double seconds = 0;
  double rss_warm = 0, rss_end = 0, growth = 0;
};

void printProgress(double now, const SoakOptions& o, const Counts& total,
                   const std::vector<std::pair<double, long>>& rss) {
  std::fprintf(stderr,
               "occ4d-soak: [%6.0f/%.0f s] %llu requests: %llu ok, %llu lost, %llu crossed, %llu late, "
               "%llu not ready, %llu failed, "
               "%llu no-server; p50 %.2f ms p99 %.2f ms; server RSS %.1f MB\n",
               now, o.duration, (unsigned long long)total.requests(), (unsigned long long)total.ok,
               (unsigned long long)total.lost, (unsigned long long)total.crossed,
               (unsigned long long)total.late, (unsigned long long)total.not_ready,
               (unsigned long long)total.failed, (unsigned long long)total.no_server, total.percentile(0.5),
               total.percentile(0.99), rss.empty() ? 0.0 : double(rss.back().second) / 1024.0);
}

// RSS growth after warm-up: mean of the first 60 s after warm-up against the last 60 s.
void measureGrowth(SoakResult& r, double warmup) {
  auto meanRss = [&](double from, double to) {
    double sum = 0;
    int n = 0;
    for (const auto& [t, kb] : r.rss)
      if (t >= from && t < to) sum += double(kb), ++n;
    return n ? sum / n : 0.0;
  };
  r.rss_warm = meanRss(warmup, warmup + 60);
  r.rss_end = meanRss(r.seconds - 60, r.seconds + 1);
  r.growth = r.rss_warm > 0 && r.restarts == 0 ? 100.0 * (r.rss_end - r.rss_warm) / r.rss_warm : 0.0;
}

// Frames, RSS samples, client kills and server restarts until the duration is over (or a signal).
SoakResult runSoak(const SoakOptions& o, pid_t& server_pid, occ4d::client::FramePublisher& publisher) {
  const occ4d::scene::BoxScene scene = occ4d::scene::BoxScene::demo();
  const occ4d::GridSpec grid = occ4d::GridSpec::coarse();
  Clients clients(o);
  const auto start = Clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  SoakResult r;
  double next_frame = 0, next_rss = 0, next_progress = 5, next_kill = o.kill_every,
         next_restart = o.restart_every;
  std::mt19937 rng(12345);
  std::fprintf(
      stderr,
      "occ4d-soak: %d client processes for %.0f s on domain %d (%.0f req/s each), frames at %.1f Hz\n",
      o.clients, o.duration, o.domain, o.rate, o.frame_hz);
  while (!g_stop && elapsed() < o.duration) {
    const double now = elapsed();
    if (o.frame_hz > 0 && now >= next_frame) {
      next_frame += 1.0 / o.frame_hz;
      publisher.publish(scene.forecast(1.0 + now, 4, 0.5, grid, "soak", ++r.frames));
    }
    if (server_pid > 0 && now >= next_rss) {
      next_rss += 1.0;
      const long kb = rssKb(server_pid);
      if (kb > 0) r.rss.emplace_back(now, kb);
    }
    if (o.kill_every > 0 && now >= next_kill) {
      next_kill += o.kill_every;
      clients.killAndRestart(clients.pick(rng));
      ++r.kills;
    }
    if (o.restart_every > 0 && now >= next_restart) {
      next_restart += o.restart_every;
      kill(server_pid, SIGKILL);
      waitpid(server_pid, nullptr, 0);
      std::fprintf(stderr, "occ4d-soak: [%6.0f s] SIGKILLed the server; restarting it\n", now);
      server_pid = startServer(o);
      ++r.restarts;
    }
    clients.readAll();
    if (now >= next_progress) {
      next_progress += 5;
      printProgress(now, o, clients.total(), r.rss);
    }
    std::this_thread::sleep_for(20ms);
  }
  clients.stopAll();
  r.total = clients.total();
  r.seconds = elapsed();
  measureGrowth(r, o.warmup);
  return r;
}

void printSummary(const SoakOptions& o, const SoakResult& r) {
  const Counts& total = r.total;
  std::printf("occ4d-soak: %d clients, %.0f s, %llu frames, %llu client kills, %llu server restarts\n",
              o.clients, r.seconds, (unsigned long long)r.frames, (unsigned long long)r.kills,
              (unsigned long long)r.restarts);
  std::printf(
      "requests %llu: ok %llu, lost %llu, crossed %llu, late %llu (> %.0f ms), not ready %llu, failed %llu, "
      "no "
      "server %llu\n",
      (unsigned long long)total.requests(), (unsigned long long)total.ok, (unsigned long long)total.lost,
      (unsigned long long)total.crossed, (unsigned long long)total.late, o.late_ms,
      (unsigned long long)total.not_ready, (unsigned long long)total.failed,
      (unsigned long long)total.no_server);
  std::printf("latency p50 %.2f ms, p90 %.2f ms, p99 %.2f ms, p99.9 %.2f ms\n", total.percentile(0.5),
              total.percentile(0.9), total.percentile(0.99), total.percentile(0.999));
  if (!r.rss.empty())
    std::printf("server RSS: start %.1f MB, after warm-up (%.0f s) %.1f MB, end %.1f MB, growth %.2f %%%s\n",
                double(r.rss.front().second) / 1024.0, o.warmup, r.rss_warm / 1024.0, r.rss_end / 1024.0,
                r.growth, r.restarts ? " (restarted: growth not measured)" : "");
}

void writeReport(const std::string& path, const SoakOptions& o, const SoakResult& r) {
  const Counts& total = r.total;
  std::ofstream out(path);
  out << "{\"clients\": " << o.clients << ", \"seconds\": " << r.seconds << ", \"frames\": " << r.frames
      << ", \"client_kills\": " << r.kills << ", \"server_restarts\": " << r.restarts
      << ", \"requests\": " << total.requests() << ", \"ok\": " << total.ok << ", \"lost\": " << total.lost
      << ", \"crossed\": " << total.crossed << ", \"late\": " << total.late
      << ", \"not_ready\": " << total.not_ready << ", \"failed\": " << total.failed
      << ", \"no_server\": " << total.no_server << ", \"p50_ms\": " << total.percentile(0.5)
      << ", \"p99_ms\": " << total.percentile(0.99) << ", \"rss_growth_percent\": " << r.growth
      << ", \"rss_kb\": [";
  for (size_t i = 0; i < r.rss.size(); ++i)
    out << (i ? ", " : "") << "[" << r.rss[i].first << ", " << r.rss[i].second << "]";
  out << "]}\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "occ4d-soak: N client processes mix occupancy, box, flow, check and plan requests against "
      "occ4d-server while frames arrive, for a set time; reports lost, crossed and late replies, latency "
      "percentiles and the server's RSS over time."};
  SoakOptions o;
  addOptions(app, o);
  CLI11_PARSE(app, argc, argv);

  if (o.worker >= 0) return runWorker(o.worker, o.domain, o.rate, o.late_ms, o.timeout_ms);
  if (o.restart_every > 0 && o.server_exe.empty()) {
    std::cerr << "occ4d-soak: --restart-server-every needs --server (the soak must start the server to "
                 "restart it)\n";
    return 2;
  }
  signal(SIGINT, onSignal);
  signal(SIGTERM, onSignal);
  signal(SIGPIPE, SIG_IGN);

  pid_t server_pid = o.attach_pid;
  if (!o.server_exe.empty()) server_pid = startServer(o);
  occ4d::client::Options po;
  po.domain_id = o.domain;
  po.timeout = 5000ms;
  occ4d::client::FramePublisher publisher(po);
  if (!publisher.waitForServer(60s)) {
    std::cerr << "occ4d-soak: no occ4d-server on domain " << o.domain << " within 60 s\n";
    if (!o.server_exe.empty()) kill(server_pid, SIGKILL);
    return 1;
  }
  const SoakResult r = runSoak(o, server_pid, publisher);
  printSummary(o, r);
  if (!o.report_path.empty()) writeReport(o.report_path, o, r);
  if (!o.server_exe.empty()) stopServer(server_pid);
  const bool faults = r.kills > 0 || r.restarts > 0;
  return r.total.crossed > 0 || (!faults && r.total.lost > 0) ? 1 : 0;
}
