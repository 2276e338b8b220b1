#pragma once
// Pictures of time layers: bird's-eye views (BEV) of height-collapsed class colours with flow
// arrows, the ego footprint, planner trajectories and the planner's cost map; strips of future
// layers side by side; animations over time (GIF, MJPG .avi). Images are OpenCV BGR, CV_8UC3.

#include <Eigen/Core>
#include <limits>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/layer_cloud.hpp"
#include "occ4d/model/planning_defaults.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d::render {

/// A planner cost grid in the cloud's frame. cost(r, c) (CV_32F) covers the square cell
/// x ∈ origin.x + [r, r+1)·cell_m, y ∈ origin.y + [c, c+1)·cell_m: rows run along x, columns
/// along y. NaN cells are not drawn.
struct CostMap {
  cv::Mat cost;
  Eigen::Vector2d origin{-50.0, -50.0};
  double cell_m = 0.5;
  /// Colour range; both NaN = the finite min and max of `cost`.
  double min_cost = std::numeric_limits<double>::quiet_NaN();
  double max_cost = std::numeric_limits<double>::quiet_NaN();
};

struct RenderOptions {
  // View: a square of ±range_m around `center` (cloud frame), `heading_up` (rad, in the cloud
  // frame) pointing to the top of the image. For an ego-frame cloud the defaults put the ego in
  // the middle facing up, the usual BEV convention (x forward = up, y left = left).
  double range_m = 51.2;
  double px_per_m = 5.0;
  Eigen::Vector2d center{0.0, 0.0};
  double heading_up = 0.0;

  /// Voxels with probability below this are not drawn (the cloud may carry free voxels).
  double min_probability = 0.5;
  /// Fade each voxel's colour towards the background by its probability, so confident
  /// occupancy stands out from faint forecasts.
  bool shade_by_probability = true;

  // Flow: the motion of movable objects over the last dt, one arrow per flow_cell_m square
  // (flowArrows), flow_scale image metres per metre of motion.
  bool draw_flow = true;
  double flow_cell_m = 3.0;
  double flow_scale = 2.0;
  double min_flow_m = 0.05;

  // Ego footprint (the planner's: occ4d::kEgoLength x kEgoWidth), at its pose in the cloud frame.
  bool draw_ego = true;
  Eigen::Vector2d ego_xy{0.0, 0.0};
  double ego_yaw = 0.0;
  double ego_length_m = kEgoLength;
  double ego_width_m = kEgoWidth;

  /// Candidate trajectories (waypoints in the cloud frame); `chosen` indexes the winner, -1 none.
  std::vector<std::vector<Eigen::Vector2d>> trajectories;
  int chosen = -1;

  /// Drawn over the voxels, blended by cost_alpha; NaN cells leave the picture as it is.
  std::optional<CostMap> cost_map;
  double cost_alpha = 0.55;

  /// Text in the top-left corner; empty = "t = <layer time> s" from the points.
  std::string title;
  bool draw_grid = true;  ///< faint lines every 10 m of the cloud frame
  bool draw_legend = true;
  bool draw_scale_bar = true;
};

/// One BEV flow arrow: the mean position of a cell's movable voxels and their objects' motion
/// over the last dt (m, cloud frame).
struct FlowArrow {
  Eigen::Vector2d from;
  Eigen::Vector2d motion;
};
/// The arrows renderBev draws. Backward centripetal flow points from a voxel to its object's
/// centre at t - dt, so it is the object's motion plus the voxel's offset from the object's centre:
/// averaged per square it shows that offset (metres of arrow on a parked truck). So voxels are
/// grouped by where their flow points (voxel + flow: one object's previous centre), and each
/// object's motion is its voxels' mean position minus that mean target; a square's arrow is the
/// mean motion of its voxels. Squares moving less than min_flow_m get none.
std::vector<FlowArrow> flowArrows(const LayerCloud& cloud, const RenderOptions& options);

/// Checks the options (positive range/resolution, image at most 8192 px, a valid chosen index,
/// a CV_32F cost map). renderBev fails with the same message on the same conditions.
Status validateRenderOptions(const RenderOptions& options);

StatusOr<cv::Mat> renderBev(const LayerCloud& cloud, const RenderOptions& options);

/// Future layers side by side, each rendered with its own options (ego pose and trajectories
/// differ per time step); `options` has one entry (shared) or one per layer.
StatusOr<cv::Mat> renderStrip(const std::vector<LayerCloud>& layers,
                              const std::vector<RenderOptions>& options);

/// PNG bytes of an image (for the dashboard and for streaming).
std::vector<unsigned char> encodePng(const cv::Mat& image);
Status writePng(const cv::Mat& image, const std::string& path);

/// Animated GIF89a, looping, `delay_ms` per frame (GIF counts in 10 ms steps). Colours are mapped
/// to a fixed 256-colour palette (palette()) that holds the 17 class colours exactly, so class
/// colours survive; other colours get their nearest palette entry. All frames must be the same size.
Status writeGif(const std::vector<cv::Mat>& frames, const std::string& path, int delay_ms);
/// The GIF palette: 17 class colours (index = class), a 6×6×6 colour cube, then greys. RGB.
const std::vector<cv::Vec3b>& gifPaletteRgb();

/// Motion-JPEG .avi through OpenCV's built-in writer (no codec packages needed).
Status writeAvi(const std::vector<cv::Mat>& frames, const std::string& path, double fps);

}  // namespace occ4d::render
