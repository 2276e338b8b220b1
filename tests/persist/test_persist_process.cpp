// occ4d-server with persistence, as processes: killed with -9 at a random moment and restarted,
// it answers as it did when its last snapshot was taken (at most one snapshot interval lost,
// never a corrupt map); a corrupt or truncated snapshot is set aside with a clear message and the
// server starts empty; a full disk is reported while the server goes on serving.

#include <gtest/gtest.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>

#include "../integration/test_domains.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/persist/snapshot_file.hpp"
#include "occ4d/scene/box_scene.hpp"
#include "process.hpp"

using namespace occ4d;
using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

constexpr int kDomainKill = occ4d::testing::domains::kPersistKill;
constexpr int kDomainCorrupt = occ4d::testing::domains::kPersistCorrupt;
constexpr int kDomainFullDisk = occ4d::testing::domains::kPersistFullDisk;
constexpr int kDomainFiles = occ4d::testing::domains::kPersistFiles;
constexpr double kInterval = 0.3;  // persist.interval_s of these tests

struct TempDir {
  std::string path;
  TempDir() {
    char tmpl[] = "/tmp/occ4d-persist-test-XXXXXX";
    path = mkdtemp(tmpl);
  }
  ~TempDir() { fs::remove_all(path); }
};

std::vector<std::string> serverArgs(int domain, const std::string& snapshot,
                                    const std::string& log_level = "info") {
  return {OCC4D_SERVER_EXE,
          "--domain",
          std::to_string(domain),
          "--log-level",
          log_level,
          "--set",
          "persist.path=" + snapshot,
          "--set",
          "persist.interval_s=" + std::to_string(kInterval),
          "--set",
          "map.resolution=0.5",
          "--set",
          "forecaster=none",
          "--set",
          "status_log_period_s=0"};
}

std::unique_ptr<ChildProcess> startServer(const std::vector<std::string>& argv) {
  auto p = std::make_unique<ChildProcess>(argv);
  EXPECT_TRUE(p->waitForOutput("ready on domain", 20s)) << p->output();
  return p;
}

client::Options options(int domain) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = 5000ms;
  return o;
}

const scene::BoxScene& demoScene();

ForecastFrame frameAt(int i) {
  return demoScene().forecast(0.5 * i, 4, 0.5, GridSpec::coarse(), "world-model", uint64_t(i));
}

const scene::BoxScene& demoScene() {
  static const scene::BoxScene scene = scene::BoxScene::demo();
  return scene;
}

/// Probe points around every object of the scene and along the road ahead of the ego, at the
/// state after frame i, at times around the newest stamp: they see objects, free road and
/// unknown space whatever i is.
std::vector<client::OccupancyAnswer> probe(client::Client& c, int i) {
  const double t = 0.5 * i;
  std::vector<Eigen::Vector3d> points;
  for (const auto& box : demoScene().boxes)
    for (double dt_obj : {0.0, 0.5, 1.0})
      for (double dx : {-2.5, 0.0, 2.5})
        for (double dy : {-1.0, 0.0, 1.0}) {
          const Eigen::Vector2d c2 = box.centerAt(t + dt_obj);
          points.push_back({c2.x() + dx, c2.y() + dy, -1.0});
        }
  const double ego_x = demoScene().egoPoseAt(t).translation().x();
  for (double x = ego_x - 20; x <= ego_x + 100; x += 5)
    for (double y : {-3.0, 0.0, 3.0}) points.push_back({x, y, -1.0});
  std::vector<client::OccupancyAnswer> all;
  for (double dt_query : {-1.5, -0.5, 0.0, 0.5, 1.25, 2.0}) {
    auto a = c.occupancy(points, {dt_query, true, false});
    all.insert(all.end(), a.begin(), a.end());
  }
  return all;
}

/// status(), retried: a client process that lived through a server's kill -9 still sees the dead
/// server's endpoints until their lease expires, so its first request may reach only those.
client::ServerStatus statusWhenAnswered(client::Client& c) {
  const auto deadline = std::chrono::steady_clock::now() + 40s;
  for (;;) {
    try {
      return c.status();
    } catch (const std::exception&) {
      if (std::chrono::steady_clock::now() > deadline) throw;
    }
  }
}

void waitFused(client::Client& c, uint64_t n) {
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (c.status().frames_fused < n) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "frame " << n << " never fused";
    std::this_thread::sleep_for(10ms);
  }
}

void expectSameAnswers(const std::vector<client::OccupancyAnswer>& a,
                       const std::vector<client::OccupancyAnswer>& b, const std::string& what) {
  ASSERT_EQ(a.size(), b.size());
  size_t differ = 0;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i].state != b[i].state || a[i].probability != b[i].probability || a[i].cls != b[i].cls) ++differ;
  EXPECT_EQ(differ, 0u) << what << ": " << differ << " of " << a.size() << " probe answers differ";
}

size_t count(const std::vector<client::OccupancyAnswer>& a, client::State s) {
  return size_t(std::count_if(a.begin(), a.end(), [&](const auto& x) { return x.state == s; }));
}

}  // namespace

void checkRestart(ChildProcess& server, std::map<int, std::vector<client::OccupancyAnswer>>& answers_after,
                  const std::map<int, std::chrono::steady_clock::time_point>& fused_at,
                  std::chrono::steady_clock::time_point killed_at, int frames, unsigned seed);

TEST(PersistProcess, KillNineAtARandomMomentThenRestartRestoresTheLastSnapshot) {
  const unsigned seed = std::random_device{}();
  std::mt19937 rng(seed);
  SCOPED_TRACE("seed " + std::to_string(seed));
  TempDir dir;
  const std::string snap = dir.path + "/occ4d.snapshot";
  const auto args = serverArgs(kDomainKill, snap);

  // Answers after each frame i, and when that frame was known to be fused.
  std::map<int, std::vector<client::OccupancyAnswer>> answers_after;
  std::map<int, std::chrono::steady_clock::time_point> fused_at;
  const int frames = 14 + int(rng() % 12);
  std::chrono::steady_clock::time_point killed_at;
  {
    auto server = startServer(args);
    client::FramePublisher pub(options(kDomainKill));
    ASSERT_TRUE(pub.waitForServer(10s));
    client::Client c(options(kDomainKill));
    for (int i = 1; i <= frames; ++i) {
      pub.publish(frameAt(i));
      waitFused(c, uint64_t(i));
      fused_at[i] = std::chrono::steady_clock::now();
      answers_after[i] = probe(c, i);
      std::this_thread::sleep_for(std::chrono::milliseconds(rng() % 200));
    }
    // Killed anywhere in a snapshot interval, a write included.
    std::this_thread::sleep_for(std::chrono::microseconds(rng() % uint32_t(kInterval * 1e6)));
    server->signal(SIGKILL);
    killed_at = std::chrono::steady_clock::now();
    EXPECT_EQ(server->wait(10s), -SIGKILL);
  }
  ASSERT_TRUE(fs::exists(snap)) << "no snapshot was written in " << frames << " frames";

  auto server = startServer(args);
  ASSERT_NE(server->output().find("restored snapshot"), std::string::npos) << server->output();
  try {
    checkRestart(*server, answers_after, fused_at, killed_at, frames, seed);
  } catch (const std::exception& e) {
    server->wait(1s);
    FAIL() << e.what() << "\nserver output:\n" << server->output();
  }
}

void checkRestart(ChildProcess& server_process,
                  std::map<int, std::vector<client::OccupancyAnswer>>& answers_after,
                  const std::map<int, std::chrono::steady_clock::time_point>& fused_at,
                  std::chrono::steady_clock::time_point killed_at, int frames, unsigned seed) {
  ChildProcess* server = &server_process;
  client::Client c(options(kDomainKill));
  const client::ServerStatus st = statusWhenAnswered(c);
  const int restored = int(std::lround(st.newest_stamp / 0.5));
  std::cout << "killed after " << frames << " frames; restored up to frame " << restored << " (seed " << seed
            << ")\n";
  ASSERT_GE(restored, 1);
  ASSERT_LE(restored, frames);
  EXPECT_EQ(st.frames_fused, uint64_t(restored)) << "the counters come back with the map";
  // At most one snapshot interval lost: every frame fused one interval (plus a wide margin for a
  // loaded machine's scheduling of the snapshot thread) before the kill is back.
  for (const auto& [i, t] : fused_at) {
    if (killed_at - t > std::chrono::duration<double>(kInterval + 2.0)) {
      EXPECT_LE(i, restored) << "frame " << i << " was fused long enough before the kill to be in a snapshot";
    }
  }
  // Never a corrupt map: every probe answers exactly as it did after the restored frame.
  const auto now = probe(c, restored);
  expectSameAnswers(now, answers_after[restored], "after restart vs after frame " + std::to_string(restored));
  EXPECT_GT(count(now, client::State::kOccupied), 0u);
  EXPECT_GT(count(now, client::State::kFree), 0u);
  EXPECT_GT(count(now, client::State::kUnknown), 0u);

  // The source's last stamp came back: an older frame is still refused, the next one fused.
  client::FramePublisher pub(options(kDomainKill));
  ASSERT_TRUE(pub.waitForServer(10s));
  if (restored >= 2) {
    pub.publish(frameAt(restored - 1));
    const auto deadline = std::chrono::steady_clock::now() + 20s;
    while (c.status().rejected["time_backwards"] < 1) {
      ASSERT_LT(std::chrono::steady_clock::now(), deadline)
          << "an older frame was not refused after the restart";
      std::this_thread::sleep_for(20ms);
    }
  }
  pub.publish(frameAt(restored + 1));
  waitFused(c, uint64_t(restored + 1));
  if (answers_after.count(restored + 1))
    expectSameAnswers(probe(c, restored + 1), answers_after[restored + 1],
                      "the next frame after the restart");
  server->signal(SIGINT);
  EXPECT_EQ(server->wait(20s), 0) << server->output();
}

TEST(PersistProcess, CorruptOrTruncatedSnapshotIsSetAsideAndTheServerStartsEmpty) {
  TempDir dir;
  const std::string snap = dir.path + "/occ4d.snapshot";
  const auto args = serverArgs(kDomainCorrupt, snap);
  std::vector<client::OccupancyAnswer> before;
  {
    auto server = startServer(args);
    client::FramePublisher pub(options(kDomainCorrupt));
    ASSERT_TRUE(pub.waitForServer(10s));
    client::Client c(options(kDomainCorrupt));
    for (int i = 1; i <= 4; ++i) pub.publish(frameAt(i));
    waitFused(c, 4);
    before = probe(c, 4);
    server->signal(SIGINT);
    ASSERT_EQ(server->wait(20s), 0) << server->output();
  }
  std::string good;
  {
    std::ifstream in(snap, std::ios::binary);
    good.assign(std::istreambuf_iterator<char>(in), {});
  }
  ASSERT_GT(good.size(), 1000u);

  struct Case {
    std::string name, bytes, expected_fault;
  };
  std::string flipped = good;
  flipped[good.size() * 2 / 3] ^= 0x04;
  std::string bad_header = good;
  bad_header[9] ^= 0x01;
  const std::vector<Case> cases = {
      {"truncated to half", good.substr(0, good.size() / 2), "truncated"},
      {"truncated inside the header", good.substr(0, 20), "truncated"},
      {"empty file", "", "truncated"},
      {"one flipped bit in the payload", flipped, "payload checksum mismatch"},
      {"one flipped bit in the header", bad_header, "header checksum mismatch"},
      {"not a snapshot", std::string(4096, 'x'), "bad magic"},
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    for (const auto& e : fs::directory_iterator(dir.path)) fs::remove_all(e.path());
    std::ofstream(snap, std::ios::binary) << k.bytes;
    auto server = startServer(args);
    const std::string& out = server->output();
    EXPECT_NE(out.find("snapshot '" + snap + "' is corrupt ("), std::string::npos) << out;
    EXPECT_NE(out.find(k.expected_fault), std::string::npos) << out;
    EXPECT_NE(out.find("set aside as"), std::string::npos) << out;
    EXPECT_NE(out.find("starting with an empty map"), std::string::npos) << out;
    size_t set_aside = 0;
    for (const auto& e : fs::directory_iterator(dir.path))
      if (e.path().filename().string().rfind("occ4d.snapshot.corrupt-", 0) == 0) {
        ++set_aside;
        std::ifstream in(e.path(), std::ios::binary);
        EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), k.bytes) << "set aside unchanged";
      }
    EXPECT_EQ(set_aside, 1u);
    client::Client c(options(kDomainCorrupt));
    EXPECT_EQ(statusWhenAnswered(c).frames_fused, 0u);
    const auto now = probe(c, 0);
    EXPECT_EQ(count(now, client::State::kUnknown), now.size()) << "nothing of a corrupt snapshot is used";
    // And it serves: a frame is fused and answered.
    client::FramePublisher pub(options(kDomainCorrupt));
    ASSERT_TRUE(pub.waitForServer(10s));
    pub.publish(frameAt(1));
    waitFused(c, 1);
    EXPECT_GT(count(probe(c, 1), client::State::kOccupied), 0u);
    server->signal(SIGINT);
    EXPECT_EQ(server->wait(20s), 0) << server->output();
  }

  // The intact file restores (so the cases above fail for their corruption alone).
  for (const auto& e : fs::directory_iterator(dir.path)) fs::remove_all(e.path());
  std::ofstream(snap, std::ios::binary) << good;
  auto server = startServer(args);
  EXPECT_NE(server->output().find("restored snapshot"), std::string::npos) << server->output();
  client::Client c(options(kDomainCorrupt));
  statusWhenAnswered(c);
  expectSameAnswers(probe(c, 4), before, "the intact snapshot");
}

TEST(PersistProcess, FullDiskIsReportedAndServingContinues) {
  // A full disk is made with a tiny tmpfs, which needs root (CI runs as root). Its size holds the
  // old and the new file of a one-frame snapshot, not those of a two-frame one.
  ASSERT_EQ(geteuid(), 0u)
      << "this test mounts a small tmpfs to fill a disk and needs root; run it as root (CI does)";
  persist::Snapshot one;
  one.frames.push_back(std::make_shared<ForecastFrame>(frameAt(1)));
  const size_t one_frame_bytes = persist::encodeSnapshot(one).size();
  const std::string size_option = "size=" + std::to_string(one_frame_bytes * 5 / 2 / 1024 + 1) + "k";
  TempDir dir;
  const std::string mnt = dir.path + "/tiny";
  fs::create_directory(mnt);
  ASSERT_EQ(::mount("tmpfs", mnt.c_str(), "tmpfs", 0, size_option.c_str()), 0)
      << "mount tmpfs: " << std::strerror(errno);
  struct Unmount {
    std::string path;
    ~Unmount() { ::umount2(path.c_str(), MNT_DETACH); }
  } unmount{mnt};
  const std::string snap = mnt + "/occ4d.snapshot";
  auto server = startServer(serverArgs(kDomainFullDisk, snap, "debug"));  // debug: every snapshot is logged
  client::FramePublisher pub(options(kDomainFullDisk));
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Client c(options(kDomainFullDisk));
  // The first snapshot (one frame) fits; a few frames later they no longer do.
  pub.publish(frameAt(1));
  waitFused(c, 1);
  ASSERT_TRUE(server->waitForOutput("snapshot '" + snap + "' written: 1 frames", 20s)) << server->output();
  int i = 2;
  for (; i <= 20 && server->output().find("No space left on device") == std::string::npos; ++i) {
    pub.publish(frameAt(i));
    waitFused(c, uint64_t(i));
    server->waitForOutput("No space left on device", std::chrono::milliseconds(int(kInterval * 3000)));
  }
  const std::string out = server->output();
  ASSERT_NE(out.find("No space left on device"), std::string::npos) << "the disk never filled:\n" << out;
  EXPECT_NE(out.find("snapshot not written"), std::string::npos) << out;
  EXPECT_NE(out.find("the previous snapshot is kept, serving continues"), std::string::npos) << out;
  // Still serving: frames fused, queries answered.
  pub.publish(frameAt(i));
  waitFused(c, uint64_t(i));
  const auto now = probe(c, i);
  EXPECT_GT(count(now, client::State::kOccupied), 0u);
  EXPECT_EQ(c.status().newest_stamp, 0.5 * i);
  // The previous snapshot is intact, and no half-written file fills the disk.
  persist::Snapshot s;
  const auto loaded = persist::loadSnapshotFile(snap, &s);
  EXPECT_EQ(loaded.outcome, persist::LoadOutcome::kLoaded) << loaded.message;
  EXPECT_GE(s.frames.size(), 1u);
  server->signal(SIGINT);
  EXPECT_EQ(server->wait(20s), 0) << server->output();
}

// Issue 30 C4/H1 (hostile corpus): a snapshot path that is a FIFO blocked startup in open()
// with no log line; /dev/zero (or any endless file) was read until bad_alloc; a huge sparse file
// was read whole before it was refused. Each is now refused before reading, with the path and
// the reason (the bound, for a large file), and the server starts empty and serves.
TEST(PersistProcess, SnapshotPathsThatAreNotSmallRegularFilesAreRefusedAtStartup) {
  TempDir dir;
  struct Case {
    std::string name, path;
    std::vector<std::string> extra;
    std::string expected;
  };
  const std::string fifo = dir.path + "/fifo.snapshot", zero = dir.path + "/zero.snapshot",
                    large = dir.path + "/large.snapshot";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  // A link, so that even a wrong rename() could replace only the link, never /dev/zero itself.
  ASSERT_EQ(::symlink("/dev/zero", zero.c_str()), 0);
  {
    std::ofstream(large, std::ios::binary).put('x');
    fs::resize_file(large, 3u << 20);  // sparse: 3 MiB that occupy no disk
  }
  const std::vector<Case> cases = {
      {"a FIFO", fifo, {}, "snapshot '" + fifo + "' is a FIFO, not a regular file"},
      {"/dev/zero", zero, {}, "snapshot '" + zero + "' is a character device, not a regular file"},
      {"larger than the bound",
       large,
       {"--set", "persist.max_snapshot_mb=1"},
       "snapshot '" + large + "' is 3145728 bytes, above persist.max_snapshot_mb = 1 MB"},
  };
  for (const Case& k : cases) {
    SCOPED_TRACE(k.name);
    auto args = serverArgs(kDomainFiles, k.path);
    args.insert(args.end(), k.extra.begin(), k.extra.end());
    auto server = startServer(args);
    const std::string& out = server->output();
    EXPECT_NE(out.find(k.expected), std::string::npos) << out;
    EXPECT_NE(out.find("starting with an empty map"), std::string::npos) << out;
    client::Client c(options(kDomainFiles));
    EXPECT_EQ(statusWhenAnswered(c).frames_fused, 0u);
    client::FramePublisher pub(options(kDomainFiles));
    ASSERT_TRUE(pub.waitForServer(10s));
    pub.publish(frameAt(1));
    waitFused(c, 1);
    server->signal(SIGTERM);
    EXPECT_EQ(server->wait(20s), 0) << server->output();
  }
  struct stat st {};
  ASSERT_EQ(::lstat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode)) << "the FIFO was replaced by a snapshot";
  ASSERT_EQ(::lstat(zero.c_str(), &st), 0);
  EXPECT_TRUE(S_ISLNK(st.st_mode)) << "the link to /dev/zero was replaced by a snapshot";
  ASSERT_EQ(::stat("/dev/zero", &st), 0);
  EXPECT_TRUE(S_ISCHR(st.st_mode));
  // The large file is kept for inspection (set aside), and the shutdown snapshot took its place.
  size_t set_aside = 0;
  for (const auto& e : fs::directory_iterator(dir.path))
    if (e.path().filename().string().rfind("large.snapshot.too-large-", 0) == 0) {
      ++set_aside;
      EXPECT_EQ(fs::file_size(e.path()), 3u << 20);
    }
  EXPECT_EQ(set_aside, 1u);
  persist::Snapshot s;
  const auto loaded = persist::loadSnapshotFile(large, &s);
  EXPECT_EQ(loaded.outcome, persist::LoadOutcome::kLoaded) << loaded.message;
  EXPECT_EQ(s.frames.size(), 1u);
}

TEST(PersistProcess, ASnapshotOfAnotherMapConfigurationIsSetAsideWithItsReason) {
  // Issue 30: a snapshot restored under another map configuration reported "frames_fused 6"
  // with 0 layers (a finer map refused every frame it re-fused, the counters said otherwise).
  constexpr int kDomain = occ4d::testing::domains::kPersistConfig;
  TempDir dir;
  const std::string snap = dir.path + "/occ4d.snapshot";
  {
    auto server = startServer(serverArgs(kDomain, snap));
    client::FramePublisher pub(options(kDomain));
    ASSERT_TRUE(pub.waitForServer(10s));
    client::Client c(options(kDomain));
    for (int i = 1; i <= 3; ++i) pub.publish(frameAt(i));
    waitFused(c, 3);
    server->signal(SIGINT);
    ASSERT_EQ(server->wait(20s), 0) << server->output();
  }
  auto args = serverArgs(kDomain, snap);
  args.insert(args.end(), {"--set", "map.resolution=0.1"});
  auto server = startServer(args);
  const std::string& out = server->output();
  EXPECT_NE(out.find("was written with map.resolution = 0.5 m"), std::string::npos) << out;
  EXPECT_NE(out.find("this server has 0.1 m"), std::string::npos) << out;
  EXPECT_NE(out.find("starting with an empty map"), std::string::npos) << out;
  size_t set_aside = 0;
  for (const auto& e : fs::directory_iterator(dir.path))
    if (e.path().filename().string().rfind("occ4d.snapshot.other-config-", 0) == 0) ++set_aside;
  EXPECT_EQ(set_aside, 1u) << "the snapshot is kept for a server with its settings";
  client::Client c(options(kDomain));
  const client::ServerStatus st = statusWhenAnswered(c);
  EXPECT_EQ(st.frames_fused, 0u);
  EXPECT_TRUE(st.layers.empty());
  server->signal(SIGINT);
  EXPECT_EQ(server->wait(20s), 0) << server->output();
}

TEST(PersistProcess, ASnapshotStampFarAheadDoesNotRefuseItsProducerAcrossRestarts) {
  // Issue 30: a snapshot is trusted on its CRC alone, so one holding a producer's last stamp of
  // 9e9 made every later frame of that producer "time_backwards", restart after restart.
  constexpr int kDomain = occ4d::testing::domains::kPersistStamps;
  TempDir dir;
  const std::string snap = dir.path + "/occ4d.snapshot";
  persist::Snapshot s;
  s.map_resolution = 0.5;  // serverArgs' map
  s.map_layer_dt = 0.5;
  for (int i = 1; i <= 3; ++i) s.frames.push_back(std::make_shared<const ForecastFrame>(frameAt(i)));
  s.source_stamps = {{"world-model", 9e9}};
  s.counters = {{"frames_fused", 3}};
  ASSERT_TRUE(persist::writeFileAtomically(snap, persist::encodeSnapshot(s)).ok());
  for (int restart = 0; restart < 2; ++restart) {
    SCOPED_TRACE("start " + std::to_string(restart + 1));
    auto server = startServer(serverArgs(kDomain, snap));
    if (restart == 0) {
      EXPECT_NE(server->output().find("source stamp not restored"), std::string::npos) << server->output();
    }
    client::Client c(options(kDomain));
    const uint64_t fused = statusWhenAnswered(c).frames_fused;
    EXPECT_EQ(fused, uint64_t(3 + restart));
    client::FramePublisher pub(options(kDomain));
    ASSERT_TRUE(pub.waitForServer(10s));
    pub.publish(frameAt(4 + restart));
    waitFused(c, fused + 1);
    EXPECT_EQ(c.status().frames_rejected, 0u);
    server->signal(SIGINT);
    ASSERT_EQ(server->wait(20s), 0) << server->output();
  }
}

TEST(PersistProcess, SnapshotsKeepTheStampsOfAtMostTheSourcesTheServerRemembers) {
  // Issue 30 D3: 11 619 source stamps were stored against the documented 1 024.
  constexpr int kDomain = occ4d::testing::domains::kPersistManySources;
  constexpr int kSources = 1100;
  TempDir dir;
  const std::string snap = dir.path + "/occ4d.snapshot";
  auto server = startServer(serverArgs(kDomain, snap));
  client::FramePublisher pub(options(kDomain));
  ASSERT_TRUE(pub.waitForServer(10s));
  client::Client c(options(kDomain));
  GridSpec small = GridSpec::coarse();
  small.dims = {8, 8, 4};
  // Paced in batches of 6 (a publisher keeps 8 unacknowledged frames), so that every one is fused.
  for (int b = 0; b < kSources; b += 6) {
    for (int i = b; i < std::min(b + 6, kSources); ++i)
      pub.publish(demoScene().forecast(1.0, 0, 0.5, small, "source-" + std::to_string(i), 0));
    waitFused(c, uint64_t(std::min(b + 6, kSources)));
  }
  server->signal(SIGINT);
  ASSERT_EQ(server->wait(20s), 0) << server->output();
  persist::Snapshot s;
  const persist::LoadResult load = persist::loadSnapshotFile(snap, &s);
  ASSERT_EQ(load.outcome, persist::LoadOutcome::kLoaded) << load.message;
  EXPECT_EQ(s.source_stamps.size(), 1024u);
  EXPECT_EQ(s.source_stamps.count("source-" + std::to_string(kSources - 1)), 1u) << "the newest is kept";
  EXPECT_EQ(s.source_stamps.count("source-0"), 0u) << "the least recently heard is forgotten";
}
