// PCD (three encodings) and PLY (two) round trips through PCL with every field compared.

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "occ4d/export/export.hpp"
#include "synthetic_layer.hpp"

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

fs::path tempDir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("occ4d_test_export_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

enum class Precision { kExact, kAscii9Digits, kAscii6Digits };

// Binary is bit-exact; ascii PCD carries 9 significant digits (within an ULP or two); PCL's
// ascii PLY writer prints floats with the stream's default 6 digits whatever precision it is
// given, so ascii PLY is good to a relative 1e-6 (docs/EXPORT.md says so).
void expectSameCloud(const LayerCloud& a, const LayerCloud& b, Precision precision) {
  const bool exact = precision == Precision::kExact;
  ASSERT_EQ(a.points.size(), b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    const LayerPoint &p = a.points[i], &q = b.points[i];
    SCOPED_TRACE("point " + std::to_string(i));
    EXPECT_EQ(p.label, q.label);
    if (exact) {
      EXPECT_EQ(p.x, q.x);
      EXPECT_EQ(p.y, q.y);
      EXPECT_EQ(p.z, q.z);
      EXPECT_EQ(p.probability, q.probability);
      EXPECT_EQ(p.flow_x, q.flow_x);
      EXPECT_EQ(p.flow_y, q.flow_y);
      EXPECT_EQ(p.flow_z, q.flow_z);
      EXPECT_EQ(p.t, q.t);
    } else if (precision == Precision::kAscii6Digits) {
      auto near6 = [](float u, float v) { return std::abs(u - v) <= 1e-6f * std::max(1.f, std::abs(u)); };
      EXPECT_PRED2(near6, p.x, q.x);
      EXPECT_PRED2(near6, p.y, q.y);
      EXPECT_PRED2(near6, p.z, q.z);
      EXPECT_PRED2(near6, p.probability, q.probability);
      EXPECT_PRED2(near6, p.flow_x, q.flow_x);
      EXPECT_PRED2(near6, p.flow_y, q.flow_y);
      EXPECT_PRED2(near6, p.flow_z, q.flow_z);
      EXPECT_PRED2(near6, p.t, q.t);
    } else {
      EXPECT_FLOAT_EQ(p.x, q.x);
      EXPECT_FLOAT_EQ(p.y, q.y);
      EXPECT_FLOAT_EQ(p.z, q.z);
      EXPECT_FLOAT_EQ(p.probability, q.probability);
      EXPECT_FLOAT_EQ(p.flow_x, q.flow_x);
      EXPECT_FLOAT_EQ(p.flow_y, q.flow_y);
      EXPECT_FLOAT_EQ(p.flow_z, q.flow_z);
      EXPECT_FLOAT_EQ(p.t, q.t);
    }
    if (::testing::Test::HasFailure()) return;  // one broken point is enough to read
  }
}

// Text up to and including PCD's DATA line or PLY's end_header.
std::string headerOf(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::string line, out;
  while (std::getline(f, line)) {
    out += line + "\n";
    if (line == "end_header" || line.rfind("DATA", 0) == 0) break;
  }
  return out;
}

class PcdRoundTrip : public ::testing::TestWithParam<PcdEncoding> {};

TEST_P(PcdRoundTrip, EveryFieldSurvives) {
  const LayerCloud cloud = testing::syntheticLayer();
  const fs::path dir = tempDir("pcd");
  const fs::path file = dir / "layer.pcd";
  std::string err;
  err = writePcd(cloud, file.string(), GetParam()).message;
  ASSERT_TRUE(err.empty()) << err;
  const std::string header = headerOf(file);
  EXPECT_NE(header.find("FIELDS x y z label probability flow_x flow_y flow_z t"), std::string::npos)
      << header;
  EXPECT_NE(header.find("POINTS " + std::to_string(cloud.points.size())), std::string::npos) << header;
  const char* data = GetParam() == PcdEncoding::kAscii    ? "DATA ascii"
                     : GetParam() == PcdEncoding::kBinary ? "DATA binary\n"
                                                          : "DATA binary_compressed";
  EXPECT_NE(header.find(data), std::string::npos) << header;

  const auto back = readPcd(file.string());
  ASSERT_TRUE(back.ok()) << back.status().message;
  expectSameCloud(cloud, *back,
                  GetParam() == PcdEncoding::kAscii ? Precision::kAscii9Digits : Precision::kExact);
  EXPECT_NEAR(back->resolution, cloud.resolution, 1e-6);
  fs::remove_all(dir);
}

TEST_P(PcdRoundTrip, InMemoryEncodingReadsBackTheSame) {
  const LayerCloud cloud = testing::syntheticLayer(2.0, 3);
  const fs::path dir = tempDir("pcdmem");
  const auto bytes = encodePcd(cloud, GetParam());
  ASSERT_TRUE(bytes.ok()) << bytes.status().message;
  const fs::path file = dir / "mem.pcd";
  std::ofstream(file, std::ios::binary) << *bytes;
  const auto back = readPcd(file.string());
  ASSERT_TRUE(back.ok()) << back.status().message;
  expectSameCloud(cloud, *back,
                  GetParam() == PcdEncoding::kAscii ? Precision::kAscii9Digits : Precision::kExact);
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Encodings, PcdRoundTrip,
                         ::testing::Values(PcdEncoding::kAscii, PcdEncoding::kBinary,
                                           PcdEncoding::kBinaryCompressed));

class PlyRoundTrip : public ::testing::TestWithParam<PlyEncoding> {};

TEST_P(PlyRoundTrip, EveryFieldSurvives) {
  const LayerCloud cloud = testing::syntheticLayer(0.5, 11);
  const fs::path dir = tempDir("ply");
  const fs::path file = dir / "layer.ply";
  std::string err;
  err = writePly(cloud, file.string(), GetParam()).message;
  ASSERT_TRUE(err.empty()) << err;
  const std::string header = headerOf(file);
  // scalar_<name>: the only properties CloudCompare's batch mode loads as scalar fields.
  for (const char* prop :
       {"property float x\n", "property float y\n", "property float z\n", "property uint scalar_label\n",
        "property float scalar_probability\n", "property float scalar_flow_x\n",
        "property float scalar_flow_y\n", "property float scalar_flow_z\n", "property float scalar_t\n"})
    EXPECT_NE(header.find(prop), std::string::npos) << prop << " missing in\n" << header;
  EXPECT_NE(header.find("element vertex " + std::to_string(cloud.points.size())), std::string::npos);
  const auto back = readPly(file.string());
  ASSERT_TRUE(back.ok()) << back.status().message;
  expectSameCloud(cloud, *back,
                  GetParam() == PlyEncoding::kBinary ? Precision::kExact : Precision::kAscii6Digits);
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Encodings, PlyRoundTrip,
                         ::testing::Values(PlyEncoding::kAscii, PlyEncoding::kBinary));

TEST(PcdExport, EmptyLayerRoundTrips) {
  LayerCloud empty;
  const fs::path dir = tempDir("empty");
  std::string err;
  for (auto enc : {PcdEncoding::kAscii, PcdEncoding::kBinary, PcdEncoding::kBinaryCompressed}) {
    const fs::path file = dir / ("e" + std::to_string(int(enc)) + ".pcd");
    err = writePcd(empty, file.string(), enc).message;
    ASSERT_TRUE(err.empty()) << err;
    const auto back = readPcd(file.string());
    ASSERT_TRUE(back.ok()) << back.status().message;
    EXPECT_TRUE(back->points.empty());
  }
  fs::remove_all(dir);
}

TEST(PcdExport, BadInputIsRefusedWithAReasonAndNoFile) {
  const fs::path dir = tempDir("bad");
  const fs::path file = dir / "bad.pcd";
  std::string err;
  LayerCloud c = testing::syntheticLayer();
  c.points[5].x = std::nanf("");
  err = writePcd(c, file.string(), PcdEncoding::kBinary).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("point 5"), std::string::npos) << err;
  c = testing::syntheticLayer();
  c.points[2].probability = 1.5f;
  err = writePly(c, (dir / "bad.ply").string(), PlyEncoding::kBinary).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("probability"), std::string::npos) << err;
  c = testing::syntheticLayer();
  c.points[0].label = 17;
  err = writePcd(c, file.string(), PcdEncoding::kAscii).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("label 17"), std::string::npos) << err;
  c = testing::syntheticLayer();
  c.resolution = 0;
  err = writePcd(c, file.string(), PcdEncoding::kAscii).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("resolution"), std::string::npos) << err;
  err = writePcd(testing::syntheticLayer(), (dir / "no_such_dir" / "x.pcd").string(), PcdEncoding::kBinary)
            .message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("does not exist"), std::string::npos) << err;
  EXPECT_TRUE(fs::is_empty(dir)) << "a refused export must leave no file behind";
  err = readPcd((dir / "missing.pcd").string()).status().message;
  EXPECT_FALSE(err.empty());
  EXPECT_FALSE(err.empty());
  fs::remove_all(dir);
}

TEST(PcdExport, FileWithoutOurFieldsIsRefused) {
  const fs::path dir = tempDir("foreign");
  const fs::path file = dir / "xyz.pcd";
  std::ofstream(file) << "VERSION .7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\n"
                         "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 1\nDATA ascii\n1 2 3\n";
  std::string err;
  err = readPcd(file.string()).status().message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("no field 'label'"), std::string::npos) << err;
  fs::remove_all(dir);
}

TEST(Formats, NamesRoundTrip) {
  for (auto f : {ExportFormat::kPcdAscii, ExportFormat::kPcdBinary, ExportFormat::kPcdBinaryCompressed,
                 ExportFormat::kPlyAscii, ExportFormat::kPlyBinary, ExportFormat::kBt, ExportFormat::kOt}) {
    const auto back = exportFormatFromName(exportFormatName(f));
    ASSERT_TRUE(back);
    EXPECT_EQ(*back, f);
  }
  EXPECT_EQ(exportFormatFromName("pcd"), ExportFormat::kPcdBinary);
  EXPECT_FALSE(exportFormatFromName("las"));
  EXPECT_EQ(layerFileName("run/", 3, 1.5, ExportFormat::kOt), "run/layer_+3_t1.500s.ot");
  EXPECT_EQ(layerFileName("", -2, -1.0, ExportFormat::kPcdBinary), "layer_-2_t-1.000s.pcd");
  EXPECT_EQ(layerFileName("", -2, -1.0, ExportFormat::kPcdAscii), "layer_-2_t-1.000s_ascii.pcd");
  EXPECT_EQ(layerFileName("", 1, 0.5, ExportFormat::kPcdBinaryCompressed),
            "layer_+1_t0.500s_binary_compressed.pcd");
  EXPECT_EQ(layerFileName("", 1, 0.5, ExportFormat::kPlyAscii), "layer_+1_t0.500s_ascii.ply");
  EXPECT_EQ(layerFileName("", 1, 0.5, ExportFormat::kPlyBinary), "layer_+1_t0.500s.ply");
}

TEST(TransformCloud, PositionsMoveFlowsOnlyTurn) {
  LayerCloud c;
  c.frame = "world";
  c.points.push_back({10.f, 0.f, 1.f, 4, 0.9f, 1.f, 0.f, 0.5f, 2.f});
  // Ego at (10, 5) facing +y: T_world_ego; export in ego frame uses its inverse.
  Eigen::Isometry3d T_world_ego = Eigen::Isometry3d::Identity();
  T_world_ego.translation() = Eigen::Vector3d(10, 5, 0);
  T_world_ego.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const LayerCloud e = transformCloud(c, T_world_ego.inverse(), "ego");
  EXPECT_EQ(e.frame, "ego");
  const LayerPoint& p = e.points[0];
  EXPECT_NEAR(p.x, -5.f, 1e-5);  // 5 m behind the ego
  EXPECT_NEAR(p.y, 0.f, 1e-5);
  EXPECT_NEAR(p.z, 1.f, 1e-5);
  EXPECT_NEAR(p.flow_x, 0.f, 1e-5);  // world +x is the ego's right (-y)
  EXPECT_NEAR(p.flow_y, -1.f, 1e-5);
  EXPECT_NEAR(p.flow_z, 0.5f, 1e-5);
  EXPECT_EQ(p.label, 4);
  EXPECT_EQ(p.probability, 0.9f);
  EXPECT_EQ(p.t, 2.f);
}

}  // namespace
}  // namespace occ4d::exporter
