#include "occ4d/sim/observation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "observation_internal.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/sim/scene.hpp"

namespace occ4d::sim {

namespace {
constexpr double kDeg = M_PI / 180.0;
constexpr SensorModel kSensors[] = {SensorModel::kVoxel, SensorModel::kNuScenes32, SensorModel::kPandar64,
                                    SensorModel::kNuScenes32Rays, SensorModel::kPandar64Rays};
}  // namespace

bool isGroundClass(int c) {
  return c == int(SemanticClass::kDriveableSurface) || c == int(SemanticClass::kOtherFlat) ||
         c == int(SemanticClass::kSidewalk) || c == int(SemanticClass::kTerrain);
}

double groundSurfaceOffset(int c) { return c == int(SemanticClass::kSidewalk) ? kSidewalkKerb : 0.0; }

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
    case SensorModel::kNuScenes32Rays:
      return "nuscenes32-rays";
    case SensorModel::kPandar64Rays:
      return "pandar64-rays";
    case SensorModel::kVoxel:
      break;
  }
  return "voxel";
}

bool castsRays(SensorModel s) { return s == SensorModel::kNuScenes32Rays || s == SensorModel::kPandar64Rays; }

std::vector<double> sensorBeamElevations(SensorModel s) {
  std::vector<double> el;
  if (s == SensorModel::kNuScenes32 || s == SensorModel::kNuScenes32Rays) {
    // HDL-32E: 32 beams evenly from +10.67 to -30.67 deg.
    for (int k = 0; k < 32; ++k) el.push_back(10.67 - k * (41.34 / 31.0));
  } else if (s == SensorModel::kPandar64 || s == SensorModel::kPandar64Rays) {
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

LidarPreset lidarPreset(SensorModel s) {
  LidarPreset p;
  p.elevations_deg = sensorBeamElevations(s);
  if (s == SensorModel::kNuScenes32 || s == SensorModel::kNuScenes32Rays) {
    // nuScenes runs its HDL-32E at 20 Hz: 1080 (+-10) points per ring (the nuScenes paper),
    // i.e. 360 / 1080 = 0.333 deg; "up to 70 m" range; Velodyne's blind zone is about 1 m.
    p.azimuth_step_deg = 1.0 / 3.0;
    p.rate_hz = 20.0;
    p.min_range = 1.0;
    p.max_range = 70.0;
  } else if (s == SensorModel::kPandar64 || s == SensorModel::kPandar64Rays) {
    // PandaSet's Pandar64 at 10 Hz: 0.2 deg (1800 firings per ring); 0.3-200 m (Hesai's manual).
    p.azimuth_step_deg = 0.2;
    p.rate_hz = 10.0;
    p.min_range = 0.3;
    p.max_range = 200.0;
  }
  return p;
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
  if (!(range_noise >= 0.0 && range_noise <= 1.0)) why += "range_noise must be in [0, 1] m; ";
  if (why.empty()) return Status::success();
  return Status::error(why.substr(0, why.size() - 2));
}

Eigen::Vector3f flowOf(const std::vector<MovableFlow>& flows, uint32_t idx) {
  const auto it = std::lower_bound(flows.begin(), flows.end(), idx,
                                   [](const MovableFlow& f, uint32_t i) { return f.index < i; });
  return (it != flows.end() && it->index == idx) ? it->flow : Eigen::Vector3f::Zero();
}

Eigen::Vector3f flowNoise(double sd, Rng& rng) {
  if (sd <= 0.0) return Eigen::Vector3f::Zero();
  const float x = float(rng.normal(0.0, sd)), y = float(rng.normal(0.0, sd)), z = float(rng.normal(0.0, sd));
  return {x, y, z};
}

namespace {

/// With the observation model off: every ground-truth voxel, certain, with its true flow.
std::vector<ObservedVoxel> perfectObservation(const std::vector<SemanticVoxel>& semantics,
                                              const std::vector<MovableFlow>& flows) {
  std::vector<ObservedVoxel> out;
  out.reserve(semantics.size());
  for (const SemanticVoxel& v : semantics) out.push_back({v.index, v.label, 1.0f, flowOf(flows, v.index)});
  return out;
}

/// A voxel centre as the sensor sees it: range, horizontal range, azimuth and elevation (rad).
struct Polar {
  double range, horizontal, az, el;
};

Polar polarOf(const GridSpec& grid, const Eigen::Vector3f& sensor, uint32_t idx) {
  const Eigen::Vector3d d = (grid.centerOfIndex(idx) - sensor).cast<double>();
  const double h = std::hypot(d.x(), d.y());
  return Polar{d.norm(), h, std::atan2(d.y(), d.x()), std::atan2(d.z(), h)};
}

/// The sensor's range image: per (azimuth, elevation) bin of the field of view, the range of the
/// nearest occluder (infinity where none).
class RangeImage {
 public:
  explicit RangeImage(const ObservationParams& params)
      : n_az_(int(std::ceil(360.0 / params.azimuth_resolution))),
        n_el_(int(std::ceil((params.elevation_max - params.elevation_min) / params.elevation_resolution))),
        az_res_(params.azimuth_resolution * kDeg),
        el_res_(params.elevation_resolution * kDeg),
        el_min_(params.elevation_min * kDeg),
        depth_(size_t(n_az_) * size_t(n_el_), std::numeric_limits<float>::infinity()) {}

  int azimuthBins() const { return n_az_; }
  int elevationBins() const { return n_el_; }
  double azimuthResolution() const { return az_res_; }
  /// The azimuth bin of `az` (wrapped into [0, azimuthBins())).
  int azBin(double az) const {
    int b = int(std::floor((az + M_PI) / az_res_));
    return ((b % n_az_) + n_az_) % n_az_;
  }
  /// The elevation bin of `el`; outside [0, elevationBins()) when outside the field of view.
  int elBin(double el) const { return int(std::floor((el - el_min_) / el_res_)); }
  float& depth(int a, int e) { return depth_[size_t(a) * size_t(n_el_) + size_t(e)]; }
  float depth(int a, int e) const { return depth_[size_t(a) * size_t(n_el_) + size_t(e)]; }

 private:
  int n_az_, n_el_;
  double az_res_, el_res_, el_min_;
  std::vector<float> depth_;
};

/// Every non-ground voxel within range casts its range over the bins its angular extent covers
/// (the nearest wins), so that what lies behind it is occluded.
void castOccluders(RangeImage& image, const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                   const std::vector<Polar>& pol, const ObservationParams& params) {
  const double half_edge = 0.5 * double(grid.voxel_size.maxCoeff());
  const int n_az = image.azimuthBins(), n_el = image.elevationBins();
  for (size_t i = 0; i < semantics.size(); ++i) {
    if (isGroundClass(semantics[i].label)) continue;
    const Polar& p = pol[i];
    if (p.horizontal > params.max_range + 2.0 || p.range < 1e-3) continue;
    // Angular half-size of the voxel as seen from the sensor (capped for voxels at the sensor).
    const double alpha = std::min(0.5, std::asin(std::min(1.0, half_edge / p.range)));
    const double alpha_az = std::min(M_PI, alpha / std::max(std::cos(p.el), 0.05));
    const int e0 = std::max(0, image.elBin(p.el - alpha)), e1 = std::min(n_el - 1, image.elBin(p.el + alpha));
    const int a_span = int(std::ceil(alpha_az / image.azimuthResolution()));
    const int a_mid = image.azBin(p.az);
    const float r = float(p.range);
    for (int e = e0; e <= e1; ++e)
      for (int da = -a_span; da <= a_span; ++da) {
        const int a = ((a_mid + da) % n_az + n_az) % n_az;
        float& d = image.depth(a, e);
        d = std::min(d, r);
      }
  }
}

/// Scan rings: the horizontal radii at which the sensor's downward beams meet the ground plane,
/// sorted; none for the voxel sensor (every ground voxel seen) or a sensor at the ground.
std::vector<double> scanRings(const Eigen::Vector3f& sensor, float ground_z, SensorModel model) {
  std::vector<double> rings;
  const double sensor_height = double(sensor.z()) - double(ground_z);
  if (sensor_height > 0.1)
    for (const double el : sensorBeamElevations(model))
      if (el < -0.05) rings.push_back(sensor_height / std::tan(-el * kDeg));
  std::sort(rings.begin(), rings.end());
  return rings;
}

/// Whether a scan ring crosses the voxel at `p`: the voxel's radial extent seen from the sensor
/// (its square's half-width along the ray) covers one.
bool onARing(const std::vector<double>& rings, const GridSpec& grid, const Polar& p) {
  const double half_x = 0.5 * double(grid.voxel_size.x()), half_y = 0.5 * double(grid.voxel_size.y());
  const double half = half_x * std::fabs(std::cos(p.az)) + half_y * std::fabs(std::sin(p.az));
  const auto it = std::lower_bound(rings.begin(), rings.end(), p.horizontal - half);
  return it != rings.end() && *it <= p.horizontal + half;
}

/// What the sensor sees of the ground truth: each voxel's polar position (in `semantics` order),
/// the range image its occluders cast, and the scan rings on the ground.
struct SensorView {
  std::vector<Polar> polar;
  RangeImage image;
  std::vector<double> rings;
};

SensorView viewFrom(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                    const Eigen::Vector3f& sensor, float ground_z, const ObservationParams& params) {
  SensorView view{std::vector<Polar>(semantics.size()), RangeImage(params), {}};
  for (size_t i = 0; i < semantics.size(); ++i) view.polar[i] = polarOf(grid, sensor, semantics[i].index);
  if (params.occlusion) castOccluders(view.image, grid, semantics, view.polar, params);
  view.rings = scanRings(sensor, ground_z, params.sensor);
  return view;
}

/// The true voxels the sensor returns, in `semantics` order: within range and the field of view,
/// ground only where a scan ring crosses it, not behind an occluder, and not dropped (more often
/// far away); movable ones with noisy flow. `*seen` counts those that passed before the dropout.
std::vector<ObservedVoxel> trueReturns(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                                       const std::vector<MovableFlow>& flows, const SensorView& view,
                                       const ObservationParams& params, Rng& rng, size_t* seen) {
  const double half_edge = 0.5 * double(grid.voxel_size.maxCoeff());
  const float tolerance = float(2.0 * half_edge * 1.5);
  const int n_el = view.image.elevationBins();
  std::vector<ObservedVoxel> out;
  for (size_t i = 0; i < semantics.size(); ++i) {
    const Polar& p = view.polar[i];
    if (p.horizontal > params.max_range) continue;
    const int e = view.image.elBin(p.el);
    if (e < 0 || e >= n_el) continue;  // outside the field of view
    if (!view.rings.empty() && isGroundClass(semantics[i].label) && !onARing(view.rings, grid, p)) continue;
    if (params.occlusion) {
      const float d = view.image.depth(view.image.azBin(p.az), e);
      if (float(p.range) > d + tolerance) continue;
    }
    ++*seen;
    const double q = p.horizontal / params.max_range;
    if (rng.bernoulli(params.dropout + params.far_dropout * q * q)) continue;
    ObservedVoxel o;
    o.index = semantics[i].index;
    o.cls = semantics[i].label;
    o.probability = float(std::clamp(0.95 - 0.3 * q, 0.5, 1.0));
    if (isMovableClass(o.cls)) {
      const Eigen::Vector3f f = flowOf(flows, o.index);
      o.flow = f + Eigen::Vector3f(float(rng.normal(0.0, params.flow_noise)),
                                   float(rng.normal(0.0, params.flow_noise)),
                                   float(rng.normal(0.0, params.flow_noise)));
    }
    out.push_back(o);
  }
  return out;
}

}  // namespace

namespace {
constexpr uint8_t kGhostClasses[] = {
    uint8_t(SemanticClass::kCar),        uint8_t(SemanticClass::kPedestrian),
    uint8_t(SemanticClass::kVegetation), uint8_t(SemanticClass::kManmade),
    uint8_t(SemanticClass::kBarrier),    uint8_t(SemanticClass::kTrafficCone)};

}  // namespace

// A ghost that lands outside the grid is dropped after its draws.
std::vector<ObservedVoxel> ghostReturns(const GridSpec& grid, const Eigen::Vector3f& sensor, float ground_z,
                                        const ObservationParams& params, size_t seen, Rng& rng) {
  const int n_fp = rng.poisson(params.false_positive_rate * double(seen));
  const int z_ground = std::clamp(grid.cellOf(Eigen::Vector3f(sensor.x(), sensor.y(), ground_z - 0.01f)).z(),
                                  0, grid.dims.z() - 1);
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
  std::sort(ghosts.begin(), ghosts.end(),
            [](const ObservedVoxel& a, const ObservedVoxel& b) { return a.index < b.index; });
  return ghosts;
}

// A ghost on a true voxel, on a return or on another ghost is dropped.
std::vector<ObservedVoxel> mergeGhosts(const std::vector<ObservedVoxel>& returns,
                                       const std::vector<ObservedVoxel>& ghosts,
                                       const std::vector<SemanticVoxel>& semantics) {
  std::vector<ObservedVoxel> merged;
  merged.reserve(returns.size() + ghosts.size());
  size_t gi = 0;
  auto occupiedInTruth = [&](uint32_t idx) {
    return std::binary_search(
        semantics.begin(), semantics.end(), SemanticVoxel{idx, 0},
        [](const SemanticVoxel& a, const SemanticVoxel& b) { return a.index < b.index; });
  };
  for (const ObservedVoxel& o : returns) {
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

std::vector<ObservedVoxel> observe(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                                   const std::vector<MovableFlow>& flows, const Eigen::Vector3f& sensor,
                                   float ground_z, const ObservationParams& params, Rng& rng) {
  if (!params.enabled) return perfectObservation(semantics, flows);
  if (castsRays(params.sensor))
    return rayCastSweep(grid, semantics, flows, sensor, ground_z, params, rng).voxels;
  const SensorView view = viewFrom(grid, semantics, sensor, ground_z, params);
  size_t seen = 0;
  const std::vector<ObservedVoxel> returns = trueReturns(grid, semantics, flows, view, params, rng, &seen);
  const std::vector<ObservedVoxel> ghosts = ghostReturns(grid, sensor, ground_z, params, seen, rng);
  return mergeGhosts(returns, ghosts, semantics);
}

Sweep observeSweep(const GridSpec& grid, const std::vector<SemanticVoxel>& semantics,
                   const std::vector<MovableFlow>& flows, const Eigen::Vector3f& sensor, float ground_z,
                   const ObservationParams& params, Rng& rng) {
  if (params.enabled && castsRays(params.sensor))
    return rayCastSweep(grid, semantics, flows, sensor, ground_z, params, rng);
  return Sweep{observe(grid, semantics, flows, sensor, ground_z, params, rng), {}};
}

}  // namespace occ4d::sim
