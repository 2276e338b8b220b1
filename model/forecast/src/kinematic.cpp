#include "occ4d/forecast/kinematic.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "dense_index.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::forecast {
namespace {

// One frame in which a track's instance was seen (world frame, planar).
struct Sighting {
  int frame = 0;
  double t = 0.0;                                  // stamp of the frame
  double t_prev = 0.0;                             // the time its flow points to (one frame earlier)
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();  // mean of the seen voxels
  Eigen::Vector2d vote = Eigen::Vector2d::Zero();  // mean of voxel + flow
  bool has_flow = false;
  uint32_t voxels = 0;
  Eigen::Vector2f extent = Eigen::Vector2f::Zero();  // length, width of the seen voxels (m)
  bool at_edge = false;                              // a voxel in the grid's outermost xy cells
};

// A chain of one object's centres over the history frames (world frame).
struct Track {
  int cls = 0;
  std::vector<Sighting> sightings;
  // Centres for the motion fit. A frame's flow votes give the exact centre one frame earlier
  // (not quantised to voxels like the mean of the voxels); the mean of the newest frame is kept as
  // provisional until the next frame's vote replaces it.
  std::vector<TrackPoint> points;
  std::vector<char> provisional;
  Eigen::Vector2d last_mean = Eigen::Vector2d::Zero();  // voxel mean at the last sighting
  double last_t = 0.0;
  int frames_seen = 0;
  int last_frame = -1;
  int last_instance = -1;
  bool has_flow_velocity = false;
  Eigen::Vector2d flow_velocity = Eigen::Vector2d::Zero();  // world, from the last frame's flow
};

// The track's exact centres, oldest first: each frame's flow vote is its instance's centre one
// frame earlier -- except, possibly, at the track's first frame, where an object the producer saw
// for the first time points at its own centre now. The next frame's vote (the centre at that first
// frame) tells the two apart: when they agree the first vote adds nothing.
std::vector<TrackPoint> exactCentres(const Track& tr, double tolerance) {
  std::vector<TrackPoint> pts;
  for (size_t i = 0; i < tr.sightings.size(); ++i) {
    const Sighting& s = tr.sightings[i];
    if (!s.has_flow) continue;
    if (i == 0 && i + 1 < tr.sightings.size()) {
      const Sighting& next = tr.sightings[i + 1];
      if (next.has_flow && next.frame == s.frame + 1 && (next.vote - s.vote).norm() < tolerance) continue;
    }
    if (!pts.empty() && s.t_prev <= pts.back().t + 1e-6) continue;
    pts.push_back({s.t_prev, s.vote});
  }
  return pts;
}

// Velocity for association only: the chord of the last two exact centres, else the last chord of
// the track's points, else the flow of the last frame.
bool trackVelocity(const Track& t, double tolerance, Eigen::Vector2d& v) {
  const std::vector<TrackPoint> exact = exactCentres(t, tolerance);
  if (exact.size() >= 2) {
    const TrackPoint& a = exact[exact.size() - 2];
    const TrackPoint& b = exact.back();
    v = (b.centre - a.centre) / (b.t - a.t);
    return true;
  }
  if (t.points.size() >= 2) {
    const TrackPoint& a = t.points[t.points.size() - 2];
    const TrackPoint& b = t.points.back();
    v = (b.centre - a.centre) / (b.t - a.t);
    return true;
  }
  if (t.has_flow_velocity) {
    v = t.flow_velocity;
    return true;
  }
  return false;
}

// Half the typical length of a movable class (m): how far the mean of a one-sided view can lie
// from the object's centre.
double typicalHalfLength(int cls) {
  switch (static_cast<SemanticClass>(cls)) {
    case SemanticClass::kPedestrian:
      return 0.5;
    case SemanticClass::kBicycle:
    case SemanticClass::kMotorcycle:
      return 1.1;
    case SemanticClass::kCar:
      return 2.4;
    case SemanticClass::kConstructionVehicle:
      return 3.5;
    case SemanticClass::kTruck:
      return 4.5;
    case SemanticClass::kBus:
    case SemanticClass::kTrailer:
      return 6.0;
    default:
      return 1.0;
  }
}

// Whether the voxel means of two sightings describe the same part of the object, so that their
// difference is motion: neither is cut off by the grid's edge and the seen part keeps its size.
bool comparableMeans(const Sighting& a, const Sighting& b, const KinematicParams& prm, float voxel_xy) {
  if (a.at_edge || b.at_edge || a.voxels == 0 || b.voxels == 0) return false;
  const double ratio = double(std::max(a.voxels, b.voxels)) / double(std::min(a.voxels, b.voxels));
  if (ratio > prm.comparable_count_ratio) return false;
  const Eigen::Vector2f d = (a.extent - b.extent).cwiseAbs();
  return d.maxCoeff() <= float(prm.extent_change_voxels) * voxel_xy;
}

// An instance ready to roll out: voxels and state in the present ego frame at the present time.
struct Mover {
  int id = 0;
  int cls = 0;
  uint32_t begin = 0, end = 0;  // into the source voxel buffer
  Eigen::Vector3f src_voxel_size = Eigen::Vector3f::Ones();
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  double speed = 0.0;
  double heading = 0.0;
  double curvature = 0.0;
  bool moving = false;
  bool motion_known = true;
  bool seen_at_present = true;
  float probability_factor = 1.0f;
  int observed_frames = 0;
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
  double yaw_rate = 0.0;

  // Nominal centre after tau seconds (tau < 0: before the present).
  Eigen::Vector3d centreAt(double tau) const {
    if (!moving) return centre;
    const PlanarStep s = ctrvStep(heading, curvature, speed * tau);
    return centre + Eigen::Vector3d(s.displacement.x(), s.displacement.y(), 0.0);
  }
};

struct Slot {
  uint32_t cell = 0;
  float acc = 0.0f;    // summed probability of finished (instance, sample) contributions
  float cur = 0.0f;    // max of the current contribution (same tag)
  int32_t tag = -1;    // (mover, sample) writing `cur`
  int32_t mover = -1;  // strongest single contribution: its mover, class and observed flow
  float best = 0.0f;
  float nominal = 0.0f;  // probability from the most likely position (see Splatter)
  uint8_t cls = 0;
  Eigen::Vector3f flow = Eigen::Vector3f::Zero();

  bool suppressed = false;  // a more probable static report holds the cell

  float probability() const { return std::min(1.0f, std::max(acc + cur, nominal)); }
};

// Accumulates the probability mass of rolled-out instances per output cell. Within one tag
// (one instance at one sampled position) overlaps are the same object (max); across tags they
// add up, so a cell gets the probability that the instance covers it under the position
// mixture. A small object with a wide mixture covers no cell with much probability, so the most
// likely position also keeps a confidence of its own (`nominal`, falling with the horizon):
// thresholded metrics then see the object at its mode instead of losing it.
class Splatter {
 public:
  Splatter(detail::DenseIndex& map, int64_t num_cells) : map_(map), bits_(size_t((num_cells + 63) / 64), 0) {}
  bool has(uint32_t cell) const { return (bits_[cell >> 6] >> (cell & 63)) & 1u; }
  uint32_t slotOf(uint32_t cell) const { return map_.get(cell) - 1; }
  void add(uint32_t cell, float p, float nominal, int32_t tag, int32_t mover, uint8_t cls,
           const Eigen::Vector3f& flow) {
    const uint32_t s = map_.get(cell);
    if (s == 0) {
      Slot slot;
      slot.cell = cell;
      slot.nominal = nominal;
      slot.cur = p;
      slot.tag = tag;
      slot.mover = mover;
      slot.best = p;
      slot.cls = cls;
      slot.flow = flow;
      slots_.push_back(slot);
      map_.set(cell, uint32_t(slots_.size()));
      bits_[cell >> 6] |= uint64_t(1) << (cell & 63);
      return;
    }
    Slot& slot = slots_[s - 1];
    slot.nominal = std::max(slot.nominal, nominal);
    if (slot.tag == tag) {
      slot.cur = std::max(slot.cur, p);
    } else {
      slot.acc += slot.cur;
      slot.cur = p;
      slot.tag = tag;
    }
    if (std::max(p, nominal) > slot.best) {
      slot.best = std::max(p, nominal);
      slot.mover = mover;
      slot.cls = cls;
      slot.flow = flow;
    }
  }
  std::vector<Slot>& slots() { return slots_; }
  void clear() {
    for (const Slot& s : slots_) bits_[s.cell >> 6] = 0;
    slots_.clear();
    map_.clear();
  }

 private:
  detail::DenseIndex& map_;
  std::vector<Slot> slots_;
  std::vector<uint64_t> bits_;  // cells with a slot
};

// Gaussian-weighted along-track offsets for the position uncertainty after tau seconds.
void spreadSamples(const KinematicParams& prm, double speed, double tau, float out_voxel_xy,
                   std::vector<double>& offsets, std::vector<float>& weights) {
  offsets.assign(1, 0.0);
  weights.assign(1, 1.0f);
  const double sigma = std::hypot(prm.speed_rel_sigma * speed * tau, 0.5 * prm.accel_sigma * tau * tau);
  if (prm.max_spread_samples <= 1 || sigma < 1e-3) return;
  const double half = prm.spread_extent * sigma;
  int n = 1 + 2 * int(std::ceil(half / double(out_voxel_xy)));
  const int cap = prm.max_spread_samples % 2 ? prm.max_spread_samples : prm.max_spread_samples - 1;
  n = std::min(n, cap);
  if (n <= 1) return;
  offsets.resize(size_t(n));
  weights.resize(size_t(n));
  double total = 0.0;
  for (int k = 0; k < n; ++k) {
    const double u = -half + 2.0 * half * k / (n - 1);
    offsets[size_t(k)] = u;
    const double w = std::exp(-0.5 * (u / sigma) * (u / sigma));
    weights[size_t(k)] = float(w);
    total += w;
  }
  for (float& w : weights) w = float(w / total);
}

}  // namespace

Status KinematicForecaster::forecast(const std::vector<ObservedFrame>& history, const ActionCondition& action,
                                     const Horizon& horizon, const GridSpec& grid,
                                     ForecastResult& out) const {
  if (Status st = checkRequest(history, action, horizon, grid); !st.ok()) return st;
  const KinematicParams& prm = params_;
  const int n_frames = int(history.size());
  const ObservedFrame& present = history.back();
  const double t0 = present.stamp;
  const Eigen::Isometry3d T_ego0_world = present.T_world_ego.inverse();

  // ---- instances per history frame, chained into tracks (world frame) --------------------------
  std::vector<FrameInstances> frames(history.size());
  for (int k = 0; k < n_frames; ++k) frames[size_t(k)] = extractInstances(history[size_t(k)], prm.instances);

  std::vector<Track> tracks;
  struct Pair {
    double d;
    int track, inst;
  };
  std::vector<Pair> pairs;
  for (int k = 0; k < n_frames; ++k) {
    const ObservedFrame& fr = history[size_t(k)];
    const FrameInstances& fi = frames[size_t(k)];
    // Backward flow points at the centre one frame earlier, so centre - vote is the displacement
    // over that frame spacing (the horizon step when there is no earlier frame).
    const double flow_dt = k > 0 ? fr.stamp - history[size_t(k) - 1].stamp
                                 : (n_frames > 1 ? history[1].stamp - history[0].stamp : horizon.dt);
    const size_t n_inst = fi.instances.size();
    std::vector<Eigen::Vector3d> c_world(n_inst);
    std::vector<Eigen::Vector2d> v_flow(n_inst, Eigen::Vector2d::Zero());
    for (size_t i = 0; i < n_inst; ++i) {
      const FrameInstance& inst = fi.instances[i];
      c_world[i] = fr.T_world_ego * inst.centre_ego;
      if (inst.has_flow)
        v_flow[i] = (fr.T_world_ego.linear() * (inst.centre_ego - inst.vote_ego)).head<2>() / flow_dt;
    }
    pairs.clear();
    for (size_t ti = 0; ti < tracks.size(); ++ti) {
      const Track& tr = tracks[ti];
      const int missed = k - tr.last_frame - 1;
      if (missed > prm.max_missed_frames) continue;
      const double gap = fr.stamp - tr.last_t;
      const Eigen::Vector2d& last = tr.last_mean;
      Eigen::Vector2d v_tr = Eigen::Vector2d::Zero();  // set by trackVelocity when it returns true
      const bool tr_known = trackVelocity(tr, prm.same_centre_tolerance_m, v_tr);
      const double gate = prm.assoc_gate_m * (1.0 + 0.5 * missed);
      for (size_t i = 0; i < n_inst; ++i) {
        const Eigen::Vector2d c = c_world[i].head<2>();
        double d = std::numeric_limits<double>::infinity();
        if (fi.instances[i].has_flow) d = std::min(d, (c - v_flow[i] * gap - last).norm());
        // Flow votes are centres whatever part of the object is seen: this frame's vote against
        // the track's last vote, as it stands (a parked object, a first sighting) or carried on
        // by the track's velocity (votes one frame apart differ by the motion over that frame).
        if (fi.instances[i].has_flow && !tr.sightings.empty() && tr.sightings.back().has_flow) {
          const Eigen::Vector2d vote = (fr.T_world_ego * fi.instances[i].vote_ego).head<2>();
          const Eigen::Vector2d& last_vote = tr.sightings.back().vote;
          d = std::min(d, (vote - last_vote).norm());
          if (tr_known) d = std::min(d, (vote - (last_vote + v_tr * gap)).norm());
        }
        if (tr_known) d = std::min(d, (c - (last + v_tr * gap)).norm());
        if (!fi.instances[i].has_flow && !tr_known) d = (c - last).norm();
        if (fi.instances[i].cls != tr.cls) d += prm.class_mismatch_penalty_m;
        if (d < gate) pairs.push_back({d, int(ti), int(i)});
      }
    }
    std::sort(pairs.begin(), pairs.end(), [](const Pair& a, const Pair& b) { return a.d < b.d; });
    std::vector<char> inst_used(n_inst, 0), track_used(tracks.size(), 0);
    auto extend = [&](Track& tr, size_t i) {
      const FrameInstance& inst = fi.instances[i];
      const Eigen::Vector2d mean = c_world[i].head<2>();
      const Eigen::Vector2d vote = (fr.T_world_ego * inst.vote_ego).head<2>();
      // At an instance's first frame its flow points at its own centre (docs/DESIGN.md), which looks
      // like a vote within a voxel of the mean: then the vote is the centre now.
      const double own_centre_radius = 0.5 * double(fr.grid.voxel_size.head<2>().maxCoeff()) + 0.05;
      if (inst.has_flow && (vote - mean).norm() > own_centre_radius) {
        const double tv = fr.stamp - flow_dt;
        if (!tr.points.empty() && tr.provisional.back() && std::abs(tr.points.back().t - tv) < 1e-3) {
          tr.points.pop_back();
          tr.provisional.pop_back();
        }
        if (tr.points.empty() || tv > tr.points.back().t + 1e-6) {
          tr.points.push_back({tv, vote});
          tr.provisional.push_back(0);
        }
        tr.points.push_back({fr.stamp, mean});
        tr.provisional.push_back(1);
      } else if (inst.has_flow) {
        tr.points.push_back({fr.stamp, vote});
        tr.provisional.push_back(0);
      } else {
        tr.points.push_back({fr.stamp, mean});
        tr.provisional.push_back(1);
      }
      Sighting sg;
      sg.frame = k;
      sg.t = fr.stamp;
      sg.t_prev = fr.stamp - flow_dt;
      sg.mean = mean;
      sg.vote = vote;
      sg.has_flow = inst.has_flow;
      sg.voxels = inst.end - inst.begin;
      // Extent along the principal axes (sqrt(12) sigma: the length of a uniform bar), so that
      // an object that turns keeps its extent.
      Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
      const Eigen::Vector2d mean_ego = inst.centre_ego.head<2>();
      for (uint32_t v = inst.begin; v < inst.end; ++v) {
        const Eigen::Vector3f& p = fi.voxels[v].p_ego;
        const Eigen::Vector2d d = p.head<2>().cast<double>() - mean_ego;
        cov += d * d.transpose();
        const Eigen::Vector3i c = fr.grid.cellOf(p);
        if (c.x() <= 0 || c.y() <= 0 || c.x() >= fr.grid.dims.x() - 1 || c.y() >= fr.grid.dims.y() - 1)
          sg.at_edge = true;
      }
      cov /= double(std::max(1u, inst.end - inst.begin));
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov, Eigen::EigenvaluesOnly);
      const Eigen::Vector2d ev = es.eigenvalues().cwiseMax(0.0);  // ascending
      sg.extent = Eigen::Vector2f(float(std::sqrt(12.0 * ev.y())), float(std::sqrt(12.0 * ev.x())));
      tr.sightings.push_back(sg);
      tr.last_mean = mean;
      tr.last_t = fr.stamp;
      ++tr.frames_seen;
      tr.last_frame = k;
      tr.last_instance = int(i);
      tr.cls = fi.instances[i].cls;
      tr.has_flow_velocity = fi.instances[i].has_flow;
      tr.flow_velocity = v_flow[i];
    };
    for (const Pair& p : pairs) {
      if (inst_used[size_t(p.inst)] || track_used[size_t(p.track)]) continue;
      inst_used[size_t(p.inst)] = track_used[size_t(p.track)] = 1;
      extend(tracks[size_t(p.track)], size_t(p.inst));
    }
    for (size_t i = 0; i < n_inst; ++i) {
      if (inst_used[i]) continue;
      tracks.emplace_back();
      extend(tracks.back(), i);
    }
  }

  // ---- movers: tracks alive at the present, in the present ego frame --------------------------
  std::vector<MovableVoxel> src;  // occluded movers' voxels, carried into the present ego frame
  std::vector<Mover> movers;
  const Eigen::Matrix3d R_ego0_world = T_ego0_world.linear();
  for (const Track& tr : tracks) {
    const int missed = n_frames - 1 - tr.last_frame;
    if (missed > prm.max_missed_frames) continue;
    Mover m;
    m.id = int(movers.size());
    m.cls = tr.cls;
    m.observed_frames = tr.frames_seen;
    m.seen_at_present = missed == 0;
    const MotionLimits lim = prm.limits(tr.cls);
    Eigen::Vector2d v_world = Eigen::Vector2d::Zero();
    Eigen::Vector2d centre_world = tr.last_mean;  // at the last sighting, tr.last_t
    double w = 0.0;
    const std::vector<TrackPoint> exact = exactCentres(tr, prm.same_centre_tolerance_m);
    bool any_flow = false;
    for (const Sighting& sg : tr.sightings) any_flow = any_flow || sg.has_flow;
    const float voxel_xy = history[size_t(tr.last_frame)].grid.voxel_size.head<2>().maxCoeff();
    // The fit: exact centres; with fewer than three, also the voxel means of the frames that have
    // no exact centre -- but only when every sighting shows a comparable part of the object, and
    // shifted by the offset of that part from the exact centre where a frame has both (the front
    // of an oncoming car is 2 m ahead of its centre in every frame). Without flow, the means.
    std::vector<TrackPoint> fit;
    if (!any_flow) {
      fit = tr.points;
    } else if (exact.size() >= 3) {
      fit = exact;
    } else {
      bool comparable = true;
      for (size_t i = 0; i + 1 < tr.sightings.size() && comparable; ++i)
        comparable = comparableMeans(tr.sightings[i], tr.sightings[i + 1], prm, voxel_xy);
      if (comparable) {
        Eigen::Vector2d offset = Eigen::Vector2d::Zero();
        int n_offset = 0;
        for (const Sighting& sg : tr.sightings)
          for (const TrackPoint& e : exact)
            if (std::abs(e.t - sg.t) < 1e-6) offset += sg.mean - e.centre, ++n_offset;
        if (n_offset) offset /= n_offset;
        fit = exact;
        for (const Sighting& sg : tr.sightings) {
          bool has_exact = false;
          for (const TrackPoint& e : exact) has_exact = has_exact || std::abs(e.t - sg.t) < 1e-6;
          if (!has_exact) fit.push_back({sg.t, sg.mean - offset});
        }
        std::sort(fit.begin(), fit.end(), [](const TrackPoint& x, const TrackPoint& y) { return x.t < y.t; });
      } else {
        fit = exact;  // the seen part changes: its mean is no evidence of motion
      }
    }
    if (fit.size() >= 2) {
      const MotionEstimate est = estimateMotion(fit, lim, prm.fit);
      w = est.yaw_rate;
      v_world = est.velocity;
      // The estimate holds at the last fitted point; carry it on to the last sighting.
      const double carry = tr.last_t - fit.back().t;
      if (est.moving && carry > 1e-6) {
        const double s = v_world.norm();
        const PlanarStep step = ctrvStep(std::atan2(v_world.y(), v_world.x()), w / s, s * carry);
        v_world = Eigen::Rotation2Dd(step.yaw) * v_world;
        centre_world = fit.back().centre + step.displacement;
      } else if (est.moving || exact.empty()) {
        centre_world = fit.back().centre;
      } else {
        centre_world = exact.back().centre;  // not moving: the exact centre is the centre now
      }
    } else if (tr.sightings.size() == 1 && tr.sightings[0].has_flow &&
               (tr.sightings[0].mean - tr.sightings[0].vote).norm() > typicalHalfLength(tr.cls)) {
      // Seen once, its vote further from its voxels than a one-sided view can put them: the vote
      // is its centre one frame earlier, the mean (roughly) its centre now.
      v_world = tr.flow_velocity;
      if (v_world.norm() > lim.max_speed) v_world *= lim.max_speed / v_world.norm();
      if (v_world.norm() < prm.fit.min_speed) v_world.setZero();
    } else {
      // Seen once with a vote a one-sided view could explain, or with a changing view and one
      // exact centre: it may be moving, nothing says how.
      m.motion_known = false;
      if (!exact.empty()) centre_world = exact.back().centre;
    }
    m.velocity = (R_ego0_world * Eigen::Vector3d(v_world.x(), v_world.y(), 0.0)).head<2>();
    m.yaw_rate = w;
    m.speed = m.velocity.norm();
    m.moving = m.speed >= prm.fit.min_speed;
    m.heading = m.moving ? std::atan2(m.velocity.y(), m.velocity.x()) : 0.0;
    m.curvature = m.moving ? w / m.speed : 0.0;

    const FrameInstances& fi = frames[size_t(tr.last_frame)];
    const FrameInstance& inst = fi.instances[size_t(tr.last_instance)];
    const ObservedFrame& fr = history[size_t(tr.last_frame)];
    m.src_voxel_size = fr.grid.voxel_size;
    // Rotation centre and reported centre: the track's (exact where known) centre, at the height
    // of the voxels.
    const Eigen::Vector3d centre_sighting =
        T_ego0_world *
        Eigen::Vector3d(centre_world.x(), centre_world.y(), (fr.T_world_ego * inst.centre_ego).z());
    if (m.seen_at_present) {
      m.begin = inst.begin;
      m.end = inst.end;
      m.centre = centre_sighting;
    } else {
      // Occluded now: move its last seen voxels from their frame into the present ego frame and
      // on along its motion to the present; it fades with every frame it stays unseen.
      const Eigen::Isometry3f T_ego0_egok = (T_ego0_world * fr.T_world_ego).cast<float>();
      const Eigen::Vector3d c = centre_sighting;
      const double gap = t0 - fr.stamp;
      // The motion estimate holds at the last sighting; carry heading and velocity to the present.
      PlanarStep step;
      if (m.moving) {
        step = ctrvStep(m.heading, m.curvature, m.speed * gap);
        m.heading += step.yaw;
        m.velocity = Eigen::Rotation2Dd(step.yaw) * m.velocity;
      }
      const Eigen::Rotation2Df R(float(step.yaw));
      const Eigen::Vector2f d = step.displacement.cast<float>();
      const Eigen::Vector2f c2 = c.head<2>().cast<float>();
      m.begin = uint32_t(src.size());
      for (uint32_t i = inst.begin; i < inst.end; ++i) {
        MovableVoxel v = fi.voxels[i];
        v.p_ego = T_ego0_egok * v.p_ego;
        const Eigen::Vector2f q = c2 + d + R * (v.p_ego.head<2>() - c2);
        v.p_ego.x() = q.x();
        v.p_ego.y() = q.y();
        src.push_back(v);
      }
      m.end = uint32_t(src.size());
      m.centre = c + Eigen::Vector3d(d.x(), d.y(), 0.0);
      m.probability_factor = std::pow(prm.occluded_factor, float(missed));
    }
    movers.push_back(m);
  }
  // An occluded track that lands on an object seen now is that object after a failed association:
  // it is represented already and must not be drawn twice.
  {
    std::vector<Mover> kept;
    kept.reserve(movers.size());
    for (const Mover& m : movers) {
      bool duplicate = false;
      if (!m.seen_at_present)
        for (const Mover& o : movers)
          if (o.seen_at_present && (o.centre - m.centre).head<2>().norm() < prm.assoc_gate_m)
            duplicate = true;
      if (!duplicate) kept.push_back(m);
    }
    movers.swap(kept);
    for (size_t i = 0; i < movers.size(); ++i) movers[i].id = int(i);
  }

  // ---- output -----------------------------------------------------------------------------------
  detail::prepareResult(out, horizon.steps);
  ForecastFrame& frame = out.frame;
  frame.source_id = std::string(name());
  frame.stamp = t0;
  frame.dt = horizon.dt;
  frame.T_world_ego = present.T_world_ego;
  frame.grid = grid;
  out.T_world_ego_future = egoFuturePoses(history, action, horizon, prm.ego);
  const float free_p = present.occupancy.free_probability;

  detail::CellMapper mapper(grid);
  const bool same_grid = present.grid == grid;

  // Static base: the present's static classes, kept where they are in the world, i.e. where they
  // are in the present ego frame for every step. Deduplicated when resampled to another grid.
  std::vector<VoxelReport> base;
  base.reserve(present.occupancy.voxels.size());
  if (same_grid) {
    for (const VoxelReport& v : present.occupancy.voxels)
      if (isStaticClass(v.cls)) base.push_back(v);
  } else {
    detail::DenseIndex& static_pos = detail::DenseIndex::forThread(0, grid.numVoxels());
    detail::ClearOnExit clear_static{static_pos};
    auto addStatic = [&](uint32_t cell, const VoxelReport& v) {
      const uint32_t s = static_pos.get(cell);
      if (s == 0) {
        VoxelReport r = v;
        r.index = cell;
        base.push_back(r);
        static_pos.set(cell, uint32_t(base.size()));
      } else if (v.probability > base[s - 1].probability) {
        base[s - 1].probability = v.probability;
        base[s - 1].cls = v.cls;
        base[s - 1].flow = v.flow;
      }
    };
    const Eigen::Vector3i static_sub = mapper.subdivisions(present.grid.voxel_size, false);
    for (const VoxelReport& v : present.occupancy.voxels) {
      if (!isStaticClass(v.cls)) continue;
      const Eigen::Vector3f c = present.grid.centerOfIndex(v.index);
      for (int a = 0; a < static_sub.x(); ++a)
        for (int b = 0; b < static_sub.y(); ++b)
          for (int e = 0; e < static_sub.z(); ++e) {
            const Eigen::Vector3f off((a + 0.5f) / static_sub.x() - 0.5f, (b + 0.5f) / static_sub.y() - 0.5f,
                                      (e + 0.5f) / static_sub.z() - 0.5f);
            uint32_t cell;
            if (mapper.cellOf(c + off.cwiseProduct(present.grid.voxel_size), cell)) addStatic(cell, v);
          }
    }
  }

  // Whether the present frame observed the output cell (a frame without a mask observed its grid).
  const size_t mask_bytes = size_t((present.grid.numVoxels() + 7) / 8);
  const bool present_masked =
      !present.occupancy.coversWholeGrid() && present.occupancy.observed_mask.size() >= mask_bytes;
  auto observedAtPresent = [&](uint32_t cell) {
    if (!present_masked) return true;
    const Eigen::Vector3i c = present.grid.cellOf(grid.centerOfIndex(cell));
    if (!present.grid.containsCell(c)) return false;
    return present.occupancy.observed(present.grid.linearIndex(c));
  };

  detail::DenseIndex& dyn_map = detail::DenseIndex::forThread(1, grid.numVoxels());
  detail::ClearOnExit clear_dyn{dyn_map};
  Splatter splat(dyn_map, grid.numVoxels());
  const FrameInstances& present_instances = frames.back();
  auto voxelsOf = [&](const Mover& m) -> const MovableVoxel* {
    return m.seen_at_present ? present_instances.voxels.data() : src.data();
  };
  const float out_voxel_xy = std::min(grid.voxel_size.x(), grid.voxel_size.y());
  std::vector<double> offsets;
  std::vector<float> weights;
  std::vector<std::vector<Eigen::Vector3d>> centres(movers.size());  // j = -1..f
  for (size_t i = 0; i < movers.size(); ++i)
    for (int j = -1; j <= int(horizon.steps); ++j) centres[i].push_back(movers[i].centreAt(j * horizon.dt));

  for (uint32_t j = 0; j <= horizon.steps; ++j) {
    const double tau = j * horizon.dt;
    for (const Mover& m : movers) {
      float factor = m.probability_factor;
      if (!m.motion_known) factor *= std::pow(prm.unknown_motion_decay, float(j));
      if (m.moving && j > 0) {
        spreadSamples(prm, m.speed, tau, out_voxel_xy, offsets, weights);
      } else {
        offsets.assign(1, 0.0);
        weights.assign(1, 1.0f);
      }
      const MovableVoxel* vox = voxelsOf(m);
      const Eigen::Vector2f c2 = m.centre.head<2>().cast<float>();
      for (size_t k = 0; k < offsets.size(); ++k) {
        PlanarStep step;
        if (m.moving && j > 0)
          step = ctrvStep(m.heading, m.curvature, std::max(0.0, m.speed * tau + offsets[k]));
        const bool rotated = std::abs(step.yaw) > 0.05;
        const Eigen::Vector3i sub = mapper.subdivisions(m.src_voxel_size, rotated);
        const Eigen::Rotation2Df R(float(step.yaw));
        const Eigen::Matrix2f Rm = R.toRotationMatrix();
        const Eigen::Vector2f t = c2 + step.displacement.cast<float>() - Rm * c2;
        const int32_t tag = int32_t(m.id) * 64 + int32_t(k);
        const float w = weights[k] * factor;
        const float w_nominal =
            offsets[k] == 0.0 ? factor * std::pow(prm.nominal_confidence, float(m.moving ? j : 0)) : 0.0f;
        for (uint32_t i = m.begin; i < m.end; ++i) {
          const MovableVoxel& v = vox[i];
          const float p = v.probability * w;
          const float pn = v.probability * w_nominal;
          if (sub.x() == 1 && sub.y() == 1 && sub.z() == 1) {
            Eigen::Vector3f q;
            q.head<2>() = Rm * v.p_ego.head<2>() + t;
            q.z() = v.p_ego.z();
            uint32_t cell;
            if (mapper.cellOf(q, cell)) splat.add(cell, p, pn, tag, m.id, v.cls, v.flow);
            continue;
          }
          for (int a = 0; a < sub.x(); ++a)
            for (int b = 0; b < sub.y(); ++b)
              for (int e = 0; e < sub.z(); ++e) {
                const Eigen::Vector3f off((a + 0.5f) / sub.x() - 0.5f, (b + 0.5f) / sub.y() - 0.5f,
                                          (e + 0.5f) / sub.z() - 0.5f);
                const Eigen::Vector3f p_src = v.p_ego + off.cwiseProduct(m.src_voxel_size);
                Eigen::Vector3f q;
                q.head<2>() = Rm * p_src.head<2>() + t;
                q.z() = p_src.z();
                uint32_t cell;
                if (mapper.cellOf(q, cell)) splat.add(cell, p, pn, tag, m.id, v.cls, v.flow);
              }
        }
      }
    }

    ForecastStep& fs = frame.steps[j];
    fs.j = j;
    fs.occupancy.free_probability = free_p;
    std::vector<VoxelReport>& voxels = fs.occupancy.voxels;
    voxels.reserve(base.size() + splat.slots().size());
    // A cell both static and rolled-out keeps the more probable report. The bit set of this
    // step's rolled-out cells stays in cache, so the pass over the static base is a plain copy.
    std::vector<Slot>& slots = splat.slots();
    for (const VoxelReport& v : base) {
      if (splat.has(v.index)) {
        Slot& s = slots[splat.slotOf(v.index)];
        if (s.probability() > v.probability) continue;
        s.suppressed = true;
      }
      voxels.push_back(v);
    }
    for (const Slot& s : slots) {
      const float p = s.probability();
      if (p <= free_p || s.suppressed) continue;
      const Mover& m = movers[size_t(s.mover)];
      // Step 0 is the present: an object carried forward from an earlier frame is not drawn
      // where the present frame looked and saw nothing of it.
      if (j == 0 && !m.seen_at_present && prm.carried_forward_at_present_only_unobserved &&
          observedAtPresent(s.cell))
        continue;
      VoxelReport r;
      r.index = s.cell;
      r.cls = s.cls;
      r.probability = p;
      if (j == 0 && m.seen_at_present) {
        r.flow = s.flow;  // the present observation, re-emitted
      } else {
        // Backward centripetal flow (docs/DESIGN.md "Grid and classes"): from this voxel at step j to
        // its instance's centre at step j - 1.
        r.flow = (centres[size_t(s.mover)][j] - grid.centerOfIndex(s.cell).cast<double>()).cast<float>();
      }
      voxels.push_back(r);
    }
    splat.clear();
  }

  out.instances.reserve(movers.size());
  for (size_t i = 0; i < movers.size(); ++i) {
    const Mover& m = movers[i];
    InstanceForecast f;
    f.id = m.id;
    f.cls = m.cls;
    f.centre_ego = m.centre;
    f.velocity_ego = m.moving ? m.velocity : Eigen::Vector2d::Zero();
    f.yaw_rate = m.moving ? m.yaw_rate : 0.0;
    f.observed_frames = m.observed_frames;
    f.seen_at_present = m.seen_at_present;
    f.future_centres_ego.assign(centres[i].begin() + 1, centres[i].end());
    out.instances.push_back(std::move(f));
  }
  return {};
}

}  // namespace occ4d::forecast
