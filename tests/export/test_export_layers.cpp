// Multi-layer export, auto-export options and retention.

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <thread>

#include "occ4d/export/export.hpp"
#include "synthetic_layer.hpp"

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

class ExportLayers : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = fs::temp_directory_path() / ("occ4d_test_layers_" + std::to_string(::getpid()));
    fs::remove_all(base_);
    root_ = base_ / "exports";
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(base_); }
  fs::path base_, root_;
};

TEST_F(ExportLayers, EveryLayerInEveryFormatReadsBack) {
  std::vector<KeyedLayer> layers;
  for (int k = 0; k < 3; ++k)
    layers.push_back({k + 2, 0.5 * (k + 2), testing::syntheticLayer(0.5 * (k + 2), unsigned(k))});
  std::vector<std::string> written;
  std::string err;
  err = exportLayers(root_.string(), "run7/", layers,
                     {ExportFormat::kPcdBinary, ExportFormat::kOt, ExportFormat::kBt}, &written)
            .message;
  ASSERT_TRUE(err.empty()) << err;
  ASSERT_EQ(written.size(), 9u);
  EXPECT_EQ(written[0], (fs::canonical(root_) / "run7" / "layer_+2_t1.000s.pcd").string());
  for (size_t i = 0; i < layers.size(); ++i) {
    const auto pcd = readPcd(written[3 * i]);
    ASSERT_TRUE(pcd.ok()) << pcd.status().message;
    EXPECT_EQ(pcd->points.size(), layers[i].cloud.points.size());
    EXPECT_EQ(pcd->points.back().t, layers[i].cloud.points.back().t);
    const auto ot = readOt(written[3 * i + 1]);
    ASSERT_TRUE(ot.ok()) << ot.status().message;
    EXPECT_EQ(ot->points.size(), layers[i].cloud.points.size());
    err = readBt(written[3 * i + 2]).status().message;
    EXPECT_TRUE(err.empty()) << err;
  }
}

// Issue 14 defect 1: the encodings of one format shared one file name and the last one won.
TEST_F(ExportLayers, EveryEncodingGetsItsOwnFile) {
  std::vector<KeyedLayer> layers{{3, 1.5, testing::syntheticLayer(1.5)}};
  const std::vector<ExportFormat> formats{
      ExportFormat::kPcdAscii, ExportFormat::kPcdBinary, ExportFormat::kPcdBinaryCompressed,
      ExportFormat::kPlyAscii, ExportFormat::kPlyBinary, ExportFormat::kPcdBinary};
  std::vector<std::string> written;
  std::string err;
  err = exportLayers(root_.string(), "", layers, formats, &written).message;
  ASSERT_TRUE(err.empty()) << err;
  ASSERT_EQ(written.size(), 5u);  // the repeated pcd_binary is written once
  const std::set<std::string> distinct(written.begin(), written.end());
  EXPECT_EQ(distinct.size(), 5u);
  const char* data_lines[] = {"DATA ascii", "DATA binary\n", "DATA binary_compressed"};
  for (size_t i = 0; i < 3; ++i) {
    ASSERT_TRUE(fs::exists(written[i])) << written[i];
    std::ifstream in(written[i], std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(bytes.find(data_lines[i]), std::string::npos) << written[i] << " is not " << data_lines[i];
    const auto back = readPcd(written[i]);
    ASSERT_TRUE(back.ok()) << back.status().message;
    EXPECT_EQ(back->points.size(), layers[0].cloud.points.size());
  }
  for (size_t i = 3; i < 5; ++i) {
    std::ifstream in(written[i], std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_NE(bytes.find(i == 3 ? "format ascii" : "format binary_little_endian"), std::string::npos)
        << written[i];
  }
  size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(root_)) ++files;
  EXPECT_EQ(files, 5u);
}

TEST_F(ExportLayers, PrefixCannotEscapeAndFailuresSayWhich) {
  std::vector<KeyedLayer> layers{{0, 0.0, testing::syntheticLayer(0.0)}};
  std::vector<std::string> written;
  std::string err;
  err = exportLayers(root_.string(), "../", layers, {ExportFormat::kPcdBinary}, &written).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find(".."), std::string::npos) << err;
  err = exportLayers(root_.string(), "/tmp/", layers, {ExportFormat::kPcdBinary}, &written).message;
  EXPECT_FALSE(err.empty());
  err = exportLayers(root_.string(), "", layers, {}, &written).message;
  EXPECT_FALSE(err.empty());
  layers.push_back({1, 0.5, testing::syntheticLayer(0.5)});
  layers[1].cloud.points[3].probability = 2.f;
  err = exportLayers(root_.string(), "", layers, {ExportFormat::kPlyBinary}, &written).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("layer 1 as ply_binary"), std::string::npos) << err;
  EXPECT_EQ(written.size(), 1u);                             // the good layer before it was written
  EXPECT_FALSE(fs::exists(base_ / "layer_+0_t0.000s.pcd"));  // nothing landed outside
}

TEST(AutoExportOptions, DefaultsAreValidAndOff) {
  AutoExportOptions o;
  std::string err;
  EXPECT_FALSE(o.enabled);
  err = validateAutoExportOptions(o).message;
  EXPECT_TRUE(err.empty()) << err;
  o.period_s = 0.1;
  err = validateAutoExportOptions(o).message;
  EXPECT_FALSE(err.empty());
  o = {};
  o.formats = {"pcd", "las"};
  err = validateAutoExportOptions(o).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("'las'"), std::string::npos) << err;
  o = {};
  o.frame = "map";
  err = validateAutoExportOptions(o).message;
  EXPECT_FALSE(err.empty());
  o = {};
  o.subdir = "../x";
  err = validateAutoExportOptions(o).message;
  EXPECT_FALSE(err.empty());
  o = {};
  o.formats.clear();
  err = validateAutoExportOptions(o).message;
  EXPECT_FALSE(err.empty());
}

TEST_F(ExportLayers, PruneKeepsTheNewestRuns) {
  for (const char* run : {"20261213T120000Z", "20261213T120030Z", "20261213T120100Z", "20261213T120130Z"}) {
    fs::create_directories(root_ / "auto" / run);
    std::ofstream(root_ / "auto" / run / "layer_+0_t0.000s.pcd") << "x";
  }
  fs::create_directories(base_ / "precious");
  std::ofstream(base_ / "precious" / "keep.txt") << "keep";
  fs::create_directory_symlink(base_ / "precious", root_ / "auto" / "00000000_link");  // sorts oldest
  const StatusOr<int> removed = pruneOldExports(root_.string(), "auto", 2);
  ASSERT_TRUE(removed.ok()) << removed.status().message;
  EXPECT_EQ(*removed, 3);
  EXPECT_FALSE(fs::exists(root_ / "auto" / "20261213T120000Z"));
  EXPECT_FALSE(fs::exists(root_ / "auto" / "20261213T120030Z"));
  EXPECT_TRUE(fs::exists(root_ / "auto" / "20261213T120100Z"));
  EXPECT_TRUE(fs::exists(root_ / "auto" / "20261213T120130Z"));
  EXPECT_TRUE(fs::exists(base_ / "precious" / "keep.txt")) << "a link's target must survive";
  EXPECT_EQ(pruneOldExports(root_.string(), "auto", 0).value(), 0);
  EXPECT_EQ(pruneOldExports(root_.string(), "never_written", 2).value(), 0);
  EXPECT_FALSE(pruneOldExports(root_.string(), "../", 2).ok());
}

// Issue 30 S3: the export directory (and a sub-directory of a prefix) swapped for a symlink to a
// directory outside while exports run. Names were resolved by path and then opened by path again,
// so a swap between the two (or a link in place when the root was resolved) let a file out of
// export_dir. Now the root is opened with O_NOFOLLOW and every step below it goes through a
// directory descriptor: an export may be refused while the link is in place, but no file lands
// outside.
TEST_F(ExportLayers, SwappingDirectoriesForSymlinksLetsNoFileOut) {
  const fs::path outside = base_ / "outside";
  fs::create_directories(outside);
  fs::create_directories(root_ / "run");
  const fs::path real_root = base_ / "exports.real", real_run = root_ / "run.real";
  std::atomic<bool> stop{false};
  std::atomic<uint64_t> swaps{0};
  std::thread swapper([&] {
    std::error_code ec;
    while (!stop) {
      // The export directory itself, then the prefix's sub-directory, each for a moment a link.
      fs::rename(root_, real_root, ec);
      fs::create_directory_symlink(outside, root_, ec);
      std::this_thread::yield();
      fs::remove(root_, ec);
      fs::rename(real_root, root_, ec);
      fs::rename(root_ / "run", real_run, ec);
      fs::create_directory_symlink(outside, root_ / "run", ec);
      std::this_thread::yield();
      fs::remove(root_ / "run", ec);
      fs::rename(real_run, root_ / "run", ec);
      ++swaps;
      std::this_thread::sleep_for(std::chrono::microseconds(300));  // exports get through meanwhile
    }
  });
  const std::vector<KeyedLayer> layers = {{1, 0.5, testing::syntheticLayer(0.5, 1u)}};
  int written_ok = 0, refused = 0;
  std::string thrown;
  try {
    // Until many exports got through between many swaps (the old code let files out within a
    // few hundred tries), or 60 s.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    for (int i = 0; (written_ok < 300 || swaps < 300) && std::chrono::steady_clock::now() < deadline; ++i) {
      std::vector<std::string> written;
      const Status st =
          exportLayers(root_.string(), i % 2 ? "run/" : "", layers, {ExportFormat::kPcdBinary}, &written);
      (st.ok() ? written_ok : refused)++;
    }
  } catch (const std::exception& e) {
    thrown = e.what();
  }
  stop = true;
  swapper.join();
  std::vector<std::string> escaped;
  std::error_code ec;
  for (const auto& e : fs::recursive_directory_iterator(outside, ec)) escaped.push_back(e.path().string());
  std::printf("exports during %llu swaps: %d written, %d refused, %zu files outside\n",
              static_cast<unsigned long long>(swaps.load()), written_ok, refused, escaped.size());
  EXPECT_TRUE(escaped.empty()) << escaped.size() << " files escaped the export directory, e.g. "
                               << escaped.front();
  EXPECT_GT(written_ok, 0) << "no export got through between the swaps";
  EXPECT_EQ(thrown, "") << "an export threw instead of refusing";
}

}  // namespace
}  // namespace occ4d::exporter
