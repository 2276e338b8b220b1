// The snapshot format and its files: a round trip keeps every field (the observed-cell mask
// included); every truncation and every flipped byte is detected; a corrupt file is set aside;
// a write that fails leaves the previous snapshot in place.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <random>
#include <thread>

#include "occ4d/persist/snapshot.hpp"
#include "occ4d/persist/snapshot_file.hpp"
#include "occ4d/scene/box_scene.hpp"

using namespace occ4d;
using namespace occ4d::persist;

namespace {

Snapshot sampleSnapshot() {
  const scene::BoxScene scene = scene::BoxScene::demo();
  Snapshot s;
  s.written_unix_s = 1.7e9 + 0.25;
  s.counters = {{"frames_fused", 7}, {"rejected.time_backwards", 2}};
  s.source_stamps = {{"world-model", 3.5}, {"other", -1.0}};
  s.map_resolution = 0.25;
  s.map_layer_dt = 0.5;
  for (int i = 0; i < 3; ++i) {
    auto f = std::make_shared<ForecastFrame>(
        scene.forecast(0.5 * i, 4, 0.5, GridSpec::coarse(), "world-model", i));
    // An observed-cell mask on one step (docs/DESIGN.md: cells outside it are unknown).
    auto& occ = f->steps[1].occupancy;
    occ.observed_mask.assign(size_t((f->grid.numVoxels() + 7) / 8), 0xA5);
    occ.free_probability = 0.05f;
    s.frames.push_back(f);
    s.moved_present.push_back(i == 1 ? 0 : 1);  // the middle one followed the present
  }
  return s;
}

std::string tempDir() {
  char tmpl[] = "/tmp/occ4d-snapshot-test-XXXXXX";
  const char* d = mkdtemp(tmpl);
  if (!d) throw std::runtime_error("mkdtemp failed");
  return d;
}

void writeFile(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

std::string readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

bool exists(const std::string& path) { return ::access(path.c_str(), F_OK) == 0; }

}  // namespace

TEST(Crc32, MatchesTheStandardCheckValue) {
  EXPECT_EQ(crc32("123456789", 9), 0xCBF43926u);
  EXPECT_EQ(crc32("", 0), 0u);
  // Continuing a checksum equals one pass over the whole.
  const std::string a = "occupancy in four ", b = "dimensions";
  EXPECT_EQ(crc32(b.data(), b.size(), crc32(a.data(), a.size())), crc32((a + b).data(), a.size() + b.size()));
}

TEST(Snapshot, RoundTripKeepsEveryField) {
  const Snapshot s = sampleSnapshot();
  const StatusOr<Snapshot> decoded = decodeSnapshot(encodeSnapshot(s));
  ASSERT_TRUE(decoded.ok()) << decoded.status().message;
  const Snapshot& back = *decoded;
  EXPECT_EQ(back.written_unix_s, s.written_unix_s);
  EXPECT_EQ(back.counters, s.counters);
  EXPECT_EQ(back.source_stamps, s.source_stamps);
  EXPECT_EQ(back.map_resolution, s.map_resolution);
  EXPECT_EQ(back.map_layer_dt, s.map_layer_dt);
  EXPECT_EQ(back.moved_present, s.moved_present);
  ASSERT_EQ(back.frames.size(), s.frames.size());
  for (size_t i = 0; i < s.frames.size(); ++i) {
    const ForecastFrame &a = *s.frames[i], &b = *back.frames[i];
    EXPECT_EQ(a.source_id, b.source_id);
    EXPECT_EQ(a.sequence, b.sequence);
    EXPECT_EQ(a.stamp, b.stamp);
    EXPECT_EQ(a.dt, b.dt);
    EXPECT_TRUE(a.T_world_ego.matrix() == b.T_world_ego.matrix());
    EXPECT_EQ(a.grid, b.grid);
    ASSERT_EQ(a.steps.size(), b.steps.size());
    for (size_t j = 0; j < a.steps.size(); ++j) {
      const OccupancyGrid &x = a.steps[j].occupancy, &y = b.steps[j].occupancy;
      EXPECT_EQ(a.steps[j].j, b.steps[j].j);
      EXPECT_EQ(x.free_probability, y.free_probability);
      EXPECT_EQ(x.observed_mask, y.observed_mask);
      ASSERT_EQ(x.voxels.size(), y.voxels.size());
      for (size_t v = 0; v < x.voxels.size(); ++v) {
        EXPECT_EQ(x.voxels[v].index, y.voxels[v].index);
        EXPECT_EQ(x.voxels[v].cls, y.voxels[v].cls);
        EXPECT_EQ(x.voxels[v].probability, y.voxels[v].probability);
        EXPECT_TRUE(x.voxels[v].flow == y.voxels[v].flow);
      }
    }
  }
  ASSERT_FALSE(s.frames[0]->steps[0].occupancy.voxels.empty()) << "the sample must carry voxels";
  EXPECT_FALSE(back.frames[2]->steps[1].occupancy.observed_mask.empty());
}

TEST(Snapshot, EveryTruncationIsDetected) {
  const std::string bytes = encodeSnapshot(sampleSnapshot());
  // Every length short of the whole, sampled densely at the start (header) and then in strides.
  for (size_t n = 0; n < bytes.size(); n += (n < 256 ? 1 : 997)) {
    const StatusOr<Snapshot> out = decodeSnapshot(bytes.substr(0, n));
    EXPECT_FALSE(out.ok()) << "length " << n;
    EXPECT_FALSE(out.status().message.empty());
  }
  std::string error = decodeSnapshot(bytes.substr(0, bytes.size() - 1)).status().message;
  EXPECT_FALSE(error.empty());
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  error = decodeSnapshot(bytes + "x").status().message;
  EXPECT_FALSE(error.empty());
  EXPECT_NE(error.find("trailing"), std::string::npos) << error;
}

TEST(Snapshot, EveryFlippedByteIsDetected) {
  const std::string bytes = encodeSnapshot(sampleSnapshot());
  std::mt19937 rng(11);
  for (size_t i = 0; i < bytes.size(); i += (i < 64 ? 1 : 1 + rng() % 4000)) {
    std::string bad = bytes;
    bad[i] = char(bad[i] ^ (1 << (rng() % 8)));
    EXPECT_FALSE(decodeSnapshot(bad).ok()) << "byte " << i;
  }
}

TEST(SnapshotFile, WriteThenLoad) {
  const std::string dir = tempDir(), path = dir + "/snap.bin";
  Snapshot s = sampleSnapshot(), back;
  EXPECT_EQ(loadSnapshotFile(path, &back).outcome, LoadOutcome::kNoFile);
  std::string error;
  error = writeFileAtomically(path, encodeSnapshot(s)).message;
  ASSERT_TRUE(error.empty()) << error;
  EXPECT_FALSE(exists(path + ".tmp"));
  const LoadResult r = loadSnapshotFile(path, &back);
  ASSERT_EQ(r.outcome, LoadOutcome::kLoaded) << r.message;
  EXPECT_EQ(back.frames.size(), 3u);
  std::filesystem::remove_all(dir);
}

TEST(SnapshotFile, CorruptFileIsSetAsideAndAStaleTemporaryRemoved) {
  const std::string dir = tempDir(), path = dir + "/snap.bin";
  std::string bytes = encodeSnapshot(sampleSnapshot());
  bytes[bytes.size() / 2] ^= 0x10;
  writeFile(path, bytes);
  writeFile(path + ".tmp", "half a snapshot");  // a write cut short by a crash
  Snapshot back;
  const LoadResult r = loadSnapshotFile(path, &back);
  ASSERT_EQ(r.outcome, LoadOutcome::kSetAside) << r.message;
  EXPECT_NE(r.message.find("payload checksum mismatch"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("set aside as"), std::string::npos) << r.message;
  EXPECT_FALSE(exists(path)) << "a corrupt snapshot must not be read again";
  EXPECT_FALSE(exists(path + ".tmp"));
  ASSERT_TRUE(exists(r.set_aside_path));
  EXPECT_EQ(readFile(r.set_aside_path), bytes) << "kept as it was, for inspection";
  EXPECT_EQ(loadSnapshotFile(path, &back).outcome, LoadOutcome::kNoFile);
  std::filesystem::remove_all(dir);
}

TEST(SnapshotFile, AFailedWriteKeepsThePreviousSnapshot) {
  const std::string dir = tempDir(), path = dir + "/snap.bin";
  std::string error;
  const std::string first = encodeSnapshot(sampleSnapshot());
  error = writeFileAtomically(path, first).message;
  ASSERT_TRUE(error.empty()) << error;
  // The temporary file cannot be created where a directory of its name stands (works as root too).
  ASSERT_EQ(::mkdir((path + ".tmp").c_str(), 0755), 0);
  error = writeFileAtomically(path, "other bytes").message;
  EXPECT_FALSE(error.empty());
  EXPECT_NE(error.find("cannot create"), std::string::npos) << error;
  EXPECT_EQ(readFile(path), first);
  std::filesystem::remove_all(dir);
}

// Issue 30 S1 (hostile corpus): a symlink planted at "<path>.tmp" (the server runs as root in
// deployments that get this wrong) was followed, and the snapshot overwrote its target.
TEST(SnapshotFile, ASymlinkAtTheTemporaryIsNotWrittenThrough) {
  const std::string dir = tempDir(), path = dir + "/snap.bin", victim = dir + "/victim";
  writeFile(victim, "precious");
  ASSERT_EQ(::symlink(victim.c_str(), (path + ".tmp").c_str()), 0);
  const std::string bytes = encodeSnapshot(sampleSnapshot());
  const std::string error = writeFileAtomically(path, bytes).message;
  EXPECT_TRUE(error.empty()) << error;
  EXPECT_TRUE(readFile(victim) == "precious") << "the snapshot was written through the planted symlink";
  EXPECT_TRUE(readFile(path) == bytes) << "the snapshot is not at its path";
  struct stat st {};
  EXPECT_EQ(::lstat((path + ".tmp").c_str(), &st), -1) << "the temporary is not left behind";
  std::filesystem::remove_all(dir);
}

// Issue 30 C4/H1: a snapshot path that is not a regular file is neither read (a FIFO blocked
// startup in open(); /dev/zero was read until bad_alloc) nor replaced by the next snapshot
// (as root, rename() would put a regular file where /dev/zero was).
TEST(SnapshotFile, AFifoAtThePathIsRefusedWithoutBlockingOrReplacingIt) {
  const std::string dir = tempDir(), path = dir + "/snap.fifo";
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  auto done = std::make_shared<std::promise<LoadResult>>();
  std::future<LoadResult> result = done->get_future();
  std::thread([done, path] {
    Snapshot back;
    done->set_value(loadSnapshotFile(path, &back));
  }).detach();
  if (result.wait_for(std::chrono::seconds(10)) != std::future_status::ready) {
    ADD_FAILURE() << "loadSnapshotFile blocked on a FIFO for 10 s";
    // Unblock it: a writer end opened and closed lets the blocked open() return and read EOF.
    const int w = ::open(path.c_str(), O_WRONLY | O_NONBLOCK);
    if (w >= 0) ::close(w);
  }
  const LoadResult r = result.get();
  EXPECT_EQ(r.outcome, LoadOutcome::kUnreadable) << r.message;
  EXPECT_NE(r.message.find("snapshot '" + path + "' is a FIFO, not a regular file"), std::string::npos)
      << r.message;
  const std::string error = writeFileAtomically(path, "bytes").message;
  EXPECT_NE(error.find("'" + path + "' is a FIFO, not a regular file"), std::string::npos) << error;
  struct stat st {};
  ASSERT_EQ(::lstat(path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode)) << "the FIFO was replaced";
  EXPECT_EQ(::lstat((path + ".tmp").c_str(), &st), -1) << "no temporary left behind";
  std::filesystem::remove_all(dir);
}

// Issue 30 C4: a 2 GB sparse snapshot was read whole (2.17 GB RSS, 6 s) before it was refused.
TEST(SnapshotFile, AFileAboveTheBoundIsSetAsideUnread) {
  const std::string dir = tempDir(), path = dir + "/snap.bin";
  writeFile(path, "x");
  std::filesystem::resize_file(path, (uint64_t(2) << 20) + 1);  // sparse
  Snapshot back;
  const LoadResult r = loadSnapshotFile(path, &back, uint64_t(2) << 20);
  ASSERT_EQ(r.outcome, LoadOutcome::kSetAside) << r.message;
  EXPECT_NE(r.message.find("snapshot '" + path +
                           "' is 2097153 bytes, above persist.max_snapshot_mb = 2 MB; not read"),
            std::string::npos)
      << r.message;
  EXPECT_FALSE(exists(path));
  EXPECT_EQ(std::filesystem::file_size(r.set_aside_path), (uint64_t(2) << 20) + 1);
  // At the bound it is read (and here found corrupt: its bytes are no snapshot).
  writeFile(path, std::string(1024, 'x'));
  EXPECT_EQ(loadSnapshotFile(path, &back, 1024).outcome, LoadOutcome::kSetAside);
  EXPECT_NE(loadSnapshotFile(path + ".absent", &back, 1024).message.find("no snapshot"), std::string::npos);
  std::filesystem::remove_all(dir);
}

TEST(Snapshot, LastLayerTimeIsOnTheLayerGrid) {
  ForecastFrame f;
  f.stamp = 1.26;
  f.dt = 0.5;
  f.steps.resize(3);
  for (uint32_t j = 0; j < 3; ++j) f.steps[j].j = j;
  EXPECT_DOUBLE_EQ(lastLayerTime(f, 0.5), 2.5);  // 1.26 + 1.0 = 2.26 -> key 5 -> 2.5
  EXPECT_DOUBLE_EQ(lastLayerTime(f, 0.25), 2.25);
}
