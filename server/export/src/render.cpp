// Bird's-eye-view renders of a time layer.

#include "occ4d/render/render.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "occ4d/model/classes.hpp"

namespace occ4d::render {

namespace {

const cv::Scalar kBackground(28, 28, 28);
const cv::Scalar kGridLine(52, 52, 52);

cv::Scalar bgrOf(int label) {
  const auto c = classColor(label);
  return cv::Scalar(c[2], c[1], c[0]);
}

// Cloud frame (x, y) -> image pixel. The view's `heading_up` direction points to the top, its
// left (+90°) to the left of the image.
class View {
 public:
  View(const RenderOptions& o, int size)
      : o_(o), half_(0.5 * size), c_(std::cos(o.heading_up)), s_(std::sin(o.heading_up)) {}
  cv::Point2d toPixel(double x, double y) const {
    const double dx = x - o_.center.x(), dy = y - o_.center.y();
    const double forward = c_ * dx + s_ * dy;
    const double left = -s_ * dx + c_ * dy;
    return {half_ - left * o_.px_per_m, half_ - forward * o_.px_per_m};
  }
  Eigen::Vector2d toCloud(double u, double v) const {
    const double left = (half_ - u) / o_.px_per_m, forward = (half_ - v) / o_.px_per_m;
    return {o_.center.x() + c_ * forward - s_ * left, o_.center.y() + s_ * forward + c_ * left};
  }
  cv::Point toPoint(double x, double y) const {
    const cv::Point2d p = toPixel(x, y);
    return {int(std::lround(p.x)), int(std::lround(p.y))};
  }

 private:
  const RenderOptions& o_;
  double half_, c_, s_;
};

int imageSize(const RenderOptions& o) { return int(std::lround(2.0 * o.range_m * o.px_per_m)); }

void drawGrid(cv::Mat& img, const View& view, const RenderOptions& o) {
  // 10 m lines in the cloud frame, so the viewer can read distances.
  const double step = 10.0;
  const double r = o.range_m * 1.5;
  for (double a = std::floor((o.center.x() - r) / step) * step; a <= o.center.x() + r; a += step)
    cv::line(img, view.toPoint(a, o.center.y() - r), view.toPoint(a, o.center.y() + r), kGridLine, 1);
  for (double a = std::floor((o.center.y() - r) / step) * step; a <= o.center.y() + r; a += step)
    cv::line(img, view.toPoint(o.center.x() - r, a), view.toPoint(o.center.x() + r, a), kGridLine, 1);
}

void drawCostMap(cv::Mat& img, const View& view, const RenderOptions& o) {
  const CostMap& cm = *o.cost_map;
  double lo = cm.min_cost, hi = cm.max_cost;
  if (std::isnan(lo) || std::isnan(hi)) {
    lo = std::numeric_limits<double>::infinity();
    hi = -lo;
    for (int r = 0; r < cm.cost.rows; ++r)
      for (int c = 0; c < cm.cost.cols; ++c) {
        const float v = cm.cost.at<float>(r, c);
        if (std::isfinite(v)) lo = std::min(lo, double(v)), hi = std::max(hi, double(v));
      }
    if (!std::isfinite(lo)) return;  // nothing finite to draw
  }
  const double span = hi > lo ? hi - lo : 1.0;
  // Colour every cell once through OpenCV's colormap, then sample it per pixel.
  cv::Mat norm(cm.cost.size(), CV_8UC1);
  for (int r = 0; r < cm.cost.rows; ++r)
    for (int c = 0; c < cm.cost.cols; ++c) {
      const float v = cm.cost.at<float>(r, c);
      norm.at<uint8_t>(r, c) =
          std::isfinite(v) ? uint8_t(std::clamp((v - lo) / span, 0.0, 1.0) * 255.0 + 0.5) : 0;
    }
  cv::Mat colored;
  cv::applyColorMap(norm, colored, cv::COLORMAP_INFERNO);
  for (int v = 0; v < img.rows; ++v)
    for (int u = 0; u < img.cols; ++u) {
      const Eigen::Vector2d p = view.toCloud(u + 0.5, v + 0.5);
      const int r = int(std::floor((p.x() - cm.origin.x()) / cm.cell_m));
      const int c = int(std::floor((p.y() - cm.origin.y()) / cm.cell_m));
      if (r < 0 || c < 0 || r >= cm.cost.rows || c >= cm.cost.cols) continue;
      if (!std::isfinite(cm.cost.at<float>(r, c))) continue;
      const cv::Vec3b col = colored.at<cv::Vec3b>(r, c);
      cv::Vec3b& px = img.at<cv::Vec3b>(v, u);
      for (int k = 0; k < 3; ++k)
        px[k] = uint8_t(std::lround((1.0 - o.cost_alpha) * px[k] + o.cost_alpha * col[k]));
    }
}

void drawVoxels(cv::Mat& img, const View& view, const LayerCloud& cloud, const RenderOptions& o) {
  // Height collapse: paint from low to high, so each pixel ends with its top-most occupied voxel
  // (what a camera above the car sees).
  std::vector<size_t> order;
  order.reserve(cloud.points.size());
  for (size_t i = 0; i < cloud.points.size(); ++i)
    if (cloud.points[i].probability >= o.min_probability && cloud.points[i].label != 0) order.push_back(i);
  std::sort(order.begin(), order.end(),
            [&](size_t a, size_t b) { return cloud.points[a].z < cloud.points[b].z; });
  const double half = 0.5 * cloud.resolution * o.px_per_m;
  const double span = std::max(1e-6, 1.0 - o.min_probability);
  for (size_t i : order) {
    const LayerPoint& p = cloud.points[i];
    const cv::Point2d c = view.toPixel(p.x, p.y);
    const cv::Point a(int(std::floor(c.x - half)), int(std::floor(c.y - half)));
    const cv::Point b(std::max(a.x, int(std::ceil(c.x + half)) - 1),
                      std::max(a.y, int(std::ceil(c.y + half)) - 1));
    cv::Scalar color = bgrOf(p.label);
    if (o.shade_by_probability) {
      const double w = 0.45 + 0.55 * std::clamp((p.probability - o.min_probability) / span, 0.0, 1.0);
      color = color * w + kBackground * (1.0 - w);
    }
    cv::rectangle(img, a, b, color, cv::FILLED);
  }
}

void drawFlow(cv::Mat& img, const View& view, const LayerCloud& cloud, const RenderOptions& o) {
  for (const FlowArrow& a : flowArrows(cloud, o)) {
    const cv::Point from = view.toPoint(a.from.x(), a.from.y());
    const cv::Point to =
        view.toPoint(a.from.x() + o.flow_scale * a.motion.x(), a.from.y() + o.flow_scale * a.motion.y());
    cv::arrowedLine(img, from, to, cv::Scalar(0, 0, 0), 3, cv::LINE_AA, 0, 0.3);
    cv::arrowedLine(img, from, to, cv::Scalar(255, 255, 255), 1, cv::LINE_AA, 0, 0.3);
  }
}

void drawTrajectories(cv::Mat& img, const View& view, const RenderOptions& o) {
  auto polyline = [&](const std::vector<Eigen::Vector2d>& wps) {
    std::vector<cv::Point> pts;
    pts.push_back(view.toPoint(o.ego_xy.x(), o.ego_xy.y()));  // waypoints start after the ego
    for (const auto& w : wps) pts.push_back(view.toPoint(w.x(), w.y()));
    return pts;
  };
  for (size_t i = 0; i < o.trajectories.size(); ++i) {
    if (int(i) == o.chosen) continue;
    cv::polylines(img, polyline(o.trajectories[i]), false, cv::Scalar(200, 160, 90), 1, cv::LINE_AA);
  }
  if (o.chosen >= 0) {
    const auto pts = polyline(o.trajectories[size_t(o.chosen)]);
    cv::polylines(img, pts, false, cv::Scalar(0, 0, 0), 5, cv::LINE_AA);
    cv::polylines(img, pts, false, cv::Scalar(60, 255, 60), 3, cv::LINE_AA);
    for (size_t k = 1; k < pts.size(); ++k)
      cv::circle(img, pts[k], 3, cv::Scalar(60, 255, 60), cv::FILLED, cv::LINE_AA);
  }
}

void drawEgo(cv::Mat& img, const View& view, const RenderOptions& o) {
  const double c = std::cos(o.ego_yaw), s = std::sin(o.ego_yaw);
  const double hl = 0.5 * o.ego_length_m, hw = 0.5 * o.ego_width_m;
  std::vector<cv::Point> corners;
  for (const auto& [f, l] : {std::pair{hl, hw}, {hl, -hw}, {-hl, -hw}, {-hl, hw}})
    corners.push_back(view.toPoint(o.ego_xy.x() + c * f - s * l, o.ego_xy.y() + s * f + c * l));
  cv::fillConvexPoly(img, corners, cv::Scalar(90, 90, 90), cv::LINE_AA);
  cv::polylines(img, corners, true, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
  // Nose marker: which way the ego faces.
  const cv::Point nose = view.toPoint(o.ego_xy.x() + c * hl, o.ego_xy.y() + s * hl);
  cv::line(img, view.toPoint(o.ego_xy.x(), o.ego_xy.y()), nose, cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
}

void drawText(cv::Mat& img, const std::string& text, cv::Point at, double scale) {
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
}

// Bottom-right, upwards, only the classes drawn: the title owns the top-left, the scale bar
// the bottom-left.
void drawLegend(cv::Mat& img, const LayerCloud& cloud, const RenderOptions& o) {
  bool present[kNumClasses] = {};
  for (const LayerPoint& p : cloud.points)
    if (p.probability >= o.min_probability && isKnownClass(p.label)) present[p.label] = true;
  const double scale = 0.4;
  int width = 0;
  for (int k = 1; k < kNumClasses; ++k)
    if (present[k]) {
      int baseline = 0;
      width = std::max(
          width,
          cv::getTextSize(std::string(className(k)), cv::FONT_HERSHEY_SIMPLEX, scale, 3, &baseline).width);
    }
  const int x = img.cols - width - 28;
  int y = img.rows - 22;
  for (int k = kNumClasses - 1; k >= 1; --k) {
    if (!present[k]) continue;
    cv::rectangle(img, {x, y}, {x + 11, y + 11}, bgrOf(k), cv::FILLED);
    drawText(img, std::string(className(k)), {x + 17, y + 10}, scale);
    y -= 16;
  }
}

void drawScaleBar(cv::Mat& img, const RenderOptions& o) {
  const int len = int(std::lround(10.0 * o.px_per_m));
  const cv::Point a(12, img.rows - 14), b(12 + len, img.rows - 14);
  cv::line(img, a, b, cv::Scalar(255, 255, 255), 2);
  drawText(img, "10 m", {a.x, a.y - 6}, 0.45);
}

}  // namespace

Status validateRenderOptions(const RenderOptions& o) {
  if (!(o.range_m > 0) || !std::isfinite(o.range_m)) return Status::error("range_m must be > 0");
  if (!(o.px_per_m > 0) || !std::isfinite(o.px_per_m)) return Status::error("px_per_m must be > 0");
  const double size = 2.0 * o.range_m * o.px_per_m;
  if (size < 16 || size > 8192)
    return Status::error("image would be " + std::to_string(long(size)) + " px wide; allowed 16..8192");
  if (o.chosen < -1 || o.chosen >= int(o.trajectories.size()))
    return Status::error("chosen trajectory " + std::to_string(o.chosen) + " but " +
                         std::to_string(o.trajectories.size()) + " trajectories");
  if (o.draw_flow && !(o.flow_cell_m > 0)) return Status::error("flow_cell_m must be > 0");
  if (o.cost_map) {
    if (o.cost_map->cost.empty() || o.cost_map->cost.type() != CV_32FC1)
      return Status::error("cost map must be a non-empty CV_32F matrix");
    if (!(o.cost_map->cell_m > 0)) return Status::error("cost map cell_m must be > 0");
  }
  return Status::success();
}

std::vector<FlowArrow> flowArrows(const LayerCloud& cloud, const RenderOptions& o) {
  using Key = std::pair<long, long>;
  // Targets of one object agree up to fusion's averaging; 1 m squares joined with their 8
  // neighbours hold one object's target whatever side of a square edge it falls on. Objects whose
  // previous centres are within ~2 m join into one group: its motion is then their voxel-weighted
  // mean motion, still without the offsets.
  constexpr double kTargetCell = 1.0;
  // The square a point's flow target falls in. Clamped before the cast: flow is bounded at
  // ingest (limits max_abs_flow), but a cast of a double past long's range is undefined, and
  // k + 1 below must not overflow either.
  auto targetKey = [](const LayerPoint& p) {
    auto cell = [](double v) { return long(std::floor(std::clamp(v / kTargetCell, -1e12, 1e12))); };
    return Key{cell(p.x + p.flow_x), cell(p.y + p.flow_y)};
  };
  std::vector<size_t> movable;
  std::map<Key, int> target_group;
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const LayerPoint& p = cloud.points[i];
    if (p.probability < o.min_probability || !isMovableClass(p.label)) continue;
    movable.push_back(i);
    target_group.emplace(targetKey(p), -1);
  }
  // Connected components of the occupied target squares.
  int groups = 0;
  for (auto& [key, g] : target_group) {
    if (g >= 0) continue;
    std::vector<Key> stack{key};
    g = groups;
    while (!stack.empty()) {
      const Key k = stack.back();
      stack.pop_back();
      for (long dx = -1; dx <= 1; ++dx)
        for (long dy = -1; dy <= 1; ++dy) {
          const auto it = target_group.find({k.first + dx, k.second + dy});
          if (it == target_group.end() || it->second >= 0) continue;
          it->second = groups;
          stack.push_back(it->first);
        }
    }
    ++groups;
  }
  struct Sum {
    double x = 0, y = 0, tx = 0, ty = 0;
    int n = 0;
  };
  std::vector<Sum> object(static_cast<size_t>(groups));
  std::vector<int> group_of(movable.size());
  for (size_t m = 0; m < movable.size(); ++m) {
    const LayerPoint& p = cloud.points[movable[m]];
    const int g = target_group.at(targetKey(p));
    group_of[m] = g;
    Sum& s = object[size_t(g)];
    s.x += p.x, s.y += p.y, s.tx += p.x + p.flow_x, s.ty += p.y + p.flow_y, ++s.n;
  }
  // Per square: mean position of its movable voxels and the mean of their objects' motions.
  std::map<Key, Sum> cells;
  for (size_t m = 0; m < movable.size(); ++m) {
    const LayerPoint& p = cloud.points[movable[m]];
    const Sum& ob = object[size_t(group_of[m])];
    Sum& c = cells[{long(std::floor(p.x / o.flow_cell_m)), long(std::floor(p.y / o.flow_cell_m))}];
    c.x += p.x, c.y += p.y, c.tx += (ob.x - ob.tx) / ob.n, c.ty += (ob.y - ob.ty) / ob.n, ++c.n;
  }
  std::vector<FlowArrow> arrows;
  for (const auto& [key, c] : cells) {
    const Eigen::Vector2d motion(c.tx / c.n, c.ty / c.n);
    if (motion.norm() < o.min_flow_m) continue;
    arrows.push_back({Eigen::Vector2d(c.x / c.n, c.y / c.n), motion});
  }
  return arrows;
}

StatusOr<cv::Mat> renderBev(const LayerCloud& cloud, const RenderOptions& o) {
  if (Status st = validateRenderOptions(o); !st.ok()) return st;
  if (!(cloud.resolution > 0)) return Status::error("cloud resolution must be > 0");
  const int size = imageSize(o);
  cv::Mat img(size, size, CV_8UC3, kBackground);
  const View view(o, size);
  if (o.draw_grid) drawGrid(img, view, o);
  drawVoxels(img, view, cloud, o);
  // Over the voxels: a BEV has ground almost everywhere, so a cost map underneath would be hidden.
  if (o.cost_map) drawCostMap(img, view, o);
  if (o.draw_flow) drawFlow(img, view, cloud, o);
  drawTrajectories(img, view, o);
  if (o.draw_ego) drawEgo(img, view, o);
  std::string title = o.title;
  if (title.empty() && !cloud.points.empty()) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "t = %.2f s  (%s)", double(cloud.points.front().t),
                  cloud.frame.empty() ? "?" : cloud.frame.c_str());
    title = buf;
  }
  if (!title.empty()) drawText(img, title, {10, 22}, size >= 400 ? 0.6 : 0.45);
  if (o.draw_legend) drawLegend(img, cloud, o);
  if (o.draw_scale_bar) drawScaleBar(img, o);
  return img;
}

StatusOr<cv::Mat> renderStrip(const std::vector<LayerCloud>& layers,
                              const std::vector<RenderOptions>& options) {
  if (layers.empty()) return Status::error("no layers to render");
  if (options.size() != 1 && options.size() != layers.size())
    return Status::error("need 1 or " + std::to_string(layers.size()) + " render options, got " +
                         std::to_string(options.size()));
  std::vector<cv::Mat> tiles;
  for (size_t i = 0; i < layers.size(); ++i) {
    const RenderOptions& o = options.size() == 1 ? options[0] : options[i];
    StatusOr<cv::Mat> rendered = renderBev(layers[i], o);
    if (!rendered.ok()) return rendered.status();
    cv::Mat tile = *std::move(rendered);
    if (!tiles.empty() && tile.rows != tiles[0].rows)
      return Status::error("layer " + std::to_string(i) + " renders at a different size");
    if (!tiles.empty()) tiles.push_back(cv::Mat(tile.rows, 4, CV_8UC3, cv::Scalar(255, 255, 255)));
    tiles.push_back(tile);
  }
  cv::Mat strip;
  cv::hconcat(tiles, strip);
  return strip;
}

std::vector<unsigned char> encodePng(const cv::Mat& image) {
  std::vector<unsigned char> bytes;
  if (!image.empty()) cv::imencode(".png", image, bytes);
  return bytes;
}

Status writePng(const cv::Mat& image, const std::string& path) {
  if (image.empty()) return Status::error("empty image");
  try {
    if (!cv::imwrite(path, image)) return Status::error("OpenCV could not write '" + path + "'");
  } catch (const cv::Exception& e) {
    return Status::error("OpenCV could not write '" + path + "': " + e.what());
  }
  return Status::success();
}

}  // namespace occ4d::render
