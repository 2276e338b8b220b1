// sensor_msgs/PointCloud2 samples of a LayerCloud and their DDS writers.

#include "occ4d/ros2/point_cloud.hpp"

#include <cmath>
#include <cstring>

namespace occ4d::ros2 {

const std::vector<PointFieldInfo>& layerFields() {
  static const std::vector<PointFieldInfo> fields = {{"x", 0, kPointFieldFloat32, 1},
                                                     {"y", 4, kPointFieldFloat32, 1},
                                                     {"z", 8, kPointFieldFloat32, 1},
                                                     {"label", 12, kPointFieldUint32, 1},
                                                     {"probability", 16, kPointFieldFloat32, 1},
                                                     {"flow_x", 20, kPointFieldFloat32, 1},
                                                     {"flow_y", 24, kPointFieldFloat32, 1},
                                                     {"flow_z", 28, kPointFieldFloat32, 1},
                                                     {"t", 32, kPointFieldFloat32, 1}};
  return fields;
}

std::vector<uint8_t> packLayer(const LayerCloud& cloud) {
  static_assert(sizeof(float) == 4, "PointCloud2 FLOAT32 fields");
  std::vector<uint8_t> data(cloud.points.size() * kPointStep);
  uint8_t* out = data.data();
  for (const LayerPoint& p : cloud.points) {
    const uint32_t label = p.label;
    const float f[9] = {p.x, p.y, p.z, 0.f, p.probability, p.flow_x, p.flow_y, p.flow_z, p.t};
    std::memcpy(out, f, sizeof f);  // x86/ARM little endian, as is_bigendian = false says
    std::memcpy(out + 12, &label, 4);
    out += kPointStep;
  }
  return data;
}

std::string layerTopic(int step) { return "rt/occ4d/layer_" + std::to_string(step); }

std::string frameIdOf(const std::string& frame) { return frame == "world" ? "occ4d_world" : "occ4d_ego"; }

std::string stepFrameId(const std::string& base, int step, double layer_dt) {
  if (step == 0) return base;
  return base + "_plus_" + std::to_string(std::lround(step * layer_dt * 1000.0)) + "ms";
}

}  // namespace occ4d::ros2
