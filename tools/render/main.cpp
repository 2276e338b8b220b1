// occ4d-render: pictures of exported time layers without a server.
//   occ4d-render layer.pcd -o bev.png                 one BEV image
//   occ4d-render l0.pcd l1.pcd l2.pcd -o strip.png     future layers side by side
//   occ4d-render l*.pcd -o seq.gif  (or seq.avi)       an animation, one frame per layer
//   occ4d-render --demo -o docs/render_example.png     the built-in street scene

#include <CLI/CLI.hpp>
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include "demo_scene.hpp"
#include "occ4d/export/export.hpp"
#include "occ4d/render/render.hpp"

namespace {
using occ4d::LayerCloud;

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// "i,x,y" per line (trajectory index, waypoint in the cloud frame); '#' starts a comment.
occ4d::Status readTrajectories(const std::string& path, std::vector<std::vector<Eigen::Vector2d>>& out) {
  std::ifstream f(path);
  if (!f) return occ4d::Status::error("cannot open trajectories file '" + path + "'");
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    if (line.empty() || line[0] == '#') continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream ls(line);
    int i = -1;
    double x = NAN, y = NAN;
    if (!(ls >> i >> x >> y) || i < 0 || i > 100000 || !std::isfinite(x) || !std::isfinite(y))
      return occ4d::Status::error(path + ":" + std::to_string(n) + ": expected 'index,x,y'");
    if (out.size() <= size_t(i)) out.resize(size_t(i) + 1);
    out[size_t(i)].emplace_back(x, y);
  }
  return occ4d::Status::success();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"occ4d-render: BEV images, strips and animations of exported occ4d time layers (PCD/PLY)"};
  std::vector<std::string> inputs;
  std::string output;
  occ4d::render::RenderOptions o;
  std::vector<double> center, ego;
  double heading_deg = 0, resolution = 0, fps = 2;
  bool demo = false, no_ego = false, no_flow = false, no_legend = false, animate = false;
  int demo_steps = 4, delay_ms = 500;
  std::string trajectories_file;
  app.add_option("inputs", inputs, "PCD or PLY files written by occ4d export (one per layer)");
  app.add_option("-o,--output", output, "output .png (one layer or a strip), .gif or .avi (animation)")
      ->required();
  app.add_option("--range", o.range_m, "half width of the view (m)")->capture_default_str();
  app.add_option("--px-per-m", o.px_per_m, "image scale (pixels per metre)")->capture_default_str();
  app.add_option("--center", center, "view centre x,y in the cloud frame (m)")->delimiter(',')->expected(2);
  app.add_option("--heading-up", heading_deg, "direction (deg, cloud frame) drawn pointing up")
      ->capture_default_str();
  app.add_option("--ego", ego, "ego pose x,y,yaw_deg in the cloud frame")->delimiter(',')->expected(3);
  app.add_option("--min-probability", o.min_probability, "voxels below are not drawn")->capture_default_str();
  app.add_option("--resolution", resolution, "voxel edge (m); default: estimated from the points");
  app.add_option("--trajectories", trajectories_file,
                 "CSV of candidate trajectories: index,x,y per waypoint");
  app.add_option("--chosen", o.chosen, "index of the chosen trajectory (-1: none)")->capture_default_str();
  app.add_option("--title", o.title, "caption (default: layer time and frame)");
  app.add_flag("--no-ego", no_ego, "do not draw the ego footprint");
  app.add_flag("--no-flow", no_flow, "do not draw flow arrows");
  app.add_flag("--no-legend", no_legend, "do not draw the class legend");
  app.add_flag("--animate", animate, "with a .png output: ignored; .gif/.avi always animate");
  app.add_option("--delay-ms", delay_ms, "GIF frame delay (ms)")->capture_default_str();
  app.add_option("--fps", fps, "AVI frame rate")->capture_default_str();
  app.add_flag("--demo", demo, "render the built-in street scene instead of input files");
  app.add_option("--demo-steps", demo_steps,
                 "future layers in the demo (strip/animation); 1 = the t = 1 s layer alone")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  if (!center.empty()) o.center = {center[0], center[1]};
  if (!ego.empty()) {
    o.ego_xy = {ego[0], ego[1]};
    o.ego_yaw = ego[2] * M_PI / 180.0;
  }
  o.heading_up = heading_deg * M_PI / 180.0;
  o.draw_ego = !no_ego;
  o.draw_flow = !no_flow;
  o.draw_legend = !no_legend;
  if (!trajectories_file.empty()) {
    if (const occ4d::Status st = readTrajectories(trajectories_file, o.trajectories); !st.ok()) {
      std::cerr << "occ4d-render: " << st.message << "\n";
      return 2;
    }
  }

  // One (layer, options) pair per frame or tile.
  std::vector<LayerCloud> layers;
  std::vector<occ4d::render::RenderOptions> options;
  if (demo) {
    if (!inputs.empty()) {
      std::cerr << "occ4d-render: --demo takes no input files\n";
      return 2;
    }
    if (demo_steps < 1 || demo_steps > 12) {
      std::cerr << "occ4d-render: --demo-steps must be 1..12\n";
      return 2;
    }
    const bool single = endsWith(output, ".png") && demo_steps == 1;
    for (int k = 0; k < demo_steps; ++k) {
      layers.push_back(occ4d::render::demo::streetLayer(single ? 2 : k));
      occ4d::render::RenderOptions ok = o;
      occ4d::render::demo::addPlanning(layers.back(), single ? 2 : k, ok);
      if (!o.trajectories.empty()) {  // the user's trajectories replace the demo's candidates
        ok.trajectories = o.trajectories;
        ok.chosen = o.chosen;
      }
      if (center.empty()) ok.center = ok.ego_xy + Eigen::Vector2d(o.range_m * 0.35, 0.0);
      options.push_back(ok);
    }
  } else {
    if (inputs.empty()) {
      std::cerr << "occ4d-render: give input PCD/PLY files, or --demo (see --help)\n";
      return 2;
    }
    for (const std::string& in : inputs) {
      const auto cloud = endsWith(in, ".ply") ? occ4d::exporter::readPly(in) : occ4d::exporter::readPcd(in);
      if (!cloud.ok()) {
        std::cerr << "occ4d-render: " << cloud.status().message << "\n";
        return 1;
      }
      layers.push_back(*cloud);
      if (resolution > 0) layers.back().resolution = resolution;
      if (!(layers.back().resolution > 0))
        layers.back().resolution = 0.2;  // a single point: any size shows it
      options.push_back(o);
    }
  }

  if (endsWith(output, ".gif") || endsWith(output, ".avi")) {
    std::vector<cv::Mat> frames;
    for (size_t i = 0; i < layers.size(); ++i) {
      auto frame = occ4d::render::renderBev(layers[i], options[i]);
      if (!frame.ok()) {
        std::cerr << "occ4d-render: " << frame.status().message << "\n";
        return 2;
      }
      frames.push_back(*std::move(frame));
    }
    const occ4d::Status written = endsWith(output, ".gif") ? occ4d::render::writeGif(frames, output, delay_ms)
                                                           : occ4d::render::writeAvi(frames, output, fps);
    if (!written.ok()) {
      std::cerr << "occ4d-render: " << written.message << "\n";
      return 1;
    }
  } else if (endsWith(output, ".png")) {
    const auto img = layers.size() == 1 ? occ4d::render::renderBev(layers[0], options[0])
                                        : occ4d::render::renderStrip(layers, options);
    if (!img.ok()) {
      std::cerr << "occ4d-render: " << img.status().message << "\n";
      return 2;
    }
    if (const occ4d::Status st = occ4d::render::writePng(*img, output); !st.ok()) {
      std::cerr << "occ4d-render: " << st.message << "\n";
      return 1;
    }
  } else {
    std::cerr << "occ4d-render: output must end in .png, .gif or .avi\n";
    return 2;
  }
  std::cout << "wrote " << output << " (" << layers.size() << " layer" << (layers.size() == 1 ? "" : "s")
            << ")\n";
  return 0;
}
