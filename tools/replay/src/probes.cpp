#include "occ4d/replay/probes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "occ4d/model/classes.hpp"

namespace occ4d::replay {

namespace {

constexpr double kParkedMaxDisplacement = 0.5;  // m over the sequence's history
constexpr double kMovingMinSpeed = 2.0;         // m/s

/// Centre of each instance's (inflated) voxels in one frame, in that sequence's present frame.
std::map<uint32_t, Eigen::Vector3d> instanceCentres(const sim::FrameData& f, const GridSpec& grid,
                                                    uint8_t cls) {
  std::map<uint32_t, std::pair<Eigen::Vector3d, int>> sum;
  for (const sim::MovableLabel& m : f.movable) {
    if (m.cls != cls) continue;
    auto& [s, n] = sum.try_emplace(m.instance, Eigen::Vector3d::Zero(), 0).first->second;
    s += grid.centerOfIndex(m.index).cast<double>();
    ++n;
  }
  std::map<uint32_t, Eigen::Vector3d> out;
  for (const auto& [id, sn] : sum) out[id] = sn.first / double(sn.second);
  return out;
}

std::set<uint32_t> reportedAs(const sim::SequenceData& seq, int t, uint8_t cls) {
  std::set<uint32_t> out;
  for (const sim::ObservedData& o : seq.observed)
    if (o.t == t)
      for (const sim::ObservedVoxel& v : o.voxels)
        if (v.cls == cls) out.insert(v.index);
  return out;
}

/// The frame a replay of `seq` publishes last: its newest observation (t > 0 in a set imported
/// with --observe-all), which is what "now" means to the server afterwards. Picking the cars at
/// the present instead asked the server about frame t = 0 at the time of frame t = 4: after the
/// real sequence's replay a parked car's voxel seen at t = 0 answered free, as the last sweep's
/// rays, from 15 m further on, passed through that part of its coarse cell.
int newestObservedT(const sim::SequenceData& seq) {
  int t_now = 0;
  bool any = false;
  for (const sim::ObservedData& o : seq.observed)
    if (!any || o.t > t_now) {
      t_now = o.t;
      any = true;
    }
  return t_now;
}

void pickCars(const sim::SequenceData& seq, Probes& out) {
  const uint8_t car = uint8_t(SemanticClass::kCar);
  const int t_now = newestObservedT(seq);
  const sim::FrameData* present = seq.frameAt(t_now);
  if (!present || !present->has_instances) {
    out.missing.push_back(
        "the last sequence has no ground truth with instance ids at its newest observation (t = " +
        std::to_string(t_now) + ")");
    return;
  }
  const auto now = instanceCentres(*present, seq.grid, car);
  const std::set<uint32_t> seen_now = reportedAs(seq, t_now, car),
                           seen_before = reportedAs(seq, t_now - 1, car);
  const int one_second = int(std::lround(1.0 / seq.dt));
  const sim::FrameData* later = seq.frameAt(t_now + one_second);
  const auto in_1s = later ? instanceCentres(*later, seq.grid, car) : std::map<uint32_t, Eigen::Vector3d>{};
  const Eigen::Isometry3d& T = seq.T_world_present;
  double best_parked = std::numeric_limits<double>::infinity(), best_speed = kMovingMinSpeed;
  for (const auto& [id, c0] : now) {
    // Displacement over the history: where the instance was at the oldest frame it is in.
    double moved = 0.0, span = 0.0;
    int frames_seen = 0;
    for (int t = t_now - seq.history; t < t_now; ++t) {
      const sim::FrameData* f = seq.frameAt(t);
      if (!f) continue;
      const auto c = instanceCentres(*f, seq.grid, car);
      auto it = c.find(id);
      if (it == c.end()) continue;
      ++frames_seen;
      if (span == 0.0) {
        moved = (c0 - it->second).head<2>().norm();
        span = present->stamp - f->stamp;
      }
    }
    if (frames_seen == 0 || span <= 0.0) continue;
    // The instance's voxels the present observation reports as car (nearest the ego first).
    std::vector<uint32_t> reported, reported_twice;
    for (const sim::MovableLabel& m : present->movable)
      if (m.instance == id && seen_now.count(m.index)) {
        reported.push_back(m.index);
        if (seen_before.count(m.index)) reported_twice.push_back(m.index);
      }
    if (reported.empty()) continue;
    auto nearest = [&](const std::vector<uint32_t>& v) {
      return *std::min_element(v.begin(), v.end(), [&](uint32_t a, uint32_t b) {
        return seq.grid.centerOfIndex(a).head<2>().norm() < seq.grid.centerOfIndex(b).head<2>().norm();
      });
    };
    const double speed = moved / span;
    if (moved < kParkedMaxDisplacement && frames_seen == seq.history) {
      const uint32_t idx = nearest(reported_twice.empty() ? reported : reported_twice);
      const double d = seq.grid.centerOfIndex(idx).head<2>().norm();
      if (d < best_parked) {
        best_parked = d;
        Probe p;
        p.instance = id;
        p.world = T * seq.grid.centerOfIndex(idx).cast<double>();
        p.speed_mps = speed;
        p.why = "car instance " + std::to_string(id) + " moved " + std::to_string(moved) + " m in " +
                std::to_string(span) +
                " s; this voxel of it is reported as car by the newest observation (t = " +
                std::to_string(t_now) + ")" + (reported_twice.empty() ? "" : " and the one before");
        out.parked_car = p;
      }
    } else if (speed > best_speed) {
      best_speed = speed;
      const uint32_t idx = nearest(reported);
      Probe p;
      p.instance = id;
      p.world = T * seq.grid.centerOfIndex(idx).cast<double>();
      p.speed_mps = speed;
      if (auto it = in_1s.find(id); it != in_1s.end())
        p.world_in_1s = T * (seq.grid.centerOfIndex(idx).cast<double>() + (it->second - c0));
      p.why = "car instance " + std::to_string(id) + " at " + std::to_string(speed) +
              " m/s over the history; this voxel of it is reported as car by the newest observation (t = " +
              std::to_string(t_now) + ")";
      out.moving_car = p;
    }
  }
  if (!out.parked_car)
    out.missing.push_back("no parked car (moved < 0.5 m) reported by the newest observation");
  if (!out.moving_car) out.missing.push_back("no car faster than 2 m/s reported by the newest observation");
}

void pickUnobserved(const std::vector<sim::SequenceData>& set, Probes& out) {
  struct Obs {
    Eigen::Isometry3f T_ego_world;
    GridSpec grid;
    OccupancyGrid occ;
    std::vector<uint8_t> reported;  // per cell
  };
  std::vector<Obs> obs;
  bool any_mask = false;
  for (const sim::SequenceData& seq : set)
    for (const sim::ObservedData& o : seq.observed) {
      const ObservedFrame f = sim::toObservedFrame(seq, o.t);
      Obs b{f.T_world_ego.inverse().cast<float>(), f.grid, f.occupancy,
            std::vector<uint8_t>(size_t(f.grid.numVoxels()), 0)};
      for (const VoxelReport& v : f.occupancy.voxels) b.reported[v.index] = 1;
      any_mask = any_mask || !f.occupancy.coversWholeGrid();
      obs.push_back(std::move(b));
    }
  if (!any_mask) {
    out.missing.push_back(
        "the set's observations carry no observed-cell mask: every cell of their grids counts as observed");
    return;
  }
  const sim::SequenceData& last = set.back();
  const GridSpec& g = last.grid;
  const Eigen::Isometry3f T_world_present = last.T_world_present.cast<float>();
  // Road height in the present frame: the median height of its driveable surface.
  std::vector<float> road_z;
  if (const sim::FrameData* present = last.frameAt(0))
    for (const sim::SemanticVoxel& v : present->semantics)
      if (v.label == uint8_t(SemanticClass::kDriveableSurface))
        road_z.push_back(g.centerOfIndex(v.index).z());
  if (road_z.empty()) {
    out.missing.push_back(
        "the last sequence's present has no driveable surface to place the unobserved probe above");
    return;
  }
  std::nth_element(road_z.begin(), road_z.begin() + long(road_z.size() / 2), road_z.end());
  const float road = road_z[road_z.size() / 2];
  std::vector<uint8_t> seen(size_t(g.numVoxels()), 0);
  for (uint32_t i = 0; i < uint32_t(g.numVoxels()); ++i) {
    const Eigen::Vector3f w = T_world_present * g.centerOfIndex(i);
    for (const Obs& b : obs) {
      const Eigen::Vector3i c = b.grid.cellOf(b.T_ego_world * w);
      if (!b.grid.containsCell(c)) continue;
      const uint32_t j = b.grid.linearIndex(c);
      if (b.reported[j] || b.occ.observed(j)) {
        seen[i] = 1;
        break;
      }
    }
  }
  double best = std::numeric_limits<double>::infinity();
  uint32_t best_index = 0;
  for (int x = 1; x + 1 < g.dims.x(); ++x)
    for (int y = 1; y + 1 < g.dims.y(); ++y)
      for (int z = 1; z + 1 < g.dims.z(); ++z) {
        const Eigen::Vector3f c = g.centerOfCell({x, y, z});
        if (c.z() < road + 0.5f || c.z() > road + 2.5f) continue;
        const double d = c.head<2>().norm();
        if (d >= best) continue;
        bool clear = true;
        for (int dx = -1; dx <= 1 && clear; ++dx)
          for (int dy = -1; dy <= 1 && clear; ++dy)
            for (int dz = -1; dz <= 1 && clear; ++dz) clear = !seen[g.linearIndex({x + dx, y + dy, z + dz})];
        if (!clear) continue;
        best = d;
        best_index = g.linearIndex({x, y, z});
      }
  if (!std::isfinite(best)) {
    out.missing.push_back(
        "every cell of the last present's grid (or a neighbour) was observed by some frame");
    return;
  }
  Probe p;
  p.world = (T_world_present * g.centerOfIndex(best_index)).cast<double>();
  p.why = "no observation of the set observed or reported this cell or its 26 neighbours; " +
          std::to_string(best) + " m from the ego, " +
          std::to_string(g.centerOfIndex(best_index).z() - road) + " m above the road";
  out.unobserved = p;
}

nlohmann::json pointJson(const Eigen::Vector3d& p) { return {p.x(), p.y(), p.z()}; }

}  // namespace

Probes pickProbes(const std::vector<sim::SequenceData>& set) {
  Probes out;
  if (set.empty()) {
    out.missing.push_back("no sequence");
    return out;
  }
  out.sequence = set.back().name;
  pickCars(set.back(), out);
  pickUnobserved(set, out);
  return out;
}

nlohmann::json probesJson(const Probes& p) {
  nlohmann::json j;
  j["sequence"] = p.sequence;
  j["complete"] = p.complete();
  j["missing"] = p.missing;
  auto put = [&](const char* name, const std::optional<Probe>& probe) {
    if (!probe) {
      j[name] = nullptr;
      return;
    }
    nlohmann::json q = {{"world", pointJson(probe->world)}, {"why", probe->why}};
    if (probe->instance) q["instance"] = probe->instance;
    if (probe->instance) q["speed_mps"] = probe->speed_mps;
    if (probe->world_in_1s) q["world_in_1s"] = pointJson(*probe->world_in_1s);
    j[name] = q;
  };
  put("parked_car", p.parked_car);
  put("moving_car", p.moving_car);
  put("unobserved", p.unobserved);
  return j;
}

}  // namespace occ4d::replay
