// occ4d-render end to end: a PCD we export renders to PNG, GIF and AVI; bad input is an error.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "occ4d/export/export.hpp"
#include "synthetic_layer.hpp"

#ifndef OCC4D_RENDER_TOOL
#error "CMake passes the path of occ4d-render"
#endif

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

class RenderTool : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("occ4d_test_render_tool_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  int run(const std::string& args) {
    const int rc = std::system(
        ("'" OCC4D_RENDER_TOOL "' " + args + " > '" + (dir_ / "out.txt").string() + "' 2>&1").c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  }
  std::string output() {
    std::ifstream f(dir_ / "out.txt");
    return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  }
  fs::path dir_;
};

TEST_F(RenderTool, RendersAnExportedPcd) {
  std::string err;
  const fs::path pcd = dir_ / "layer.pcd";
  err = writePcd(testing::syntheticLayer(), pcd.string(), PcdEncoding::kBinaryCompressed).message;
  ASSERT_TRUE(err.empty()) << err;
  const fs::path png = dir_ / "bev.png";
  ASSERT_EQ(run("'" + pcd.string() + "' -o '" + png.string() + "' --range 20 --px-per-m 8"), 0) << output();
  const cv::Mat img = cv::imread(png.string());
  ASSERT_EQ(img.size(), cv::Size(320, 320));
  // The road 3 m behind and 1 m right of the ego (drawn at 0,0): driveable-surface magenta
  // (255,0,255), faded towards the background by probability but still clearly magenta.
  const cv::Vec3b px = img.at<cv::Vec3b>(160 + 24, 160 + 8);
  EXPECT_GT(int(px[0]), 120) << px;
  EXPECT_GT(int(px[2]), 120) << px;
  EXPECT_LT(int(px[1]), 60) << px;
  // 16 m ahead on the left there is nothing in the layer: background.
  EXPECT_EQ(img.at<cv::Vec3b>(160 - 128, 160 - 120), cv::Vec3b(28, 28, 28));
}

TEST_F(RenderTool, StripGifAndAviFromSeveralLayers) {
  std::string err;
  std::string inputs;
  for (int k = 0; k < 3; ++k) {
    const fs::path p = dir_ / ("l" + std::to_string(k) + (k == 1 ? ".ply" : ".pcd"));
    const LayerCloud c = testing::syntheticLayer(0.5 * k, unsigned(k));
    const Status written = k == 1 ? writePly(c, p.string(), PlyEncoding::kBinary)
                                  : writePcd(c, p.string(), PcdEncoding::kBinary);
    ASSERT_TRUE(written.ok()) << written.message;
    inputs += "'" + p.string() + "' ";
  }
  ASSERT_EQ(run(inputs + "-o '" + (dir_ / "strip.png").string() + "' --range 10 --px-per-m 5"), 0)
      << output();
  EXPECT_EQ(cv::imread((dir_ / "strip.png").string()).size(), cv::Size(3 * 100 + 2 * 4, 100));
  ASSERT_EQ(run(inputs + "-o '" + (dir_ / "seq.gif").string() + "' --range 10 --px-per-m 5"), 0) << output();
  std::ifstream gif(dir_ / "seq.gif", std::ios::binary);
  char magic[6];
  gif.read(magic, 6);
  EXPECT_EQ(std::string(magic, 6), "GIF89a");
  ASSERT_EQ(run(inputs + "-o '" + (dir_ / "seq.avi").string() + "' --range 10 --px-per-m 5"), 0) << output();
  EXPECT_GT(fs::file_size(dir_ / "seq.avi"), 1000u);
}

TEST_F(RenderTool, BadInputIsAnErrorWithAMessage) {
  EXPECT_NE(run("'" + (dir_ / "missing.pcd").string() + "' -o '" + (dir_ / "x.png").string() + "'"), 0);
  EXPECT_NE(output().find("could not read"), std::string::npos) << output();
  EXPECT_NE(run("-o '" + (dir_ / "x.png").string() + "'"), 0);
  EXPECT_NE(output().find("input"), std::string::npos) << output();
  EXPECT_NE(run("--demo -o '" + (dir_ / "x.bmp").string() + "'"), 0);
  EXPECT_NE(output().find(".png, .gif or .avi"), std::string::npos) << output();
  EXPECT_NE(run("--demo --px-per-m 1000 -o '" + (dir_ / "x.png").string() + "'"), 0);
  EXPECT_FALSE(fs::exists(dir_ / "x.png"));
  EXPECT_EQ(run("--help"), 0);
  EXPECT_NE(output().find("--trajectories"), std::string::npos);
}

TEST_F(RenderTool, DemoWithTrajectoriesFile) {
  std::ofstream(dir_ / "traj.csv") << "# index,x,y\n0,5,0\n0,10,0\n1,5,2\n1,10,5\n";
  ASSERT_EQ(run("--demo --demo-steps 1 --trajectories '" + (dir_ / "traj.csv").string() +
                "' --chosen 1 -o '" + (dir_ / "demo.png").string() + "'"),
            0)
      << output();
  EXPECT_FALSE(cv::imread((dir_ / "demo.png").string()).empty());
  std::ofstream(dir_ / "bad.csv") << "0,5\n";
  EXPECT_NE(run("--demo --trajectories '" + (dir_ / "bad.csv").string() + "' -o '" +
                (dir_ / "d.png").string() + "'"),
            0);
  EXPECT_NE(output().find("expected 'index,x,y'"), std::string::npos) << output();
}

}  // namespace
}  // namespace occ4d::exporter
