#pragma once
// A real-looking street layer for the export, render and dashboard tests: a road (driveable
// surface) with sidewalks and terrain, a building front, trees, traffic cones, two cars and a
// pedestrian with backward flow, probabilities spread over [0.6, 1] for occupied voxels, and a
// slab of free voxels (p < 0.5) so both OctoMap states are exercised. Voxel centres on the
// 0.2 m grid of docs/DESIGN.md, ego (LiDAR) height convention: ground at z ≈ -1.8 m.

#include <cmath>
#include <random>

#include "occ4d/model/layer_cloud.hpp"

namespace occ4d::testing {

inline LayerCloud syntheticLayer(double t = 1.5, unsigned seed = 7, double res = 0.2) {
  LayerCloud cloud;
  cloud.resolution = res;
  cloud.frame = "world";
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> occupied(0.6f, 1.0f), free_p(0.02f, 0.45f);
  auto centre = [&](int i) { return float((i + 0.5) * res); };
  auto add = [&](int ix, int iy, int iz, int label, float fx, float fy, float p) {
    cloud.points.push_back({centre(ix), centre(iy), centre(iz), uint8_t(label), p, fx, fy, 0.f, float(t)});
  };
  const int ground = -9;  // z ≈ -1.7 m
  for (int ix = -100; ix < 100; ++ix)
    for (int iy = -40; iy < 40; ++iy) {
      const int a = std::abs(2 * iy + 1);                // symmetric about y = 0
      const int label = a < 40 ? 11 : a < 60 ? 13 : 14;  // road ±4 m, sidewalk to ±6 m, terrain
      add(ix, iy, ground, label, 0, 0, occupied(rng));
    }
  for (int ix = -90; ix < -20; ++ix)  // building front on the left, 3 voxels thick
    for (int iy = 34; iy < 37; ++iy)
      for (int iz = ground + 1; iz < 6; ++iz) add(ix, iy, iz, 15, 0, 0, occupied(rng));
  auto tree = [&](int cx, int cy) {
    for (int ix = -7; ix <= 7; ++ix)
      for (int iy = -7; iy <= 7; ++iy)
        for (int iz = -2; iz < 4; ++iz)
          if (ix * ix + iy * iy <= 49) add(cx + ix, cy + iy, iz, 16, 0, 0, occupied(rng));
  };
  tree(20, -33);
  tree(60, -33);
  for (int k = 0; k < 4; ++k)  // cones along the right lane edge
    for (int iz = ground + 1; iz < ground + 4; ++iz) add(-60 + 8 * k, -17, iz, 8, 0, 0, occupied(rng));
  auto car = [&](int x0, int y0, float fx, float fy, int label, int len, int wid, int hgt) {
    for (int ix = 0; ix < len; ++ix)
      for (int iy = 0; iy < wid; ++iy)
        for (int iz = 0; iz < hgt; ++iz) add(x0 + ix, y0 + iy, ground + 1 + iz, label, fx, fy, occupied(rng));
  };
  car(15, -15, -1.2f, 0.f, 4, 22, 9, 7);  // ahead in our lane, driving +x (backward flow -x)
  car(-40, 5, 1.0f, 0.f, 4, 22, 9, 7);    // oncoming in the other lane
  car(-5, 26, 0.f, -0.4f, 7, 3, 3, 9);    // pedestrian stepping off the left sidewalk
  for (int ix = -30; ix < 30; ++ix)       // free space seen above the road
    for (int iy = -10; iy < 10; ++iy) add(ix, iy, 6, 0, 0, 0, free_p(rng));
  return cloud;
}

}  // namespace occ4d::testing
