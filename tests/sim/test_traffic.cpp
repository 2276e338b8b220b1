// The real-span traffic mix: more standing vehicles and pedestrians and a wider spread of speeds
// than the default mix, which it leaves as it was.
#include <gtest/gtest.h>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/scene.hpp"

using namespace occ4d;
using namespace occ4d::sim;

namespace {

struct TrafficCounts {
  int vehicles = 0, still_vehicles = 0, pedestrians = 0, still_pedestrians = 0;
  double min_scene_still_share = 1.0, max_scene_still_share = 0.0;
};

/// Agents at the present (t = 0) of `scenes` scenes: how many stand still (< 0.5 m/s).
TrafficCounts countTraffic(TrafficMix mix, int scenes) {
  TrafficCounts c;
  for (int i = 0; i < scenes; ++i) {
    SceneParams p;
    p.traffic = mix;
    Rng rng(11, uint64_t(i));
    const Scene s = Scene::generate(p, rng, -3.0, 2.0, 0.1);
    int v = 0, still = 0;
    for (size_t k = 0; k < s.agents().size(); ++k) {
      const double speed = s.agentAt(k, 0.0).speed;
      if (s.agents()[k].cls == uint8_t(SemanticClass::kPedestrian)) {
        ++c.pedestrians;
        if (speed < 0.5) ++c.still_pedestrians;
      } else if (s.agents()[k].cls != uint8_t(SemanticClass::kBicycle)) {
        ++v;
        if (speed < 0.5) ++still;
      }
    }
    c.vehicles += v;
    c.still_vehicles += still;
    if (v > 0) {
      c.min_scene_still_share = std::min(c.min_scene_still_share, double(still) / v);
      c.max_scene_still_share = std::max(c.max_scene_still_share, double(still) / v);
    }
  }
  return c;
}

}  // namespace

TEST(Traffic, RealSpanStandsMoreAndSpreadsWider) {
  const TrafficCounts def = countTraffic(TrafficMix::kDefault, 20);
  const TrafficCounts span = countTraffic(TrafficMix::kRealSpan, 20);
  EXPECT_EQ(def.still_pedestrians, 0);  // the default pedestrians all walk
  EXPECT_GT(span.still_pedestrians, span.pedestrians / 10);
  EXPECT_GT(double(span.still_vehicles) / span.vehicles, double(def.still_vehicles) / def.vehicles);
  // Scenes from mostly moving to mostly standing (all agents here; occ4d-sim-stats, counting those
  // in the grid, finds 0-73 % per sequence against nuScenes' 34-52 % and PandaSet's 68-73 %).
  EXPECT_LT(span.min_scene_still_share, 0.35);
  EXPECT_GT(span.max_scene_still_share, 0.55);
  EXPECT_EQ(trafficName(*trafficFromName("real-span")), "real-span");
  EXPECT_FALSE(trafficFromName("fast").has_value());
}
