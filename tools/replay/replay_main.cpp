// occ4d-replay: publishes a sequence set (the simulator's directory format, docs/SIMULATOR.md) to
// occ4d-server over DDS, as observations for the server's own forecaster or as oracle forecasts,
// at recorded time (scaled by --rate) or as fast as the server fuses them, and says whether the
// server kept up: every frame fused, none rejected, each one queryable before the next was due.

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/replay/probes.hpp"
#include "occ4d/replay/schedule.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using Clock = std::chrono::steady_clock;

namespace {

struct Settings {
  std::string dir;
  int domain = 0;
  std::string mode = "observed";
  double rate = 1.0;
  bool as_fast_as_fused = false;
  std::string source = "occ4d-replay";
  int first = 0;
  int count = 0;
  double wait_s = 10.0;
  double fuse_timeout_s = 30.0;
  bool quiet = false;
  bool json = false;
  bool probes = false;
};

double msSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// Sequence directories of DIR: DIR itself when it holds a manifest.json, else its sequences.
StatusOr<std::vector<std::string>> sequenceDirs(const std::string& dir) {
  if (fs::exists(fs::path(dir) / "manifest.json")) return std::vector<std::string>{dir};
  const StatusOr<std::vector<std::string>> names = sim::listSequences(dir);
  if (!names.ok()) return names.status();
  std::vector<std::string> out;
  for (const std::string& name : *names) out.push_back((fs::path(dir) / name).string());
  return out;
}

/// What the server has done since `base`: frames fused and rejected, its newest stamp, and what
/// the last fused frame cost it (status fuse_ms_last: the map's fusion; forecast_ms_last: the
/// server's forecaster on an observation).
struct Progress {
  uint64_t fused = 0, rejected = 0;
  double newest_stamp = 0.0;
  double fuse_ms_last = 0.0, forecast_ms_last = 0.0;
};
Progress progressSince(client::Client& c, const client::ServerStatus& base) {
  const client::ServerStatus s = c.status();
  return {s.frames_fused - base.frames_fused, s.frames_rejected - base.frames_rejected, s.newest_stamp,
          s.fuse_ms_last, s.forecast_ms_last};
}

void drawProgress(size_t k, size_t n, const replay::ReplayFrame& f, const Progress& p, bool tty, bool quiet) {
  if (quiet) return;
  // Off a terminal: a line per frame for short runs, every tenth of the run for long ones.
  const size_t every = std::max<size_t>(1, n / 10);
  if (!tty && n > 20 && k % every != 0 && k != n) return;
  std::fprintf(
      stderr,
      "%socc4d-replay %zu/%zu  %s t=%+d  stamp %.3f s  %zu voxels%s  server: %llu fused, %llu rejected%s",
      tty ? "\r" : "", k, n, f.sequence.c_str(), f.t, f.stamp, f.voxels(), f.masked() ? " (masked)" : "",
      static_cast<unsigned long long>(p.fused), static_cast<unsigned long long>(p.rejected),
      tty ? "   " : "\n");
  std::fflush(stderr);
}

// Reads the sequences the settings select into `schedule` (and `loaded`, for --probes); 0, or
// the exit status after saying why not.
int loadSchedule(const Settings& o, replay::Mode mode, replay::Schedule& schedule,
                 std::vector<sim::SequenceData>& loaded) {
  StatusOr<std::vector<std::string>> found = sequenceDirs(o.dir);
  if (!found.ok()) {
    std::cerr << "occ4d-replay: " << o.dir
              << " holds no sequence (a set: sub-directories with a manifest.json; "
              << "or one sequence directory): " << found.status().message << "\n";
    return 2;
  }
  std::vector<std::string> dirs = *std::move(found);
  if (size_t(o.first) >= dirs.size()) {
    std::cerr << "occ4d-replay: --first " << o.first << " but the set has " << dirs.size() << " sequences\n";
    return 2;
  }
  dirs.erase(dirs.begin(), dirs.begin() + o.first);
  if (o.count > 0 && size_t(o.count) < dirs.size()) dirs.resize(size_t(o.count));
  sim::ReadOptions ro;
  ro.load_observed = mode == replay::Mode::kObserved || o.probes;
  ro.require_instances = false;
  for (const std::string& d : dirs) {
    StatusOr<sim::SequenceData> read = sim::readSequence(d, ro);
    if (!read.ok()) {
      std::cerr << "occ4d-replay: cannot read " << d << ": " << read.status().message << "\n";
      return 2;
    }
    sim::SequenceData seq = *std::move(read);
    schedule.add(seq);
    if (o.probes) loaded.push_back(std::move(seq));
  }
  return 0;
}

// --probes: the points whose answers the set knows, as JSON or one line each.
int printProbes(const Settings& o, const std::vector<sim::SequenceData>& loaded) {
  const replay::Probes p = replay::pickProbes(loaded);
  if (o.json) {
    std::cout << replay::probesJson(p).dump(2) << "\n";
  } else {
    // One line per probe, "name x y z  # why", for shell scripts (tools/demo.sh --real).
    auto line = [](const char* name, const Eigen::Vector3d& w, const std::string& why) {
      std::printf("%s %.3f %.3f %.3f  # %s\n", name, w.x(), w.y(), w.z(), why.c_str());
    };
    if (p.parked_car) line("parked_car", p.parked_car->world, p.parked_car->why);
    if (p.moving_car) line("moving_car", p.moving_car->world, p.moving_car->why);
    if (p.moving_car && p.moving_car->world_in_1s)
      line("moving_car_in_1s", *p.moving_car->world_in_1s,
           "the same voxel of it 1 s later in the ground truth");
    if (p.unobserved) line("unobserved", p.unobserved->world, p.unobserved->why);
    for (const std::string& m : p.missing) std::printf("missing  # %s\n", m.c_str());
  }
  return p.complete() ? 0 : 3;
}

// What a replay saw, for its summary.
struct Outcome {
  size_t late = 0;  // frames not fused by the time the next one was due
  size_t rejected = 0;
  double slowest_ms = 0.0;  // publish -> visible in status
  // Per frame, from the server's status once it counted the frame fused: its fusion time, and
  // for observations the forecaster's time before it (-1: not read, the frame was late or refused).
  std::vector<double> fuse_ms, forecast_ms;
  Progress p;
  double wall_s = 0.0;
  double shortest_gap_ms = 0.0;
  bool ok() const { return rejected == 0 && late == 0; }
};

// Publishes the schedule's frames to the server and follows their fusion in its status.
class Replayer {
 public:
  Replayer(const Settings& o, replay::Mode mode, const std::vector<replay::ReplayFrame>& frames,
           client::FramePublisher& pub, client::Client& cli)
      : o_(o),
        mode_(mode),
        frames_(frames),
        pub_(pub),
        cli_(cli),
        base_(cli.status()),
        first_stamp_(frames.front().stamp),
        // Frame k is fused once the map's newest stamp reaches its stamp (the server's forecast
        // of an observation is issued at the observation's stamp). A server that already holds
        // newer frames cannot tell: then count fused frames instead (and say so).
        by_stamp_(!(base_.frames_fused > 0 && base_.newest_stamp >= first_stamp_ - 1e-6)) {}

  // Every frame in turn; 3 when one was neither fused nor rejected in time (said on stderr).
  int run(Outcome& r) {
    if (!by_stamp_ && !o_.quiet)
      std::cerr << "occ4d-replay: the server already holds frames up to t = " << base_.newest_stamp
                << " s, newer than this replay's first (" << first_stamp_
                << " s); counting fused frames instead (restart the server for a clean replay)\n";
    const bool tty = isatty(fileno(stderr)) != 0;
    start_ = Clock::now();
    r.fuse_ms.assign(frames_.size(), -1.0);
    r.forecast_ms.assign(frames_.size(), -1.0);
    for (size_t k = 0; k < frames_.size(); ++k) {
      if (!o_.as_fast_as_fused) std::this_thread::sleep_until(due(k));
      if (!publishAndWait(k, r)) return 3;
      drawProgress(k + 1, frames_.size(), frames_[k], r.p, tty, o_.quiet);
    }
    // The map shows a frame (newest stamp) a moment before the server counts it fused: let the
    // count catch up before it is reported.
    for (const auto until = Clock::now() + std::chrono::seconds(2);
         r.p.fused + r.rejected < frames_.size() && Clock::now() < until;) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      r.p = progressSince(cli_, base_);
    }
    if (tty && !o_.quiet) std::fputc('\n', stderr);
    r.wall_s = msSince(start_) / 1000.0;
    // The shortest time between two frames as published (recorded gaps / rate): what fusion must fit in.
    for (size_t k = 1; k < frames_.size(); ++k) {
      const double gap = (frames_[k].stamp - frames_[k - 1].stamp) / o_.rate * 1000.0;
      r.shortest_gap_ms = k == 1 ? gap : std::min(r.shortest_gap_ms, gap);
    }
    return 0;
  }
  double firstStamp() const { return first_stamp_; }

 private:
  Clock::time_point due(size_t k) const {
    return start_ + std::chrono::duration_cast<Clock::duration>(
                        std::chrono::duration<double>((frames_[k].stamp - first_stamp_) / o_.rate));
  }

  // Publishes frame k and waits for the server to fuse (or reject) it: until the next frame is
  // due at recorded time; up to --fuse-timeout when going as fast as it fuses, and for the last
  // frame. False when that timeout passed.
  bool publishAndWait(size_t k, Outcome& r) {
    const auto fuse_timeout =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o_.fuse_timeout_s));
    const replay::ReplayFrame& f = frames_[k];
    const Progress before = r.p;
    const auto sent = Clock::now();
    if (f.mode == replay::Mode::kOracle)
      pub_.publish(f.forecast);
    else
      pub_.publish(f.observed, f.source_id, f.seq);
    const bool last = k + 1 == frames_.size();
    const auto until = o_.as_fast_as_fused || last ? sent + fuse_timeout : due(k + 1);
    for (;;) {
      r.p = progressSince(cli_, base_);
      // Counted fused, so that fuse_ms_last is this frame's. (Not by the map's newest stamp: a new
      // segment's source follows the map's present until the previous segment's source has been
      // silent for the handover time, docs/PROTOCOL.md "Time rule", so its frames do not move it.)
      const bool fused = by_stamp_ ? r.p.fused > before.fused : r.p.fused >= k + 1;
      if (r.p.rejected > before.rejected) {
        ++r.rejected;
        return true;
      }
      if (fused) {
        r.slowest_ms = std::max(r.slowest_ms, msSince(sent));
        r.fuse_ms[k] = r.p.fuse_ms_last;
        if (f.mode == replay::Mode::kObserved) r.forecast_ms[k] = r.p.forecast_ms_last;
        return true;
      }
      if (Clock::now() >= until) {
        if (o_.as_fast_as_fused || last) {
          std::cerr << "\nocc4d-replay: frame " << k + 1 << " (" << f.sequence << " t=" << f.t
                    << ") was neither fused nor rejected within " << o_.fuse_timeout_s << " s"
                    << (mode_ == replay::Mode::kObserved
                            ? "; observations are fused through the server's forecaster (is it 'none'?)"
                            : "")
                    << "\n";
          return false;
        }
        ++r.late;
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

  const Settings& o_;
  replay::Mode mode_;
  const std::vector<replay::ReplayFrame>& frames_;
  client::FramePublisher& pub_;
  client::Client& cli_;
  const client::ServerStatus base_;
  const double first_stamp_;
  const bool by_stamp_;
  Clock::time_point start_ = Clock::now();
};

void printJson(const Settings& o, const replay::Schedule& schedule,
               const std::vector<replay::ReplayFrame>& frames, const Outcome& r, double first_stamp) {
  auto perFrame = [](const std::vector<double>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (double x : v) a.push_back(x < 0.0 ? nlohmann::json(nullptr) : nlohmann::json(x));
    return a;
  };
  nlohmann::json j = {
      {"frames", frames.size()},
      {"mode", o.mode},
      {"segments", schedule.segments()},
      {"masked", std::count_if(frames.begin(), frames.end(), [](const auto& f) { return f.masked(); })},
      {"fused", r.p.fused},
      {"rejected", r.rejected},
      {"late", r.late},
      {"slowest_fused_ms", r.slowest_ms},
      {"server_fuse_ms", perFrame(r.fuse_ms)},
      {"server_forecast_ms", perFrame(r.forecast_ms)},
      {"slowest_server_fuse_ms", *std::max_element(r.fuse_ms.begin(), r.fuse_ms.end())},
      {"shortest_gap_ms", o.as_fast_as_fused ? nlohmann::json(nullptr) : nlohmann::json(r.shortest_gap_ms)},
      {"recorded_time", !o.as_fast_as_fused},
      {"rate", o.as_fast_as_fused ? 0.0 : o.rate},
      {"wall_s", r.wall_s},
      {"first_stamp", first_stamp},
      {"last_stamp", frames.back().stamp},
      {"ok", r.ok()}};
  std::cout << j.dump() << "\n";
}

void printSummary(const Settings& o, replay::Mode mode, const std::vector<replay::ReplayFrame>& frames,
                  const Outcome& r) {
  const char* kind = mode == replay::Mode::kOracle ? "oracle forecast" : "observation";
  const double slowest_fuse_ms = *std::max_element(r.fuse_ms.begin(), r.fuse_ms.end());
  std::fprintf(
      stderr, "occ4d-replay: %zu %s frames published in %.1f s (%s); server: %llu fused, %llu rejected",
      frames.size(), kind, r.wall_s,
      o.as_fast_as_fused ? "as fast as fused" : ("x" + std::to_string(o.rate) + " recorded time").c_str(),
      static_cast<unsigned long long>(r.p.fused), static_cast<unsigned long long>(r.p.rejected));
  if (!o.as_fast_as_fused)
    std::fprintf(stderr, "; %zu/%zu queryable before the next frame was due", frames.size() - r.late,
                 frames.size());
  std::fprintf(stderr,
               " (slowest %.0f ms from publishing to fused; the server's fusion of a frame: at most %.0f ms",
               r.slowest_ms, slowest_fuse_ms);
  if (!o.as_fast_as_fused && frames.size() > 1)
    std::fprintf(stderr, ", frames at least %.0f ms apart", r.shortest_gap_ms);
  std::fprintf(stderr, ")\n");
}

int run(const Settings& o) {
  const replay::Mode mode = o.mode == "oracle" ? replay::Mode::kOracle : replay::Mode::kObserved;
  replay::Schedule schedule(mode, o.source);
  std::vector<sim::SequenceData> loaded;  // kept only for --probes
  if (const int code = loadSchedule(o, mode, schedule, loaded); code != 0) return code;
  if (o.probes) return printProbes(o, loaded);
  auto& frames = schedule.frames();
  if (frames.empty()) {
    std::cerr << "occ4d-replay: the set has no "
              << (mode == replay::Mode::kOracle ? "present frames" : "observed frames") << " to publish\n";
    return 2;
  }

  client::Options copts;
  copts.domain_id = o.domain;
  // Status polls wait long: on a loaded machine a reply can take seconds (a 5 s limit failed in CI).
  copts.timeout = std::chrono::milliseconds(30000);
  copts.connect_timeout = std::chrono::milliseconds(int64_t(o.wait_s * 1000.0));
  client::FramePublisher pub(copts);
  if (!pub.waitForServer(std::chrono::milliseconds(int64_t(o.wait_s * 1000.0)))) {
    std::cerr << "occ4d-replay: no occ4d-server answered on DDS domain " << o.domain << " within " << o.wait_s
              << " s (start it, or check --domain)\n";
    return 1;
  }
  client::Client cli(copts);
  Replayer replayer(o, mode, frames, pub, cli);
  Outcome r;
  if (const int code = replayer.run(r); code != 0) return code;
  if (o.json) printJson(o, schedule, frames, r, replayer.firstStamp());
  if (!o.quiet) printSummary(o, mode, frames, r);
  return r.ok() ? 0 : 3;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "occ4d-replay: publish a sequence set (occ4d-sim / occ4d-import directory format) to occ4d-server.\n"
      "Observed mode sends every observed frame (t <= 0) as an ObservationFrame, with its observed-cell "
      "mask\n"
      "when the set has one, for the server's own forecaster; oracle mode sends each sequence's ground "
      "truth\n"
      "of steps 0..f as a forecast issued at its present. Frames go out at their recorded stamps (scaled by\n"
      "--rate) or, with --as-fast-as-fused, each as soon as the server has fused the one before.\n"
      "Exit status: 0 every frame fused (at recorded time: each before the next was due), 1 no server,\n"
      "2 bad arguments or unreadable set, 3 frames rejected, not fused, or late."};
  Settings o;
  app.add_option("dir", o.dir, "sequence set (directories with manifest.json) or one sequence directory")
      ->required();
  app.add_option("-d,--domain", o.domain, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  app.add_option("-m,--mode", o.mode,
                 "observed (ObservationFrames for the server's forecaster) or oracle (forecasts)")
      ->check(CLI::IsMember({"observed", "oracle"}))
      ->capture_default_str();
  auto* rate = app.add_option("-r,--rate", o.rate, "playback speed, x recorded time (2 = twice as fast)")
                   ->check(CLI::PositiveNumber)
                   ->capture_default_str();
  app.add_flag("--as-fast-as-fused", o.as_fast_as_fused,
               "send each frame as soon as the server shows the previous one fused (in `occ4d status`)")
      ->excludes(rate);
  app.add_option("--source", o.source, "source id of the frames (later segments of a set get #1, #2, ...)")
      ->capture_default_str();
  app.add_option("--first", o.first, "first sequence of the set to replay")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("-n,--count", o.count, "number of sequences (0 = all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--wait", o.wait_s, "seconds to wait for occ4d-server")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--fuse-timeout", o.fuse_timeout_s,
                 "seconds a frame may take to be fused (--as-fast-as-fused, last frame)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("-q,--quiet", o.quiet, "no progress line or summary on stderr");
  app.add_flag("--json", o.json, "print the summary (or the probes) as JSON on stdout");
  app.add_flag(
      "--probes", o.probes,
      "print world points whose answers the set knows after a replay (a parked car, a moving car, a voxel "
      "no observation saw), one 'name x y z  # why' line each, and exit without publishing");
  CLI11_PARSE(app, argc, argv);
  try {
    return run(o);
  } catch (const std::exception& e) {
    std::cerr << "occ4d-replay: " << e.what() << "\n";
    return 1;
  }
}
