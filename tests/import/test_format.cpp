// The sequence format's additions for real data: the observed mask of an observation and the
// recorded per-frame timestamps round-trip, reach the ObservedFrame, are checked on reading, and
// sets without them (every simulated set) keep today's meaning.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "occ4d/sim/npy.hpp"
#include "occ4d/sim/sequence.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using namespace occ4d::sim;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("occ4d_test_import_fmt_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

SequenceData smallSequence() {
  SequenceParams p;
  p.future = 1;
  p.history = 1;
  return generateSequence(p, 3, 0);
}

}  // namespace

TEST(ImportFormat, ObservedMaskAndTimestampsRoundTripIntoObservedFrames) {
  SequenceData s = smallSequence();
  const size_t bytes = size_t((s.grid.numVoxels() + 7) / 8);
  for (ObservedData& o : s.observed) {
    o.observed_mask.assign(bytes, 0);
    // Cells 0, 9 and the last cell observed, plus every listed voxel.
    for (uint32_t i : {0u, 9u, uint32_t(s.grid.numVoxels() - 1)})
      o.observed_mask[i >> 3] |= uint8_t(1u << (i & 7u));
    for (const ObservedVoxel& v : o.voxels) o.observed_mask[v.index >> 3] |= uint8_t(1u << (v.index & 7u));
  }
  for (FrameData& f : s.frames) {
    f.stamp = f.t * 0.47;
    f.timestamp_us = 1531884156948944 + int64_t(f.t) * 470000;
  }
  const fs::path dir = tempDir("mask");
  std::string why;
  why = writeSequence(s, (dir / s.name).string()).message;
  ASSERT_TRUE(why.empty()) << why;
  SequenceData r;
  r = readSequence((dir / s.name).string()).value();
  ASSERT_EQ(r.observed.size(), s.observed.size());
  for (size_t i = 0; i < s.observed.size(); ++i)
    EXPECT_EQ(r.observed[i].observed_mask, s.observed[i].observed_mask);
  ASSERT_EQ(r.frames.size(), s.frames.size());
  for (size_t i = 0; i < s.frames.size(); ++i) {
    EXPECT_DOUBLE_EQ(r.frames[i].stamp, s.frames[i].stamp);
    ASSERT_TRUE(r.frames[i].timestamp_us.has_value());
    EXPECT_EQ(*r.frames[i].timestamp_us, *s.frames[i].timestamp_us);
  }
  const ObservedFrame past = toObservedFrame(r, -1);
  EXPECT_DOUBLE_EQ(past.stamp, -0.47);
  ASSERT_FALSE(past.occupancy.coversWholeGrid());
  EXPECT_EQ(past.occupancy.observed_mask.size(), bytes);
  EXPECT_TRUE(past.occupancy.observed(0));
  EXPECT_TRUE(past.occupancy.observed(9));
  EXPECT_FALSE(past.occupancy.observed(1));
  EXPECT_TRUE(past.occupancy.observed(uint32_t(s.grid.numVoxels() - 1)));
  fs::remove_all(dir);
}

TEST(ImportFormat, SetsWithoutMaskOrTimestampsKeepTodaysMeaning) {
  const SequenceData s = smallSequence();
  const fs::path dir = tempDir("old");
  std::string why;
  why = writeSequence(s, (dir / s.name).string()).message;
  ASSERT_TRUE(why.empty()) << why;
  // An older manifest: no stamps at all.
  const fs::path m = dir / s.name / "manifest.json";
  nlohmann::json j = nlohmann::json::parse(std::ifstream(m));
  for (auto& f : j["frames"]) f.erase("stamp");
  std::ofstream(m) << j.dump(1);
  SequenceData r;
  r = readSequence((dir / s.name).string()).value();
  for (const FrameData& f : r.frames) {
    EXPECT_DOUBLE_EQ(f.stamp, f.t * r.dt);
    EXPECT_FALSE(f.timestamp_us.has_value());
  }
  for (const ObservedData& o : r.observed) EXPECT_TRUE(o.observed_mask.empty());
  const ObservedFrame f = toObservedFrame(r, 0);
  EXPECT_TRUE(f.occupancy.coversWholeGrid());
  EXPECT_DOUBLE_EQ(f.stamp, 0.0);
  EXPECT_DOUBLE_EQ(toObservedFrame(r, -1).stamp, -r.dt);
  fs::remove_all(dir);
}

TEST(ImportFormat, BadMaskSizeOrStampsAreRefusedWithTheFileNamed) {
  SequenceData s = smallSequence();
  const fs::path dir = tempDir("bad");
  std::string why;
  // The writer refuses a mask of the wrong size.
  s.observed[0].observed_mask.assign(5, 0xff);
  why = writeSequence(s, (dir / "w").string()).message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("observed mask"), std::string::npos) << why;
  s.observed[0].observed_mask.clear();
  why = writeSequence(s, (dir / s.name).string()).message;
  ASSERT_TRUE(why.empty()) << why;
  // A hand-made observation file with a short mask.
  const fs::path obs = dir / s.name / "observed_00.npz";
  {
    std::map<std::string, npy::Array> z;
    z = npy::readNpz(obs.string()).value();
    npy::NpzWriter w;
    for (const auto& [k, a] : z) w.add(k, npy::toNpy(a.descr, a.shape, a.data.data(), a.data.size()));
    w.add("observed_mask", npy::toNpy(std::vector<uint8_t>(7, 0xff), {7}));
    why = w.write(obs.string()).message;
    ASSERT_TRUE(why.empty()) << why;
  }
  SequenceData r;
  why = readSequence((dir / s.name).string()).status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("observed_00.npz"), std::string::npos) << why;
  EXPECT_NE(why.find("observed_mask"), std::string::npos) << why;
  // Stamps that go backwards.
  why = writeSequence(s, (dir / s.name).string()).message;
  ASSERT_TRUE(why.empty()) << why;
  const fs::path m = dir / s.name / "manifest.json";
  nlohmann::json j = nlohmann::json::parse(std::ifstream(m));
  j["frames"][1]["stamp"] = -5.0;
  std::ofstream(m) << j.dump(1);
  why = readSequence((dir / s.name).string()).status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("stamps must increase"), std::string::npos) << why;
  EXPECT_NE(why.find("manifest.json"), std::string::npos) << why;
  fs::remove_all(dir);
}
