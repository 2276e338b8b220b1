// resolveExportPath: a client-chosen name never leads outside the export directory.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "occ4d/export/export.hpp"

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

class ExportPath : public ::testing::Test {
 protected:
  void SetUp() override {
    base_ = fs::temp_directory_path() / ("occ4d_test_path_" + std::to_string(::getpid()));
    fs::remove_all(base_);
    root_ = base_ / "exports";
    outside_ = base_ / "outside";
    fs::create_directories(root_ / "run1");
    fs::create_directories(outside_);
  }
  void TearDown() override { fs::remove_all(base_); }
  StatusOr<std::string> resolve(const std::string& name) {
    StatusOr<std::string> r = resolveExportPath(root_.string(), name);
    if (!r.ok()) err_ = r.status().message;
    return r;
  }
  fs::path base_, root_, outside_;
  std::string err_;
};

TEST_F(ExportPath, AcceptsPlainAndNestedNames) {
  auto p = resolve("layer.pcd");
  ASSERT_TRUE(p.ok()) << err_;
  EXPECT_EQ(*p, (fs::canonical(root_) / "layer.pcd").string());
  p = resolve("run1/layer_+3.ot");
  ASSERT_TRUE(p.ok()) << err_;
  EXPECT_EQ(*p, (fs::canonical(root_) / "run1" / "layer_+3.ot").string());
  p = resolve("./run1/./x.bt");
  ASSERT_TRUE(p.ok()) << err_;
  EXPECT_EQ(*p, (fs::canonical(root_) / "run1" / "x.bt").string());
  // A directory that does not exist yet is fine: nothing on disk can redirect it.
  EXPECT_TRUE(resolve("new/sub/x.pcd").ok()) << err_;
}

TEST_F(ExportPath, RefusesAbsoluteAndDotDot) {
  EXPECT_FALSE(resolve("/etc/passwd").ok());
  EXPECT_NE(err_.find("absolute"), std::string::npos) << err_;
  EXPECT_FALSE(resolve((root_ / "x.pcd").string()).ok());  // absolute even if inside
  EXPECT_FALSE(resolve("../outside/x.pcd").ok());
  EXPECT_NE(err_.find(".."), std::string::npos) << err_;
  EXPECT_FALSE(resolve("run1/../../outside/x.pcd").ok());
  EXPECT_FALSE(resolve("run1/..").ok());
  EXPECT_FALSE(resolve("").ok());
  EXPECT_FALSE(resolve(".").ok());
  EXPECT_FALSE(resolve("run1").ok());  // an existing directory is not a file
  EXPECT_FALSE(resolve(std::string("a\0b", 3)).ok());
}

TEST_F(ExportPath, RefusesSymlinkEscapes) {
  fs::create_directory_symlink(outside_, root_ / "link_dir");
  EXPECT_FALSE(resolve("link_dir/x.pcd").ok());
  EXPECT_NE(err_.find("outside"), std::string::npos) << err_;
  std::ofstream(outside_ / "victim.txt") << "keep";
  fs::create_symlink(outside_ / "victim.txt", root_ / "run1" / "innocent.pcd");
  EXPECT_FALSE(resolve("run1/innocent.pcd").ok());
  // A link that stays inside is fine.
  fs::create_directory_symlink(root_ / "run1", root_ / "latest");
  auto p = resolve("latest/x.pcd");
  ASSERT_TRUE(p.ok()) << err_;
  EXPECT_EQ(*p, (fs::canonical(root_) / "run1" / "x.pcd").string());
}

TEST_F(ExportPath, ExportDirectoryMustExist) {
  err_ = resolveExportPath((base_ / "nope").string(), "x.pcd").status().message;
  EXPECT_FALSE(err_.empty());
  EXPECT_NE(err_.find("does not exist"), std::string::npos) << err_;
  err_ = resolveExportPath("", "x.pcd").status().message;
  EXPECT_FALSE(err_.empty());
}

TEST_F(ExportPath, ExportDirectoryGivenThroughASymlinkStillWorks) {
  fs::create_directory_symlink(root_, base_ / "exports_link");
  auto p = resolveExportPath((base_ / "exports_link").string(), "x.pcd");
  ASSERT_TRUE(p.ok()) << p.status().message;
  EXPECT_EQ(*p, (fs::canonical(root_) / "x.pcd").string());
}

}  // namespace
}  // namespace occ4d::exporter

namespace occ4d::exporter {
namespace {

// Issue 30 S2 (hostile corpus): export temporaries were named "<file>.tmp.<pid>.<n>", which
// anyone who can write the export directory can predict, and a symlink planted there was
// followed: the export overwrote its target (and the rename then put the link in the file's
// place). Links planted at every name of that scheme must leave the target untouched.
TEST(ExportTemporaries, LinksPlantedAtPredictableNamesAreNotWrittenThrough) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("occ4d_test_tmp_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path victim = dir / "victim";
  std::ofstream(victim) << "precious";
  LayerCloud cloud;
  cloud.resolution = 0.2;
  cloud.points.push_back(LayerPoint{1.1f, 2.1f, 0.1f, 1, 0.9f, 0, 0, 0, 0.5f});
  for (const ExportFormat f : {ExportFormat::kPcdBinary, ExportFormat::kPcdAscii, ExportFormat::kPlyBinary,
                               ExportFormat::kBt, ExportFormat::kOt}) {
    const fs::path target =
        dir / ("layer_" + std::string(exportFormatName(f)) + std::string(exportFormatExtension(f)));
    for (int n = 0; n < 64; ++n)
      fs::create_symlink(victim,
                         target.string() + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(n));
    const Status st = writeLayer(cloud, target.string(), f);
    EXPECT_TRUE(st.ok()) << exportFormatName(f) << ": " << st.message;
    std::ifstream in(victim);
    const std::string content((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    EXPECT_EQ(content.substr(0, 16), "precious") << exportFormatName(f) << " wrote through a planted link";
    EXPECT_FALSE(fs::is_symlink(target)) << exportFormatName(f) << ": the target is a planted link";
    EXPECT_TRUE(fs::is_regular_file(target)) << exportFormatName(f);
    std::ofstream(victim, std::ios::trunc) << "precious";
  }
  // Nothing but the layers, the victim and the planted links is left behind (no temporaries).
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    EXPECT_TRUE(name == "victim" || name.rfind("layer_", 0) == 0) << "left behind: " << name;
    if (name.rfind("layer_", 0) == 0 && name.find(".tmp.") == std::string::npos) {
      EXPECT_TRUE(e.is_regular_file() && !e.is_symlink()) << name;
    }
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace occ4d::exporter
