#pragma once
// A real-looking layer for the export tests: ground (driveable surface, sidewalk), a building,
// vegetation, two cars and a pedestrian with backward flow, probabilities spread over (0, 1],
// some free voxels (p < 0.5). Voxel centres on the 0.2 m grid of DESIGN.md.

#include <cmath>
#include <random>

#include "occ4d/export/layer_cloud.hpp"

namespace occ4d::testing {

inline exporter::LayerCloud syntheticLayer(double t = 1.5, unsigned seed = 7, double res = 0.2) {
  exporter::LayerCloud cloud;
  cloud.resolution = res;
  cloud.frame = "world";
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> prob(0.05f, 1.0f);
  auto centre = [&](int i) { return float((i + 0.5) * res); };
  auto add = [&](int ix, int iy, int iz, int label, float fx, float fy, float p) {
    cloud.points.push_back({centre(ix), centre(iy), centre(iz), uint8_t(label), p, fx, fy, 0.f, float(t)});
  };
  for (int ix = -60; ix < 60; ix += 1)
    for (int iy = -20; iy < 20; iy += 1) add(ix, iy, -9, std::abs(iy) < 14 ? 11 : 13, 0, 0, prob(rng));
  for (int ix = 10; ix < 30; ++ix)  // building wall
    for (int iz = -8; iz < 5; ++iz) add(ix, 22, iz, 15, 0, 0, prob(rng));
  for (int ix = -40; ix < -30; ++ix)  // hedge
    for (int iz = -8; iz < -4; ++iz) add(ix, -22, iz, 16, 0, 0, prob(rng));
  auto car = [&](int x0, int y0, float fx, float fy, int label, int len, int wid, int hgt) {
    for (int ix = 0; ix < len; ++ix)
      for (int iy = 0; iy < wid; ++iy)
        for (int iz = 0; iz < hgt; ++iz) add(x0 + ix, y0 + iy, -8 + iz, label, fx, fy, prob(rng));
  };
  car(20, -8, -1.2f, 0.f, 4, 22, 9, 7);   // driving +x (backward flow points -x)
  car(-30, 4, 0.9f, 0.1f, 4, 22, 9, 7);   // oncoming
  car(5, 12, 0.f, -0.4f, 7, 3, 3, 9);     // pedestrian crossing
  return cloud;
}

}  // namespace occ4d::testing
