// occ4d_fuzz_peer: mutation fuzzing of a running occ4d-server over DDS.
//
// The in-process libFuzzer targets (fuzz_frames, fuzz_requests) put bytes through the server's
// decoders; this program is the same attack from outside, the way a hostile peer on the network
// makes it: it mutates the CDR of seed frames and requests (seed_corpus.hpp), lets Cyclone's own
// stream code decide whether the bytes are a sample its readers would deliver (the receiving
// side does the same normalisation and drops what fails it), writes each one that is to the
// server's topic with the raw C API, and watches the server:
//   - the server process is alive (started by this program: its exit status and log tail);
//   - after every batch, an honest client's status and occupancy calls are answered in time;
//   - its RSS stays under a bound.
// Replies and frame acknowledgements steer it: an input whose refusal reason (digits masked) has
// not been seen on its topic joins the corpus, and is written to --save when given. On a
// failure the last inputs sent are written to --crash-dir as hex files that --replay sends again.

#include <dds/dds.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "../integration/process.hpp"
#include "../integration/raw_dds.hpp"
#include "../integration/unchecked_frames.hpp"
#include "occ4d/client/client.hpp"
#include "seed_corpus.hpp"

using namespace occ4d;
using namespace std::chrono_literals;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

constexpr const char* kUsage = R"(usage: occ4d_fuzz_peer [options]

Mutation fuzzing of a running occ4d-server over Cyclone DDS: mutated frames and requests of
every topic, an honest client checking after each batch that the server still answers.

  --domain N           DDS domain (default 77)
  --server EXE         start this occ4d-server on the domain (its log: <crash-dir>/server.log);
                       without it, a server must already be running there
  --server-arg ARG     one more argument for the server (repeatable), e.g. --server-arg --set
                       --server-arg export_dir=/tmp/x
  --seconds S          how long to fuzz (default 60)
  --seed N             random seed: the same seed sends the same mutations (default 1)
  --batch N            inputs between two honest checks (default 64)
  --probe-timeout-s S  an honest call unanswered this long is a failure (default 60)
  --rss-limit-mb M     the server above this RSS is a failure (default 4096; needs --server)
  --corpus DIR         load DIR/*.hex as more seeds (the kept corpus: tests/fuzz/peer_corpus)
  --save DIR           write inputs that found a reason not seen before there (may be --corpus)
  --replay DIR         send every DIR/*.hex once, unmutated, checking after each batch; no fuzzing
  --crash-dir DIR      where a failure's last inputs and the server's log go (default fuzz-peer-out)
  --help               this text

Exit status: 0 the server kept answering; 1 it crashed, hung or grew (see --crash-dir); 2 usage.
)";

struct Args {
  int domain = 77;
  std::string server;
  std::vector<std::string> server_args;
  double seconds = 60;
  uint64_t seed = 1;
  size_t batch = 64;
  double probe_timeout_s = 60;
  long rss_limit_mb = 4096;
  std::string corpus, save, replay, crash_dir = "fuzz-peer-out";
};

bool parseArgs(int argc, char** argv, Args& a) {
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--help" || k == "-h") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "occ4d_fuzz_peer: %s needs a value (see --help)\n", k.c_str());
      return false;
    }
    const std::string v = argv[++i];
    try {
      if (k == "--domain")
        a.domain = std::stoi(v);
      else if (k == "--server")
        a.server = v;
      else if (k == "--server-arg")
        a.server_args.push_back(v);
      else if (k == "--seconds")
        a.seconds = std::stod(v);
      else if (k == "--seed")
        a.seed = std::stoull(v);
      else if (k == "--batch")
        a.batch = std::max<size_t>(1, std::stoul(v));
      else if (k == "--probe-timeout-s")
        a.probe_timeout_s = std::stod(v);
      else if (k == "--rss-limit-mb")
        a.rss_limit_mb = std::stol(v);
      else if (k == "--corpus")
        a.corpus = v;
      else if (k == "--save")
        a.save = v;
      else if (k == "--replay")
        a.replay = v;
      else if (k == "--crash-dir")
        a.crash_dir = v;
      else {
        std::fprintf(stderr, "occ4d_fuzz_peer: unknown option %s (see --help)\n", k.c_str());
        return false;
      }
    } catch (const std::exception&) {
      std::fprintf(stderr, "occ4d_fuzz_peer: %s %s is not a number\n", k.c_str(), v.c_str());
      return false;
    }
  }
  if (!(a.seconds >= 0) || !(a.probe_timeout_s > 0) || a.domain < 0 || a.domain > 232) {
    std::fprintf(stderr, "occ4d_fuzz_peer: --seconds >= 0, --probe-timeout-s > 0, --domain 0..232\n");
    return false;
  }
  return true;
}

// ---- inputs on disk: <topic>-<n>.hex, the CDR as hex ----

std::string toHex(const std::vector<uint8_t>& b) {
  static const char* d = "0123456789abcdef";
  std::string s;
  s.reserve(2 * b.size());
  for (uint8_t c : b) s += {d[c >> 4], d[c & 15]};
  return s;
}

bool fromHex(const std::string& s, std::vector<uint8_t>& out) {
  auto nib = [](char c) { return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10 : -1; };
  out.clear();
  std::string h;
  for (char c : s)
    if (!std::isspace(static_cast<unsigned char>(c))) h += c;
  if (h.size() % 2) return false;
  for (size_t i = 0; i < h.size(); i += 2) {
    const int hi = nib(h[i]), lo = nib(h[i + 1]);
    if (hi < 0 || lo < 0) return false;
    out.push_back(uint8_t(hi << 4 | lo));
  }
  return true;
}

/// The topic's type, for the topics this peer writes (frames and every request topic).
const dds_topic_descriptor_t* descOf(const std::string& topic) {
  if (topic == transport::kForecastTopic) return &occ4d_msgs_ForecastFrame_desc;
  if (topic == transport::kObservationTopic) return &occ4d_msgs_ObservationFrame_desc;
  for (const fuzz::RequestTopic& t : fuzz::requestTopics())
    if (topic == t.topic) return t.desc;
  return nullptr;
}

std::vector<fuzz::Seed> loadDir(const std::string& dir) {
  std::vector<fuzz::Seed> out;
  if (dir.empty() || !fs::is_directory(dir)) return out;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() == ".hex") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const fs::path& f : files) {
    const std::string stem = f.stem().string();
    const std::string topic = stem.substr(0, stem.rfind('-'));
    const dds_topic_descriptor_t* desc = descOf(topic);
    std::ifstream in(f);
    std::stringstream text;
    text << in.rdbuf();
    fuzz::Seed s{stem, topic, desc, {}};
    if (!desc || !fromHex(text.str(), s.cdr)) {
      std::fprintf(stderr, "occ4d_fuzz_peer: %s: not <topic>-<n>.hex of a known topic, skipped\n", f.c_str());
      continue;
    }
    out.push_back(std::move(s));
  }
  return out;
}

void saveInput(const std::string& dir, const fuzz::Seed& s, size_t n) {
  fs::create_directories(dir);
  std::ofstream(fs::path(dir) / (s.topic + "-" + std::to_string(n) + ".hex")) << toHex(s.cdr) << "\n";
}

// ---- mutations of CDR bytes ----

class Mutator {
 public:
  explicit Mutator(uint64_t seed) : rng_(seed) {}

  size_t below(size_t n) { return n == 0 ? 0 : std::uniform_int_distribution<size_t>(0, n - 1)(rng_); }
  bool chance(double p) { return std::bernoulli_distribution(p)(rng_); }

  /// 1-6 mutations of `b`; `other` (same topic) is spliced from.
  void mutate(std::vector<uint8_t>& b, const std::vector<uint8_t>& other) {
    const size_t n = 1 + below(6);
    for (size_t i = 0; i < n; ++i) once(b, other);
    if (b.size() > kMaxInput) b.resize(kMaxInput);
  }

 private:
  static constexpr size_t kMaxInput = 1 << 20;

  template <class T>
  void put(std::vector<uint8_t>& b, size_t align, T v) {
    if (b.size() < sizeof(T)) return;
    size_t at = below(b.size() - sizeof(T) + 1);
    at -= at % align;
    std::memcpy(b.data() + at, &v, sizeof(T));
  }

  void once(std::vector<uint8_t>& b, const std::vector<uint8_t>& other) {
    static const uint32_t kInts[] = {0,          1,          2,          3,          7,        16,
                                     255,        256,        65535,      65536,      1u << 20, 1u << 24,
                                     0x7fffffff, 0x80000000, 0xfffffffe, 0xffffffff, 100000,   100001};
    static const float kFloats[] = {0.f,
                                    -0.f,
                                    1.f,
                                    -1.f,
                                    0.5f,
                                    1e-40f,
                                    1e30f,
                                    -1e30f,
                                    65535.f,
                                    std::numeric_limits<float>::quiet_NaN(),
                                    std::numeric_limits<float>::infinity(),
                                    -std::numeric_limits<float>::infinity()};
    static const double kDoubles[] = {0.0,
                                      -0.0,
                                      0.5,
                                      1.5,
                                      9.9,
                                      10.1,
                                      60,
                                      -1,
                                      1e9,
                                      9e9,
                                      1e18,
                                      1e30,
                                      1e300,
                                      -1e300,
                                      5e-324,
                                      9007199254740993.0,
                                      std::numeric_limits<double>::quiet_NaN(),
                                      std::numeric_limits<double>::infinity()};
    switch (below(10)) {
      case 0:  // one bit
        if (!b.empty()) b[below(b.size())] ^= uint8_t(1u << below(8));
        break;
      case 1:  // one byte
        if (!b.empty())
          b[below(b.size())] = chance(0.5) ? uint8_t(below(256)) : uint8_t(chance(0.5) ? 0 : 0xff);
        break;
      case 2:  // a length, count, index or enum
        put(b, 4, kInts[below(std::size(kInts))]);
        break;
      case 3:  // a float32 field (voxels, grid, packed points)
        put(b, 4, kFloats[below(std::size(kFloats))]);
        break;
      case 4:  // a double field (stamps, poses, times, weights)
        put(b, 8, kDoubles[below(std::size(kDoubles))]);
        break;
      case 5: {  // insert random bytes
        const size_t at = below(b.size() + 1), n = 1 + below(64);
        std::vector<uint8_t> ins(n);
        for (auto& c : ins) c = uint8_t(below(256));
        b.insert(b.begin() + std::ptrdiff_t(at), ins.begin(), ins.end());
        break;
      }
      case 6: {  // erase bytes
        if (b.empty()) break;
        const size_t at = below(b.size()), n = 1 + below(std::min<size_t>(64, b.size() - at));
        b.erase(b.begin() + std::ptrdiff_t(at), b.begin() + std::ptrdiff_t(at + n));
        break;
      }
      case 7: {  // repeat a chunk (grows sequences whose length was raised)
        if (b.empty()) break;
        const size_t at = below(b.size()), n = 1 + below(std::min<size_t>(4096, b.size() - at));
        const std::vector<uint8_t> chunk(b.begin() + std::ptrdiff_t(at), b.begin() + std::ptrdiff_t(at + n));
        const size_t times = 1 + below(chance(0.1) ? 256 : 4);
        for (size_t t = 0; t < times && b.size() < kMaxInput; ++t)
          b.insert(b.begin() + std::ptrdiff_t(below(b.size() + 1)), chunk.begin(), chunk.end());
        break;
      }
      case 8: {  // splice: this input's head, another's tail
        if (other.empty()) break;
        const size_t cut = below(b.size() + 1), from = below(other.size());
        b.resize(cut);
        b.insert(b.end(), other.begin() + std::ptrdiff_t(from), other.end());
        break;
      }
      default: {  // swap two aligned words
        if (b.size() < 8) break;
        const size_t i = below(b.size() / 4) * 4, j = below(b.size() / 4) * 4;
        if (i + 4 <= b.size() && j + 4 <= b.size())
          std::swap_ranges(b.begin() + i, b.begin() + i + 4, b.begin() + j);
      }
    }
  }

  std::mt19937_64 rng_;
};

/// A refusal reason reduced to its words: quoted values (ids, names) and numbers dropped, so that
/// one reason is one corpus entry whatever value it quotes ("more than 6553.4 m from the world
/// origin" and "more than 12 m ..." are the same).
std::string reasonKey(const std::string& topic, const std::string& reason) {
  std::string k = topic + ":", word;
  char quote = 0;
  auto flush = [&] {
    if (word.size() >= 2) k += " " + word;
    word.clear();
  };
  for (char c : reason.substr(0, 200)) {
    if (quote) {
      if (c == quote) quote = 0;
      continue;
    }
    if (c == '\'' || c == '"') {
      flush();
      quote = c;
    } else if (std::isalpha(static_cast<unsigned char>(c)) || c == '_') {
      word += c;
    } else {
      // a word glued to digits is a number ("1e" of 1e+09, "x" of 0x7f) or a value: dropped
      const bool number = std::isdigit(static_cast<unsigned char>(c)) || c == '.';
      if (number) word.clear();
      flush();
    }
  }
  flush();
  return k;
}

// ---- the server under test ----

class ServerProcess {
 public:
  ServerProcess(const Args& a, const fs::path& log) : log_(log) {
    std::vector<std::string> argv = {a.server, "--domain", std::to_string(a.domain), "--log-level", "warn"};
    argv.insert(argv.end(), a.server_args.begin(), a.server_args.end());
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        dup2(fd, STDOUT_FILENO);
        dup2(fd, STDERR_FILENO);
      }
      std::vector<char*> args;
      for (auto& s : argv) args.push_back(s.data());
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~ServerProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGTERM);
      for (int i = 0; i < 100 && !exited(); ++i) std::this_thread::sleep_for(100ms);
      if (!exited_) {
        kill(pid_, SIGKILL);
        waitpid(pid_, nullptr, 0);
      }
    }
  }

  /// Whether the server has exited; `how` then says with what.
  bool exited(std::string* how = nullptr) {
    if (!exited_) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        exited_ = true;
        how_ = WIFSIGNALED(st)
                   ? "killed by signal " + std::to_string(WTERMSIG(st)) + " (" + strsignal(WTERMSIG(st)) + ")"
                   : "exited with status " + std::to_string(WEXITSTATUS(st));
      }
    }
    if (how) *how = how_;
    return exited_;
  }

  bool waitReady(std::chrono::seconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (Clock::now() < deadline && !exited()) {
      if (tail(1 << 16).find("ready") != std::string::npos) return true;
      std::this_thread::sleep_for(50ms);
    }
    return false;
  }

  pid_t pid() const { return pid_; }
  long rssMb() const { return occ4d::testing::rssKb(pid_) / 1024; }

  std::string tail(size_t bytes) const {
    std::ifstream in(log_, std::ios::binary | std::ios::ate);
    const std::streamoff size = in.tellg();
    if (size <= 0) return {};
    const std::streamoff from = std::max<std::streamoff>(0, size - std::streamoff(bytes));
    in.seekg(from);
    std::string s(size_t(size - from), '\0');
    in.read(s.data(), std::streamsize(s.size()));
    return s;
  }

 private:
  fs::path log_;
  pid_t pid_ = -1;
  bool exited_ = false;
  std::string how_;
};

// ---- the peer ----

struct Sent {
  fuzz::Seed input;
  uint64_t seq = 0;
};

class FuzzPeer {
 public:
  explicit FuzzPeer(const Args& a)
      : raw_(a.domain, transport::replyPartition(fuzz::kSeedClientId, fuzz::kSeedSession)),
        frame_writer_(a.domain) {
    const dds_entity_t p = raw_.participant();
    dds_qos_t* aq = transport::makeQos(transport::Stream::kFrameAcks);
    ack_reader_ = dds_create_reader(
        p, dds_create_topic(p, &occ4d_msgs_FrameAck_desc, transport::kFrameAckTopic, nullptr, nullptr), aq,
        nullptr);
    dds_delete_qos(aq);
    for (const fuzz::RequestTopic& t : fuzz::requestTopics()) {
      endpoints_[t.topic] = {t.desc, t.topic, t.reply_desc, t.reply_topic};
      raw_.listen(endpoints_[t.topic]);
    }
  }

  /// Whether the server's frame readers matched (request writers match on their first send).
  bool connect(std::chrono::milliseconds timeout) { return frame_writer_.waitForServer(timeout); }

  /// Decodes `in` as Cyclone's readers would and writes it; false when it is no deliverable sample.
  bool send(fuzz::Seed& in, Mutator& m, bool rewrite) {
    fuzz::DecodedSample s(*in.desc, in.cdr.data(), in.cdr.size());
    void* sample = const_cast<void*>(s.as<void>());
    if (!sample) return false;
    const uint64_t seq = ++seq_;
    const bool frame =
        in.desc == &occ4d_msgs_ForecastFrame_desc || in.desc == &occ4d_msgs_ObservationFrame_desc;
    if (rewrite && m.chance(0.9)) {  // a fresh seq: its reply or ack names the input
      if (frame)
        static_cast<occ4d_msgs_ForecastFrame*>(sample)->seq = seq;  // both frames: source_id, seq
      else
        static_cast<occ4d_msgs_RequestHeader*>(sample)->seq = seq;  // every request: header first
    }
    if (rewrite && frame && m.chance(0.5)) {  // near the map's present, so that fusion is reached
      const double stamp = present_ + 0.5 * double(int(m.below(5)) - 2);
      if (in.desc == &occ4d_msgs_ForecastFrame_desc)
        static_cast<occ4d_msgs_ForecastFrame*>(sample)->stamp = stamp;
      else
        static_cast<occ4d_msgs_ObservationFrame*>(sample)->stamp = stamp;
    }
    in.cdr = fuzz::encode(*in.desc, sample);  // what was sent, exactly: for the corpus and replays
    dds_return_t rc;
    if (in.desc == &occ4d_msgs_ForecastFrame_desc)
      rc = frame_writer_.write(*static_cast<const occ4d_msgs_ForecastFrame*>(sample));
    else if (in.desc == &occ4d_msgs_ObservationFrame_desc)
      rc = frame_writer_.write(*static_cast<const occ4d_msgs_ObservationFrame*>(sample));
    else {
      // The first request of a topic waits for the server's reader to match; later ones do not wait.
      const bool first = matched_.insert(in.topic).second;
      rc = raw_.send(endpoints_.at(in.topic), sample, first ? 20000ms : 0ms) ? DDS_RETCODE_OK
                                                                             : DDS_RETCODE_ERROR;
    }
    if (rc < 0) ++write_errors_;
    frames_ += frame;
    recent_.push_back({in, seq});
    if (recent_.size() > kRecent) recent_.pop_front();
    by_seq_[seq] = in;
    if (by_seq_.size() > kRecent * 8) by_seq_.erase(by_seq_.begin());
    return true;
  }

  /// Waits up to `timeout` for verdicts on half the frames written since the last call, so that
  /// frames are paced by the server's fusion instead of all dropped from its full queue.
  void awaitAcks(std::chrono::milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    const uint64_t want = acks_ + (frames_ - frames_at_last_wait_) / 2;
    frames_at_last_wait_ = frames_;
    while (acks_ < want && Clock::now() < deadline) {
      collect();
      if (acks_ < want) std::this_thread::sleep_for(2ms);
    }
  }

  /// Inputs whose reply or ack gave a reason not seen before on their topic.
  std::vector<fuzz::Seed> takeNovel() {
    collect();
    return std::exchange(novel_, {});
  }

 private:
  void collect() {
    auto& novel = novel_;
    auto note = [&](const std::string& topic, const std::string& reason, uint64_t seq) {
      if (!seen_.insert(reasonKey(topic, reason)).second) return;
      auto it = by_seq_.find(seq);
      if (it != by_seq_.end()) novel.push_back(it->second);
    };
    for (auto& [topic, ep] : endpoints_)
      for (const testing::RawReply& r : raw_.takeAll(ep)) {
        ++replies_;
        note(topic, r.status == 0 ? "ok" : r.error, r.seq);
      }
    void* samples[64] = {nullptr};
    dds_sample_info_t infos[64];
    for (int n; (n = dds_take(ack_reader_, samples, infos, 64, 64)) > 0;) {
      for (int i = 0; i < n; ++i) {
        if (!infos[i].valid_data) continue;
        const auto& a = *static_cast<const occ4d_msgs_FrameAck*>(samples[i]);
        ++acks_;
        const std::string topic = a.observation ? transport::kObservationTopic : transport::kForecastTopic;
        note(topic, a.accepted ? "accepted" : std::string(a.reason) + " " + a.message, a.seq);
      }
      dds_return_loan(ack_reader_, samples, n);
    }
  }

 public:
  void setPresent(double stamp) {
    if (std::isfinite(stamp) && std::abs(stamp) < 1e12) present_ = stamp;
  }

  const std::deque<Sent>& recent() const { return recent_; }
  size_t reasons() const { return seen_.size(); }
  uint64_t replies() const { return replies_; }
  uint64_t acks() const { return acks_; }
  uint64_t writeErrors() const { return write_errors_; }

 private:
  static constexpr size_t kRecent = 256;
  testing::RawPeer raw_;                        // requests and their replies, frame verdicts
  testing::UncheckedFrameWriter frame_writer_;  // frames, on a participant of its own
  std::set<std::string> matched_;
  std::map<std::string, testing::RawEndpoint> endpoints_;
  dds_entity_t ack_reader_ = 0;
  uint64_t seq_ = 1000, replies_ = 0, acks_ = 0, write_errors_ = 0, frames_ = 0, frames_at_last_wait_ = 0;
  std::vector<fuzz::Seed> novel_;
  double present_ = 1.5;
  std::deque<Sent> recent_;
  std::map<uint64_t, fuzz::Seed> by_seq_;
  std::set<std::string> seen_;
};

/// The honest client's check: status and a one-point occupancy call answered (a refusal or
/// "not ready" is an answer); a timeout or no server is not. Returns the failure, or empty.
std::string honestCheck(client::Client& c, FuzzPeer& peer) {
  try {
    const client::ServerStatus s = c.status();
    peer.setPresent(s.newest_stamp);
  } catch (const client::Error& e) {
    if (e.kind() == client::Error::Kind::kTimeout || e.kind() == client::Error::Kind::kNoServer)
      return std::string("status: ") + e.what();
  }
  try {
    c.occupancy({{1.0, 1.0, 0.0}}, client::QueryTime{});
  } catch (const client::Error& e) {
    if (e.kind() == client::Error::Kind::kTimeout || e.kind() == client::Error::Kind::kNoServer)
      return std::string("occupancy: ") + e.what();
  }
  return {};
}

void writeFailure(const Args& a, const FuzzPeer& peer, const std::string& what, ServerProcess* server) {
  fs::create_directories(a.crash_dir);
  size_t n = 0;
  for (const Sent& s : peer.recent()) saveInput(a.crash_dir, s.input, n++);
  std::fprintf(stderr, "occ4d_fuzz_peer: FAILURE: %s\n", what.c_str());
  std::fprintf(stderr, "occ4d_fuzz_peer: the last %zu inputs are in %s (replay: --replay %s)\n", n,
               a.crash_dir.c_str(), a.crash_dir.c_str());
  if (server) std::fprintf(stderr, "---- server log tail ----\n%s\n", server->tail(6000).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  if (!parseArgs(argc, argv, a)) return 2;
  fs::create_directories(a.crash_dir);
  std::unique_ptr<ServerProcess> server;
  if (!a.server.empty()) {
    server = std::make_unique<ServerProcess>(a, fs::path(a.crash_dir) / "server.log");
    if (!server->waitReady(120s)) {
      std::fprintf(stderr, "occ4d_fuzz_peer: %s did not say \"ready\" within 120 s; its log:\n%s\n",
                   a.server.c_str(), server->tail(4000).c_str());
      return 1;
    }
  }
  FuzzPeer peer(a);
  client::Options o;
  o.domain_id = a.domain;
  o.timeout = std::chrono::milliseconds(int64_t(a.probe_timeout_s * 1000));
  o.client_id = "fuzz-honest";
  std::unique_ptr<client::Client> honest;
  try {
    honest = std::make_unique<client::Client>(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "occ4d_fuzz_peer: no server on domain %d: %s\n", a.domain, e.what());
    return 1;
  }
  if (!peer.connect(60s)) {
    std::fprintf(stderr, "occ4d_fuzz_peer: the server's frame readers did not match within 60 s\n");
    return 1;
  }

  const bool replay = !a.replay.empty();
  std::vector<fuzz::Seed> corpus = replay ? loadDir(a.replay) : fuzz::frameSeeds();
  if (!replay) {
    for (auto& s : fuzz::requestSeeds()) corpus.push_back(std::move(s));
    for (auto& s : loadDir(a.corpus)) corpus.push_back(std::move(s));
  }
  if (corpus.empty()) {
    std::fprintf(stderr, "occ4d_fuzz_peer: nothing to send (no *.hex in %s)\n", a.replay.c_str());
    return 2;
  }
  const size_t seeds = corpus.size();
  std::printf(
      "occ4d_fuzz_peer: %s the server on domain %d%s with %zu inputs%s\n",
      replay ? "replaying to" : "fuzzing", a.domain,
      server ? (" (pid " + std::to_string(server->pid()) + ")").c_str() : "", seeds,
      replay ? ""
             : (" for " + std::to_string(int(a.seconds)) + " s, seed " + std::to_string(a.seed)).c_str());
  std::fflush(stdout);
  std::map<std::string, std::vector<size_t>> by_topic;
  for (size_t i = 0; i < corpus.size(); ++i) by_topic[corpus[i].topic].push_back(i);

  Mutator m(a.seed);
  const auto start = Clock::now();
  const auto end = start + std::chrono::milliseconds(int64_t(a.seconds * 1000));
  auto next_report = start + 10s;
  uint64_t made = 0, delivered = 0, checks = 0, saved = 0;
  long peak_rss = 0;
  double check_max_ms = 0;
  std::vector<double> check_ms_sorted;  // the honest checks' round trips, for their p99
  auto p99 = [&] {
    return check_ms_sorted.empty() ? 0.0 : check_ms_sorted[size_t(0.99 * double(check_ms_sorted.size() - 1))];
  };
  auto fail = [&](const std::string& what) {
    writeFailure(a, peer, what, server.get());
    return 1;
  };
  for (size_t next = 0;; ++checks) {
    for (size_t i = 0; i < a.batch; ++i) {
      if (replay) {
        if (next >= corpus.size()) break;
        fuzz::Seed in = corpus[next++];
        ++made;
        delivered += peer.send(in, m, false);
        continue;
      }
      const fuzz::Seed& base = corpus[m.below(corpus.size())];
      const auto& same = by_topic[base.topic];
      fuzz::Seed in = base;
      m.mutate(in.cdr, corpus[same[m.below(same.size())]].cdr);
      ++made;
      delivered += peer.send(in, m, true);
    }
    peer.awaitAcks(100ms);
    std::string how;
    if (server && server->exited(&how)) return fail("the server " + how);
    const auto asked = Clock::now();
    const std::string unanswered = honestCheck(*honest, peer);
    const double check_ms = std::chrono::duration<double, std::milli>(Clock::now() - asked).count();
    check_max_ms = std::max(check_max_ms, check_ms);
    check_ms_sorted.insert(std::upper_bound(check_ms_sorted.begin(), check_ms_sorted.end(), check_ms),
                           check_ms);
    if (check_ms_sorted.size() > 100000) check_ms_sorted.erase(check_ms_sorted.begin() + 1);
    if (!unanswered.empty()) {
      if (server && server->exited(&how)) return fail("the server " + how);
      return fail("an honest call was not answered within " + std::to_string(a.probe_timeout_s) +
                  " s: " + unanswered);
    }
    if (server) {
      const long rss = server->rssMb();
      peak_rss = std::max(peak_rss, rss);
      if (rss > a.rss_limit_mb)
        return fail("the server's RSS " + std::to_string(rss) + " MB is above --rss-limit-mb " +
                    std::to_string(a.rss_limit_mb));
    }
    for (fuzz::Seed& s : peer.takeNovel()) {
      if (!a.save.empty()) saveInput(a.save, s, size_t(a.seed) * 1000000 + saved);
      ++saved;
      if (!replay) {
        by_topic[s.topic].push_back(corpus.size());
        corpus.push_back(std::move(s));
      }
    }
    const auto now = Clock::now();
    const bool done = replay ? next >= corpus.size() : now >= end;
    if (now >= next_report || done) {
      next_report = now + 10s;
      std::printf(
          "occ4d_fuzz_peer: %.0f s: %llu inputs, %llu delivered, %llu honest checks answered, %llu replies, "
          "%llu frame acks, %zu reasons, corpus %zu (%zu seeds), server RSS peak %ld MB, honest check p99 "
          "%.1f ms "
          "max %.1f ms\n",
          std::chrono::duration<double>(now - start).count(), (unsigned long long)made,
          (unsigned long long)delivered, (unsigned long long)checks + 1, (unsigned long long)peer.replies(),
          (unsigned long long)peer.acks(), peer.reasons(), corpus.size(), seeds, peak_rss, p99(),
          check_max_ms);
      std::fflush(stdout);
    }
    if (done) break;
  }
  std::string how;
  if (server && server->exited(&how)) return fail("the server " + how);
  std::printf(
      "occ4d_fuzz_peer: the server kept answering: 0 crashes, 0 hangs (%llu inputs, %llu delivered)\n",
      (unsigned long long)made, (unsigned long long)delivered);
  return 0;
}
