// PCL's own command-line tools open what we export: pcl_pcd2ply converts our PCD (every
// encoding) into a PLY with all nine fields, and pcl_ply2pcd takes our PLY (binary and ascii)
// back to PCD.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "occ4d/export/export.hpp"
#include "synthetic_layer.hpp"

#ifndef OCC4D_PCL_PCD2PLY
#error "CMake passes the path of pcl_pcd2ply"
#endif

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

int run(const std::string& cmd) {
  const int rc = std::system((cmd + " > /dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string header(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::string line, out;
  while (std::getline(f, line)) {
    out += line + "\n";
    if (line == "end_header" || line.rfind("DATA", 0) == 0) break;
  }
  return out;
}

std::string tool(const char* configured) {
  const std::string path = configured;
  // Fail, not skip: a machine without pcl-tools cannot prove the files open in PCL's tools.
  if (path.empty() || path.find("NOTFOUND") != std::string::npos || !fs::exists(path))
    ADD_FAILURE() << "PCL command-line tools not found; install them with tools/setup-debian.sh (pcl-tools)";
  return path;
}

class PclTools : public ::testing::TestWithParam<PcdEncoding> {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("occ4d_test_pcltools_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_P(PclTools, Pcd2PlyKeepsEveryField) {
  const std::string pcd2ply = tool(OCC4D_PCL_PCD2PLY);
  ASSERT_FALSE(HasFailure());
  const LayerCloud cloud = testing::syntheticLayer(1.0, 21);
  std::string err;
  const fs::path pcd = dir_ / "layer.pcd", ply = dir_ / "converted.ply";
  err = writePcd(cloud, pcd.string(), GetParam()).message;
  ASSERT_TRUE(err.empty()) << err;
  // -format 1: binary PLY, so values come back bit-exact (the tool's ascii output has 7 digits).
  ASSERT_EQ(run("'" + pcd2ply + "' -format 1 -use_camera 0 '" + pcd.string() + "' '" + ply.string() + "'"),
            0);
  const std::string h = header(ply);
  for (const char* prop : {"property float x", "property float y", "property float z", "property uint label",
                           "property float probability", "property float flow_x", "property float flow_y",
                           "property float flow_z", "property float t"})
    EXPECT_NE(h.find(prop), std::string::npos) << prop << " missing in\n" << h;
  const auto back = readPly(ply.string());
  ASSERT_TRUE(back.ok()) << back.status().message;
  ASSERT_EQ(back->points.size(), cloud.points.size());
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const LayerPoint &p = cloud.points[i], &q = back->points[i];
    ASSERT_EQ(p.label, q.label) << i;
    ASSERT_EQ(p.x, q.x) << i;
    ASSERT_EQ(p.y, q.y) << i;
    ASSERT_EQ(p.z, q.z) << i;
    ASSERT_EQ(p.probability, q.probability) << i;
    ASSERT_EQ(p.flow_x, q.flow_x) << i;
    ASSERT_EQ(p.flow_y, q.flow_y) << i;
    ASSERT_EQ(p.flow_z, q.flow_z) << i;
    ASSERT_EQ(p.t, q.t) << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Encodings, PclTools,
                         ::testing::Values(PcdEncoding::kAscii, PcdEncoding::kBinary,
                                           PcdEncoding::kBinaryCompressed));

// Both PLY encodings: binary comes back bit-exact, ascii within its 6 significant digits.
TEST_F(PclTools, Ply2PcdReadsOurPly) {
  const std::string ply2pcd = tool(OCC4D_PCL_PLY2PCD);
  ASSERT_FALSE(HasFailure());
  const LayerCloud cloud = testing::syntheticLayer(3.0, 4);
  for (const PlyEncoding encoding : {PlyEncoding::kBinary, PlyEncoding::kAscii}) {
    SCOPED_TRACE(encoding == PlyEncoding::kAscii ? "ascii PLY" : "binary PLY");
    std::string err;
    const fs::path ply = dir_ / "layer.ply", pcd = dir_ / "converted.pcd";
    err = writePly(cloud, ply.string(), encoding).message;
    ASSERT_TRUE(err.empty()) << err;
    ASSERT_EQ(run("'" + ply2pcd + "' -format 1 '" + ply.string() + "' '" + pcd.string() + "'"), 0);
    const auto back = readPcd(pcd.string());
    ASSERT_TRUE(back.ok()) << back.status().message;
    ASSERT_EQ(back->points.size(), cloud.points.size());
    const auto tol = [&](float v) {
      return encoding == PlyEncoding::kAscii ? 1e-5 * std::max(1.0f, std::abs(v)) : 0.0;
    };
    for (size_t i = 0; i < cloud.points.size(); ++i) {
      const LayerPoint &p = cloud.points[i], &q = back->points[i];
      ASSERT_EQ(p.label, q.label) << i;
      ASSERT_NEAR(p.x, q.x, tol(p.x)) << i;
      ASSERT_NEAR(p.y, q.y, tol(p.y)) << i;
      ASSERT_NEAR(p.z, q.z, tol(p.z)) << i;
      ASSERT_NEAR(p.probability, q.probability, tol(p.probability)) << i;
      ASSERT_NEAR(p.flow_x, q.flow_x, tol(p.flow_x)) << i;
      ASSERT_NEAR(p.flow_y, q.flow_y, tol(p.flow_y)) << i;
      ASSERT_NEAR(p.flow_z, q.flow_z, tol(p.flow_z)) << i;
      ASSERT_NEAR(p.t, q.t, tol(p.t)) << i;
    }
  }
}

}  // namespace
}  // namespace occ4d::exporter
