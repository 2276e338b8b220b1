#include "occ4d/sim/observation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "occ4d/model/classes.hpp"

namespace occ4d::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;

bool isGroundClass(int c) {
  return c == int(SemanticClass::kDriveableSurface) || c == int(SemanticClass::kOtherFlat) ||
         c == int(SemanticClass::kSidewalk) || c == int(SemanticClass::kTerrain);
}
}  // namespace

namespace {
constexpr SensorModel kSensors[] = {SensorModel::kVoxel, SensorModel::kNuScenes32, SensorModel::kPandar64};
}  // namespace

std::optional<SensorModel> sensorFromName(const std::string& name) {
  for (const SensorModel s : kSensors)
    if (name == sensorName(s)) return s;
  return std::nullopt;
}

std::vector<std::string> sensorNames() {
  std::vector<std::string> names;
  for (const SensorModel s : kSensors) names.emplace_back(sensorName(s));
  return names;
}

const char* sensorName(SensorModel s) {
  switch (s) {
    case SensorModel::kNuScenes32:
      return "nuscenes32";
    case SensorModel::kPandar64:
      return "pandar64";
    case SensorModel::kVoxel:
      break;
  }
  return "voxel";
}

std::vector<double> sensorBeamElevations(SensorModel s) {
  std::vector<double> el;
  if (s == SensorModel::kNuScenes32) {
    // HDL-32E: 32 beams evenly from +10.67 to -30.67 deg.
    for (int k = 0; k < 32; ++k) el.push_back(10.67 - k * (41.34 / 31.0));
  } else if (s == SensorModel::kPandar64) {
    // Pandar64 (Hesai's manual, rounded): six wide beams above +2 deg, 0.167 deg steps from
    // +2 to -6 deg (the road ahead), 1 deg steps to -14, then -19 and -25.
    for (const double e : {15.0, 11.0, 8.0, 5.0, 3.0, 2.0}) el.push_back(e);
    for (int k = 1; k <= 48; ++k) el.push_back(2.0 - k * (8.0 / 48.0));
    for (int k = 1; k <= 8; ++k) el.push_back(-6.0 - k);
    el.push_back(-19.0);
    el.push_back(-25.0);
  }
  return el;
}

Status ObservationParams::isValid() const {
  std::string why;
  if (!(max_range > 0.0)) why += "max_range must be > 0; ";
  if (!(azimuth_resolution > 0.01 && elevation_resolution > 0.01))
    why += "angular resolutions must be > 0.01 deg; ";
  if (!(elevation_min < elevation_max && elevation_min >= -89.0 && elevation_max <= 89.0))
    why += "need -89 <= elevation_min < elevation_max <= 89 deg; ";
  for (double p : {dropout, far_dropout, false_positive_rate})
    if (!(p >= 0.0 && p <= 1.0)) {
      why += "dropout, far_dropout and false_positive_rate must be in [0, 1]; ";
      break;
    }
  if (!(flow_noise >= 0.0)) why += "flow_noise must be >= 0; ";
  if (why.empty()) return Status::success();
  return Status::error(why.substr(0, why.size() - 2));
}

std::vector<ObservedVoxel> observe(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                                   const std::vector<MovableFlow>& flows, const Eigen::Vector3f& sensor,
                                   float ground_z, const ObservationParams& params, Rng& rng) {
  std::vector<ObservedVoxel> out;
  auto flowOf = [&](uint32_t idx) -> Eigen::Vector3f {
    const auto it = std::lower_bound(flows.begin(), flows.end(), idx,
                                     [](const MovableFlow& f, uint32_t i) { return f.index < i; });
    return (it != flows.end() && it->index == idx) ? it->flow : Eigen::Vector3f::Zero();
  };
  if (!params.enabled) {
    out.reserve(semantics.size());
    for (const SemanticVoxel& v : semantics) out.push_back({v.index, v.label, 1.0f, flowOf(v.index)});
    return out;
  }

  const int n_az = int(std::ceil(360.0 / params.azimuth_resolution));
  const int n_el =
      int(std::ceil((params.elevation_max - params.elevation_min) / params.elevation_resolution));
  const double az_res = params.azimuth_resolution * kDeg, el_res = params.elevation_resolution * kDeg;
  const double el_min = params.elevation_min * kDeg;
  std::vector<float> depth(size_t(n_az) * size_t(n_el), std::numeric_limits<float>::infinity());
  const double half_edge = 0.5 * double(grid.voxel_size.maxCoeff());

  struct Polar {
    double range, horizontal, az, el;
  };
  auto polar = [&](uint32_t idx) {
    const Eigen::Vector3d d = (grid.centerOfIndex(idx) - sensor).cast<double>();
    const double h = std::hypot(d.x(), d.y());
    return Polar{d.norm(), h, std::atan2(d.y(), d.x()), std::atan2(d.z(), h)};
  };
  auto azBin = [&](double az) {
    int b = int(std::floor((az + M_PI) / az_res));
    return ((b % n_az) + n_az) % n_az;
  };
  auto elBin = [&](double el) { return int(std::floor((el - el_min) / el_res)); };

  std::vector<Polar> pol(semantics.size());
  for (size_t i = 0; i < semantics.size(); ++i) pol[i] = polar(semantics[i].index);

  if (params.occlusion) {
    for (size_t i = 0; i < semantics.size(); ++i) {
      if (isGroundClass(semantics[i].label)) continue;
      const Polar& p = pol[i];
      if (p.horizontal > params.max_range + 2.0 || p.range < 1e-3) continue;
      // Angular half-size of the voxel as seen from the sensor (capped for voxels at the sensor).
      const double alpha = std::min(0.5, std::asin(std::min(1.0, half_edge / p.range)));
      const double alpha_az = std::min(M_PI, alpha / std::max(std::cos(p.el), 0.05));
      const int e0 = std::max(0, elBin(p.el - alpha)), e1 = std::min(n_el - 1, elBin(p.el + alpha));
      const int a_span = int(std::ceil(alpha_az / az_res));
      const int a_mid = azBin(p.az);
      const float r = float(p.range);
      for (int e = e0; e <= e1; ++e)
        for (int da = -a_span; da <= a_span; ++da) {
          const int a = ((a_mid + da) % n_az + n_az) % n_az;
          float& d = depth[size_t(a) * size_t(n_el) + size_t(e)];
          d = std::min(d, r);
        }
    }
  }

  // Scan rings: the horizontal radii at which the sensor's downward beams meet the ground plane.
  std::vector<double> rings;
  const double sensor_height = double(sensor.z()) - double(ground_z);
  if (sensor_height > 0.1)
    for (const double el : sensorBeamElevations(params.sensor))
      if (el < -0.05) rings.push_back(sensor_height / std::tan(-el * kDeg));
  std::sort(rings.begin(), rings.end());
  const double half_x = 0.5 * double(grid.voxel_size.x()), half_y = 0.5 * double(grid.voxel_size.y());
  auto onARing = [&](const Polar& p) {
    // The voxel's radial extent seen from the sensor: its square's half-width along the ray.
    const double half = half_x * std::fabs(std::cos(p.az)) + half_y * std::fabs(std::sin(p.az));
    const auto it = std::lower_bound(rings.begin(), rings.end(), p.horizontal - half);
    return it != rings.end() && *it <= p.horizontal + half;
  };

  const float tolerance = float(2.0 * half_edge * 1.5);
  size_t seen = 0;
  for (size_t i = 0; i < semantics.size(); ++i) {
    const Polar& p = pol[i];
    if (p.horizontal > params.max_range) continue;
    const int e = elBin(p.el);
    if (e < 0 || e >= n_el) continue;  // outside the field of view
    if (!rings.empty() && isGroundClass(semantics[i].label) && !onARing(p)) continue;
    if (params.occlusion) {
      const float d = depth[size_t(azBin(p.az)) * size_t(n_el) + size_t(e)];
      if (float(p.range) > d + tolerance) continue;
    }
    ++seen;
    const double q = p.horizontal / params.max_range;
    if (rng.bernoulli(params.dropout + params.far_dropout * q * q)) continue;
    ObservedVoxel o;
    o.index = semantics[i].index;
    o.cls = semantics[i].label;
    o.probability = float(std::clamp(0.95 - 0.3 * q, 0.5, 1.0));
    if (isMovableClass(o.cls)) {
      const Eigen::Vector3f f = flowOf(o.index);
      o.flow = f + Eigen::Vector3f(float(rng.normal(0.0, params.flow_noise)),
                                   float(rng.normal(0.0, params.flow_noise)),
                                   float(rng.normal(0.0, params.flow_noise)));
    }
    out.push_back(o);
  }

  // False positives: ghost returns a little above the ground, in free space within range.
  const int n_fp = rng.poisson(params.false_positive_rate * double(seen));
  const int z_ground = std::clamp(grid.cellOf(Eigen::Vector3f(sensor.x(), sensor.y(), ground_z - 0.01f)).z(),
                                  0, grid.dims.z() - 1);
  static const uint8_t kGhostClasses[] = {
      uint8_t(SemanticClass::kCar),        uint8_t(SemanticClass::kPedestrian),
      uint8_t(SemanticClass::kVegetation), uint8_t(SemanticClass::kManmade),
      uint8_t(SemanticClass::kBarrier),    uint8_t(SemanticClass::kTrafficCone)};
  std::vector<ObservedVoxel> ghosts;
  for (int k = 0; k < n_fp; ++k) {
    const double r = params.max_range * std::sqrt(rng.uniform());
    const double az = rng.uniform(-M_PI, M_PI);
    const Eigen::Vector3f p =
        sensor + Eigen::Vector3f(float(r * std::cos(az)), float(r * std::sin(az)), 0.0f);
    Eigen::Vector3i c = grid.cellOf(p);
    c.z() = std::min(grid.dims.z() - 1, z_ground + rng.uniformInt(1, 3));
    const uint8_t cls = kGhostClasses[rng.uniformInt(0, 5)];
    const float prob = float(rng.uniform(0.5, 0.7));
    const Eigen::Vector3f flow =
        isMovableClass(cls) ? Eigen::Vector3f(float(rng.normal(0.0, 0.3)), float(rng.normal(0.0, 0.3)), 0.0f)
                            : Eigen::Vector3f::Zero();
    if (!grid.containsCell(c)) continue;
    ghosts.push_back({grid.linearIndex(c), cls, prob, flow});
  }
  // Ghosts only where nothing is: merge into the sorted list, dropping collisions.
  std::sort(ghosts.begin(), ghosts.end(),
            [](const ObservedVoxel& a, const ObservedVoxel& b) { return a.index < b.index; });
  std::vector<ObservedVoxel> merged;
  merged.reserve(out.size() + ghosts.size());
  size_t gi = 0;
  auto occupiedInTruth = [&](uint32_t idx) {
    return std::binary_search(
        semantics.begin(), semantics.end(), SemanticVoxel{idx, 0},
        [](const SemanticVoxel& a, const SemanticVoxel& b) { return a.index < b.index; });
  };
  for (const ObservedVoxel& o : out) {
    while (gi < ghosts.size() && ghosts[gi].index < o.index) {
      if (!occupiedInTruth(ghosts[gi].index) && (merged.empty() || merged.back().index != ghosts[gi].index))
        merged.push_back(ghosts[gi]);
      ++gi;
    }
    if (gi < ghosts.size() && ghosts[gi].index == o.index) ++gi;
    if (merged.empty() || merged.back().index != o.index) merged.push_back(o);
  }
  for (; gi < ghosts.size(); ++gi)
    if (!occupiedInTruth(ghosts[gi].index) && (merged.empty() || merged.back().index != ghosts[gi].index))
      merged.push_back(ghosts[gi]);
  return merged;
}

}  // namespace occ4d::sim
