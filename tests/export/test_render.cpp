// BEV renders: pixels where the scene says they should be, in the colours the palette says.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "occ4d/model/classes.hpp"
#include "occ4d/render/render.hpp"

namespace occ4d::render {
namespace {

cv::Vec3b bgr(int label) {
  const auto c = classColor(label);
  return {c[2], c[1], c[0]};
}
const cv::Vec3b kBg(28, 28, 28);

// A 4 m × 2 m block of one class centred at (cx, cy), voxel 0.2 m.
void addBlock(LayerCloud& c, double cx, double cy, double z, int label, float p, float fx = 0, float fy = 0) {
  for (int i = -10; i < 10; ++i)
    for (int j = -5; j < 5; ++j)
      c.points.push_back({float(cx + (i + 0.5) * 0.2), float(cy + (j + 0.5) * 0.2), float(z), uint8_t(label),
                          p, fx, fy, 0.f, 1.5f});
}

// 200 × 200 px (±20 m at 5 px/m), no decorations unless a test turns them on.
RenderOptions plain() {
  RenderOptions o;
  o.range_m = 20;
  o.px_per_m = 5;
  o.shade_by_probability = false;
  o.draw_flow = false;
  o.draw_ego = false;
  o.draw_legend = false;
  o.draw_scale_bar = false;
  o.draw_grid = false;
  o.title = " ";
  return o;
}

TEST(RenderBev, ClassColourAtTheVoxelsPlace) {
  LayerCloud c;
  c.frame = "ego";
  addBlock(c, 12, 0, 0, 4, 1.f);
  const cv::Mat img = renderBev(c, plain()).value();
  ASSERT_FALSE(img.empty());
  ASSERT_EQ(img.size(), cv::Size(200, 200));
  // x forward is up: (12, 0) -> column 100, row 100 - 12·5 = 40.
  EXPECT_EQ(img.at<cv::Vec3b>(40, 100), bgr(4));
  EXPECT_EQ(img.at<cv::Vec3b>(40, 100 + 20), kBg);  // 4 m left or right is empty
  EXPECT_EQ(img.at<cv::Vec3b>(160, 100), kBg);      // behind the ego too
}

TEST(RenderBev, YLeftIsImageLeftAndHeadingRotatesTheView) {
  LayerCloud c;
  addBlock(c, 0, 12, 0, 7, 1.f);
  RenderOptions o = plain();
  cv::Mat img = renderBev(c, o).value();
  EXPECT_EQ(img.at<cv::Vec3b>(100, 100 - 60), bgr(7));  // +y is to the left
  o.heading_up = M_PI / 2;                              // now +y points up
  img = renderBev(c, o).value();
  EXPECT_EQ(img.at<cv::Vec3b>(40, 100), bgr(7));
  EXPECT_EQ(img.at<cv::Vec3b>(100, 40), kBg);
  o.heading_up = 0;
  o.center = {0, 12};  // centring on the block
  img = renderBev(c, o).value();
  EXPECT_EQ(img.at<cv::Vec3b>(100, 100), bgr(7));
}

TEST(RenderBev, TopMostVoxelWinsWhateverTheOrder) {
  for (bool high_first : {true, false}) {
    LayerCloud c;
    if (high_first) addBlock(c, 5, 0, 1.0, 4, 1.f);
    addBlock(c, 5, 0, -1.5, 11, 1.f);
    if (!high_first) addBlock(c, 5, 0, 1.0, 4, 1.f);
    const cv::Mat img = renderBev(c, plain()).value();
    EXPECT_EQ(img.at<cv::Vec3b>(75, 100), bgr(4)) << "high_first=" << high_first;
  }
}

TEST(RenderBev, ProbabilityThresholdAndShading) {
  LayerCloud c;
  addBlock(c, 10, 0, 0, 4, 0.3f);
  addBlock(c, -10, 0, 0, 4, 0.6f);
  addBlock(c, 0, 10, 0, 4, 1.0f);
  RenderOptions o = plain();
  cv::Mat img = renderBev(c, o).value();
  EXPECT_EQ(img.at<cv::Vec3b>(50, 100), kBg);  // p = 0.3 < 0.5: not drawn
  EXPECT_EQ(img.at<cv::Vec3b>(150, 100), bgr(4));
  o.shade_by_probability = true;
  img = renderBev(c, o).value();
  const cv::Vec3b faint = img.at<cv::Vec3b>(150, 100), strong = img.at<cv::Vec3b>(100, 50);
  EXPECT_EQ(strong, bgr(4));
  EXPECT_NE(faint, bgr(4));
  EXPECT_LT(faint[0], strong[0]);  // car blue fades towards the dark background
}

TEST(RenderBev, FlowArrowPointsWhereTheCarGoes) {
  LayerCloud c;
  // Backward flow -1 m in x: the car came from behind, so it moves forward (up in the image).
  addBlock(c, 5, 10, 0, 4, 1.f, -1.f, 0.f);
  RenderOptions o = plain();
  o.draw_flow = true;
  o.flow_cell_m = 20;  // one cell (x, y ∈ [0, 20)) holds the whole block: one arrow
  o.flow_scale = 3;    // 3 m = 15 px long
  const cv::Mat img = renderBev(c, o).value();
  const int col = 100 - 50;  // y = 10 m
  auto white = [&](int r) {
    for (int dc = -1; dc <= 1; ++dc) {  // anti-aliased: near-white, not exactly white
      const cv::Vec3b px = img.at<cv::Vec3b>(r, col + dc);
      if (px[0] > 200 && px[1] > 200 && px[2] > 200) return true;
    }
    return false;
  };
  EXPECT_TRUE(white(75 - 8));   // on the shaft, ahead of the car's centre (x = 5 m, row 75)
  EXPECT_FALSE(white(75 + 8));  // nothing behind it
  // Static classes get no arrow even with flow.
  LayerCloud s;
  addBlock(s, 5, 10, 0, 15, 1.f, -1.f, 0.f);
  const cv::Mat simg = renderBev(s, o).value();
  EXPECT_EQ(simg.at<cv::Vec3b>(75 - 8, col), bgr(15));
}

TEST(RenderBev, EgoTrajectoriesAndCostMap) {
  LayerCloud c;
  RenderOptions o = plain();
  o.draw_ego = true;
  o.trajectories = {{{5, 0}, {10, 0}, {15, 0}}, {{5, 5}, {10, 10}}};
  o.chosen = 0;
  CostMap cm;
  cm.origin = {-20, -20};
  cm.cell_m = 10;
  cm.cost = cv::Mat(4, 4, CV_32F, cv::Scalar(0));
  cm.cost.at<float>(0, 0) = 10;             // x ∈ [-20,-10), y ∈ [-20,-10): rear right
  cm.cost.at<float>(3, 3) = std::nanf("");  // front left: no data
  o.cost_map = cm;
  const cv::Mat img = renderBev(c, o).value();
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.at<cv::Vec3b>(100 - 37, 100), cv::Vec3b(60, 255, 60));  // chosen, 7.5 m ahead
  const cv::Vec3b ego = img.at<cv::Vec3b>(100 + 5, 100 + 2);            // inside the footprint
  EXPECT_EQ(ego, cv::Vec3b(90, 90, 90));
  const cv::Vec3b high = img.at<cv::Vec3b>(190, 190), low = img.at<cv::Vec3b>(190, 110);
  EXPECT_NE(high, low);
  EXPECT_GT(int(high[2]), int(low[2]));       // inferno: high cost is brighter red
  EXPECT_EQ(img.at<cv::Vec3b>(10, 10), kBg);  // NaN cell left as background
}

TEST(RenderBev, BadOptionsAreRefused) {
  LayerCloud c;
  RenderOptions o = plain();
  std::string err;
  o.chosen = 2;
  o.trajectories = {{{1, 1}}};
  err = renderBev(c, o).status().message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("chosen"), std::string::npos) << err;
  o = plain();
  o.range_m = 0;
  err = renderBev(c, o).status().message;
  EXPECT_FALSE(err.empty());
  o = plain();
  o.px_per_m = 1000;
  err = renderBev(c, o).status().message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("px"), std::string::npos) << err;
  o = plain();
  o.cost_map = CostMap{};
  o.cost_map->cost = cv::Mat(2, 2, CV_8U);
  err = renderBev(c, o).status().message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("CV_32F"), std::string::npos) << err;
}

TEST(RenderStrip, LayersSideBySide) {
  std::vector<LayerCloud> layers(3);
  for (int k = 0; k < 3; ++k) addBlock(layers[size_t(k)], 5.0 * k, 0, 0, 4, 1.f);
  std::string err;
  const cv::Mat strip = renderStrip(layers, {plain()}).value();
  ASSERT_FALSE(strip.empty());
  EXPECT_EQ(strip.size(), cv::Size(3 * 200 + 2 * 4, 200));
  EXPECT_EQ(strip.at<cv::Vec3b>(100 - 25 * 2, 2 * 204 + 100), bgr(4));  // third tile, x = 10 m
  EXPECT_EQ(strip.at<cv::Vec3b>(100 - 25 * 2, 100), kBg);               // first tile has it at x = 0
  EXPECT_FALSE(renderStrip(layers, {plain(), plain()}).ok());
  EXPECT_FALSE(renderStrip({}, {plain()}).ok());
}

TEST(RenderIo, PngAndAviRoundTrip) {
  LayerCloud c;
  addBlock(c, 5, 0, 0, 3, 1.f);
  const cv::Mat img = renderBev(c, plain()).value();
  const auto png = encodePng(img);
  ASSERT_FALSE(png.empty());
  const cv::Mat back = cv::imdecode(png, cv::IMREAD_COLOR);
  ASSERT_EQ(back.size(), img.size());
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0.0);

  const auto dir = std::filesystem::temp_directory_path() / ("occ4d_test_avi_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 6; ++k) {
    LayerCloud f;
    addBlock(f, 2.0 * k, 0, 0, 4, 1.f);
    frames.push_back(renderBev(f, plain()).value());
  }
  std::string err;
  const std::string avi = (dir / "seq.avi").string();
  err = writeAvi(frames, avi, 4).message;
  ASSERT_TRUE(err.empty()) << err;
  cv::VideoCapture cap(avi, cv::CAP_OPENCV_MJPEG);
  ASSERT_TRUE(cap.isOpened());
  int n = 0;
  cv::Mat f;
  while (cap.read(f)) {
    ASSERT_EQ(f.size(), frames[0].size());
    // JPEG is lossy: same picture within a small mean error.
    EXPECT_LT(cv::norm(f, frames[size_t(n)], cv::NORM_L1) / double(f.total() * 3), 4.0) << n;
    ++n;
  }
  EXPECT_EQ(n, 6);
  err = writeAvi({}, avi, 4).message;
  EXPECT_FALSE(err.empty());
  err = writeAvi(frames, avi, 0).message;
  EXPECT_FALSE(err.empty());
  std::filesystem::remove_all(dir);
}

// Issue 14 defect 5: backward centripetal flow points at the object's previous centre, so per
// square its mean is the motion plus the square's offset from the centre. A parked truck (flow =
// centre - voxel) got 6-8 m arrows both ways; it must get none, and a moving car's arrows must
// all show its motion, wherever the square lies on it.
LayerCloud centripetalBlock(double cx, double cy, double mx, double my, int label, int half_len,
                            int half_wid) {
  LayerCloud c;
  c.resolution = 0.2;
  c.frame = "ego";
  for (int i = -half_len; i < half_len; ++i)
    for (int j = -half_wid; j < half_wid; ++j)
      for (int k = 0; k < 5; ++k) {
        const float x = float(cx + (i + 0.5) * 0.2), y = float(cy + (j + 0.5) * 0.2);
        // To the centre at t - dt: (cx - mx, cy - my).
        c.points.push_back({x, y, float(-1.0 + 0.2 * k), uint8_t(label), 0.9f, float(cx - mx - x),
                            float(cy - my - y), 0.f, 1.5f});
      }
  return c;
}

TEST(FlowArrows, ParkedTruckGetsNone) {
  const LayerCloud truck = centripetalBlock(11.3, -4.1, 0, 0, 5, 40, 6);  // 16 m x 2.4 m
  RenderOptions o;
  ASSERT_EQ(o.flow_cell_m, 3.0);
  const auto arrows = flowArrows(truck, o);
  EXPECT_TRUE(arrows.empty()) << arrows.size() << " arrows, first " << arrows.front().motion.transpose();
}

TEST(FlowArrows, MovingCarArrowsAllShowItsMotion) {
  LayerCloud cars = centripetalBlock(10, 3, 1.2, 0.3, 4, 12, 5);
  const LayerCloud other = centripetalBlock(-15, -6, -0.8, 0, 4, 12, 5);  // another object
  cars.points.insert(cars.points.end(), other.points.begin(), other.points.end());
  RenderOptions o;
  const auto arrows = flowArrows(cars, o);
  ASSERT_GE(arrows.size(), 4u);
  for (const FlowArrow& a : arrows) {
    const bool first = a.from.x() > 0;
    EXPECT_NEAR(a.motion.x(), first ? 1.2 : -0.8, 1e-4) << a.from.transpose();
    EXPECT_NEAR(a.motion.y(), first ? 0.3 : 0.0, 1e-4) << a.from.transpose();
  }
}

}  // namespace
}  // namespace occ4d::render
