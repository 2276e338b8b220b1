// CloudCompare (Debian's cloudcompare 2.11) opens our PLY whole, binary and ascii: run headless in
// batch mode, it loads every field as a scalar field and saves them back as text, which we compare
// with the layer. Its batch PLY reader keeps only properties named scalar_<name> (issue 14,
// defect 2).

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "occ4d/export/export.hpp"
#include "synthetic_layer.hpp"

#ifndef OCC4D_CLOUDCOMPARE
#error "CMake passes the path of CloudCompare"
#endif

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

class CloudCompare : public ::testing::TestWithParam<PlyEncoding> {
 protected:
  // ascii PLY carries 6 significant digits (PCL's writer, docs/EXPORT.md); binary is bit-exact,
  // so there only CloudCompare's own 9-digit text output limits the match.
  double tolerance(double value, double binary_tolerance) const {
    return GetParam() == PlyEncoding::kAscii ? 1e-5 * std::max(1.0, std::abs(value)) : binary_tolerance;
  }
};

TEST_P(CloudCompare, LoadsEveryPlyFieldAsScalarField) {
  const std::string cc = OCC4D_CLOUDCOMPARE;
  // Fail, not skip: without CloudCompare nothing proves the PLY opens whole in it.
  ASSERT_TRUE(!cc.empty() && cc.find("NOTFOUND") == std::string::npos && fs::exists(cc))
      << "CloudCompare not found; install it with tools/setup-debian.sh (cloudcompare)";
  const fs::path dir = fs::temp_directory_path() / ("occ4d_test_cc_" + std::to_string(::getpid()) + "_" +
                                                    std::to_string(int(GetParam())));
  fs::remove_all(dir);
  fs::create_directories(dir);
  LayerCloud cloud = testing::syntheticLayer(2.5, 5);
  cloud.points.resize(2000);  // enough to see every field vary; CloudCompare is quick on it
  std::string err;
  const fs::path ply = dir / "layer.ply";
  err = writePly(cloud, ply.string(), GetParam()).message;
  ASSERT_TRUE(err.empty()) << err;
  // -NO_TIMESTAMP: the output is layer.asc; -ADD_HEADER names the columns. HOME inside the test
  // directory: CloudCompare writes its settings there.
  const std::string cmd =
      "cd '" + dir.string() + "' && HOME='" + dir.string() + "' QT_QPA_PLATFORM=offscreen '" + cc +
      "' -SILENT -NO_TIMESTAMP -O layer.ply -C_EXPORT_FMT ASC -PREC 9 -SEP SPACE -ADD_HEADER "
      "-SAVE_CLOUDS > cc.log 2>&1";
  const int rc = std::system(cmd.c_str());
  ASSERT_EQ(rc, 0) << "CloudCompare failed; see " << (dir / "cc.log");
  std::ifstream in(dir / "layer.asc");
  ASSERT_TRUE(in) << "CloudCompare wrote no layer.asc";
  std::string header;
  std::getline(in, header);
  // CloudCompare shows scalar_<name> as <name>.
  EXPECT_EQ(header, "//X Y Z label probability flow_x flow_y flow_z t");
  size_t n = 0;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    ASSERT_LT(n, cloud.points.size());
    std::istringstream row(line);
    double x, y, z, label, prob, fx, fy, fz, t;
    ASSERT_TRUE(row >> x >> y >> z >> label >> prob >> fx >> fy >> fz >> t) << line;
    const LayerPoint& p = cloud.points[n];
    EXPECT_NEAR(x, p.x, tolerance(p.x, 1e-5)) << n;
    EXPECT_NEAR(y, p.y, tolerance(p.y, 1e-5)) << n;
    EXPECT_NEAR(z, p.z, tolerance(p.z, 1e-5)) << n;
    EXPECT_EQ(int(label), int(p.label)) << n;
    EXPECT_NEAR(prob, p.probability, tolerance(p.probability, 1e-6)) << n;
    EXPECT_NEAR(fx, p.flow_x, tolerance(p.flow_x, 1e-6)) << n;
    EXPECT_NEAR(fy, p.flow_y, tolerance(p.flow_y, 1e-6)) << n;
    EXPECT_NEAR(fz, p.flow_z, tolerance(p.flow_z, 1e-6)) << n;
    EXPECT_NEAR(t, p.t, tolerance(p.t, 1e-6)) << n;
    ++n;
  }
  EXPECT_EQ(n, cloud.points.size());
  if (!HasFailure()) fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(Encodings, CloudCompare,
                         ::testing::Values(PlyEncoding::kBinary, PlyEncoding::kAscii),
                         [](const ::testing::TestParamInfo<PlyEncoding>& info) {
                           return std::string(info.param == PlyEncoding::kAscii ? "Ascii" : "Binary");
                         });

}  // namespace
}  // namespace occ4d::exporter
