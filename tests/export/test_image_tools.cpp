// Our pictures open whole in a decoder we did not write: Pillow (Debian python3-pil), which most
// Python image tools use. A PNG render comes back pixel for pixel; a GIF of class colours comes
// back with every frame exact (its palette holds them); a GIF of real renders (quantised to the
// palette) has every frame at the right size.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "occ4d/model/classes.hpp"
#include "occ4d/render/render.hpp"
#include "synthetic_layer.hpp"

#if !defined(OCC4D_PYTHON) || !defined(OCC4D_PILLOW_CHECK)
#error "CMake passes the Python interpreter and pillow_check.py"
#endif

namespace occ4d::render {
namespace {
namespace fs = std::filesystem;

class PillowOpens : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("occ4d_test_pillow_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }

  // Runs pillow_check.py on `image`; fills `out` with its output, returns its exit code.
  int check(const fs::path& image, int width, int height, size_t frames, const std::vector<cv::Mat>& expected,
            std::string* out) {
    std::string cmd = std::string("'") + OCC4D_PYTHON + "' '" + OCC4D_PILLOW_CHECK + "' '" + image.string() +
                      "' " + std::to_string(width) + " " + std::to_string(height) + " " +
                      std::to_string(frames);
    if (!expected.empty()) {
      const fs::path raw = dir_ / "expected.rgb";
      std::ofstream f(raw, std::ios::binary);
      for (const cv::Mat& bgr : expected) {
        cv::Mat rgb;
        cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
        f.write(reinterpret_cast<const char*>(rgb.data), std::streamsize(rgb.total() * rgb.elemSize()));
      }
      cmd += " '" + raw.string() + "'";
    }
    std::unique_ptr<FILE, int (*)(FILE*)> p(popen((cmd + " 2>&1").c_str(), "r"), pclose);
    std::array<char, 4096> buf{};
    out->clear();
    size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p.get())) > 0) out->append(buf.data(), n);
    const int rc = pclose(p.release());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  }

  static cv::Mat renderAt(double t) {
    RenderOptions o;
    o.range_m = 25;
    o.px_per_m = 6;
    const cv::Mat img = renderBev(testing::syntheticLayer(t, unsigned(10 * t) + 1), o).value();
    EXPECT_FALSE(img.empty());
    return img;
  }

  fs::path dir_;
};

TEST_F(PillowOpens, PngRenderPixelForPixel) {
  const cv::Mat img = renderAt(1.5);
  ASSERT_FALSE(img.empty());
  std::string err, out;
  err = writePng(img, (dir_ / "bev.png").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  EXPECT_EQ(check(dir_ / "bev.png", img.cols, img.rows, 1, {img}, &out), 0) << out;
  EXPECT_NE(out.find("OK PNG 1"), std::string::npos) << out;
}

TEST_F(PillowOpens, GifOfClassColoursEveryFrameExact) {
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 4; ++k) {
    cv::Mat f(48, 70, CV_8UC3);
    for (int r = 0; r < f.rows; ++r)
      for (int c = 0; c < f.cols; ++c) {
        const auto col = classColor((r / 3 + c / 4 + k) % kNumClasses);
        f.at<cv::Vec3b>(r, c) = {col[2], col[1], col[0]};
      }
    frames.push_back(f);
  }
  std::string err, out;
  err = writeGif(frames, (dir_ / "classes.gif").string(), 200).message;
  ASSERT_TRUE(err.empty()) << err;
  EXPECT_EQ(check(dir_ / "classes.gif", 70, 48, frames.size(), frames, &out), 0) << out;
  EXPECT_NE(out.find("OK GIF 4"), std::string::npos) << out;
}

TEST_F(PillowOpens, GifOfRendersHasEveryFrame) {
  std::vector<cv::Mat> frames;
  for (double t : {0.5, 1.0, 1.5}) frames.push_back(renderAt(t));
  ASSERT_FALSE(HasFailure());
  std::string err, out;
  err = writeGif(frames, (dir_ / "seq.gif").string(), 500).message;
  ASSERT_TRUE(err.empty()) << err;
  EXPECT_EQ(check(dir_ / "seq.gif", frames[0].cols, frames[0].rows, frames.size(), {}, &out), 0) << out;
  EXPECT_NE(out.find("OK GIF 3"), std::string::npos) << out;
}

}  // namespace
}  // namespace occ4d::render
