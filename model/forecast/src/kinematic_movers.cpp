#include "kinematic_movers.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "occ4d/model/classes.hpp"

namespace occ4d::forecast::kinematic {
namespace {

// Sets the mover's ego-frame motion from the track's world-frame motion.
void setMotion(Mover& m, const TrackMotion& motion, const Eigen::Matrix3d& R_ego0_world,
               const KinematicParams& prm) {
  const Eigen::Vector2d& v_world = motion.velocity;
  const double w = motion.yaw_rate;
  m.motion_known = motion.known;
  m.velocity = (R_ego0_world * Eigen::Vector3d(v_world.x(), v_world.y(), 0.0)).head<2>();
  m.yaw_rate = w;
  m.speed = m.velocity.norm();
  m.moving = m.speed >= prm.fit.min_speed;
  m.heading = m.moving ? std::atan2(m.velocity.y(), m.velocity.x()) : 0.0;
  m.curvature = m.moving ? w / m.speed : 0.0;
}

// Occluded now: moves the mover's last seen voxels (`inst` of `fi`, frame `fr`) from their frame
// into the present ego frame and on along its motion to the present `t0`, into `carried`; it
// fades with every frame (`missed`) it stays unseen.
void carryToPresent(Mover& m, const Eigen::Vector3d& centre_sighting, const ObservedFrame& fr,
                    const FrameInstances& fi, const FrameInstance& inst,
                    const Eigen::Isometry3d& T_ego0_world, double t0, int missed, const KinematicParams& prm,
                    std::vector<MovableVoxel>& carried) {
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
  m.begin = uint32_t(carried.size());
  for (uint32_t i = inst.begin; i < inst.end; ++i) {
    MovableVoxel v = fi.voxels[i];
    v.p_ego = T_ego0_egok * v.p_ego;
    const Eigen::Vector2f q = c2 + d + R * (v.p_ego.head<2>() - c2);
    v.p_ego.x() = q.x();
    v.p_ego.y() = q.y();
    carried.push_back(v);
  }
  m.end = uint32_t(carried.size());
  m.centre = c + Eigen::Vector3d(d.x(), d.y(), 0.0);
  m.probability_factor = std::pow(prm.occluded_factor, float(missed));
}

}  // namespace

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

bool comparableMeans(const Sighting& a, const Sighting& b, const KinematicParams& prm, float voxel_xy) {
  if (a.at_edge || b.at_edge || a.voxels == 0 || b.voxels == 0) return false;
  const double ratio = double(std::max(a.voxels, b.voxels)) / double(std::min(a.voxels, b.voxels));
  if (ratio > prm.comparable_count_ratio) return false;
  const Eigen::Vector2f d = (a.extent - b.extent).cwiseAbs();
  return d.maxCoeff() <= float(prm.extent_change_voxels) * voxel_xy;
}

std::vector<TrackPoint> fitPoints(const Track& tr, const std::vector<TrackPoint>& exact,
                                  const KinematicParams& prm, float voxel_xy) {
  bool any_flow = false;
  for (const Sighting& sg : tr.sightings) any_flow = any_flow || sg.has_flow;
  if (!any_flow) return tr.points;
  if (exact.size() >= 3) return exact;
  bool comparable = true;
  for (size_t i = 0; i + 1 < tr.sightings.size() && comparable; ++i)
    comparable = comparableMeans(tr.sightings[i], tr.sightings[i + 1], prm, voxel_xy);
  if (!comparable) return exact;  // the seen part changes: its mean is no evidence of motion
  // The offset of the seen part from the exact centre (the front of an oncoming car is 2 m ahead
  // of its centre in every frame).
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();
  int n_offset = 0;
  for (const Sighting& sg : tr.sightings)
    for (const TrackPoint& e : exact)
      if (std::abs(e.t - sg.t) < 1e-6) offset += sg.mean - e.centre, ++n_offset;
  if (n_offset) offset /= n_offset;
  std::vector<TrackPoint> fit = exact;
  for (const Sighting& sg : tr.sightings) {
    bool has_exact = false;
    for (const TrackPoint& e : exact) has_exact = has_exact || std::abs(e.t - sg.t) < 1e-6;
    if (!has_exact) fit.push_back({sg.t, sg.mean - offset});
  }
  std::sort(fit.begin(), fit.end(), [](const TrackPoint& x, const TrackPoint& y) { return x.t < y.t; });
  return fit;
}

TrackMotion trackMotion(const Track& tr, const KinematicParams& prm, float voxel_xy) {
  const MotionLimits lim = prm.limits(tr.cls);
  TrackMotion motion;
  motion.centre = tr.last_mean;  // at the last sighting, tr.last_t
  const std::vector<TrackPoint> exact = exactCentres(tr, prm.same_centre_tolerance_m);
  const std::vector<TrackPoint> fit = fitPoints(tr, exact, prm, voxel_xy);
  if (fit.size() >= 2) {
    const MotionEstimate est = estimateMotion(fit, lim, prm.fit);
    motion.yaw_rate = est.yaw_rate;
    motion.velocity = est.velocity;
    // The estimate holds at the last fitted point; carry it on to the last sighting.
    const double carry = tr.last_t - fit.back().t;
    if (est.moving && carry > 1e-6) {
      const double s = motion.velocity.norm();
      const PlanarStep step =
          ctrvStep(std::atan2(motion.velocity.y(), motion.velocity.x()), motion.yaw_rate / s, s * carry);
      motion.velocity = Eigen::Rotation2Dd(step.yaw) * motion.velocity;
      motion.centre = fit.back().centre + step.displacement;
    } else if (est.moving || exact.empty()) {
      motion.centre = fit.back().centre;
    } else {
      motion.centre = exact.back().centre;  // not moving: the exact centre is the centre now
    }
  } else if (tr.sightings.size() == 1 && tr.sightings[0].has_flow &&
             (tr.sightings[0].mean - tr.sightings[0].vote).norm() > typicalHalfLength(tr.cls)) {
    // Seen once, its vote further from its voxels than a one-sided view can put them: the vote
    // is its centre one frame earlier, the mean (roughly) its centre now.
    Eigen::Vector2d& v = motion.velocity;
    v = tr.flow_velocity;
    if (v.norm() > lim.max_speed) v *= lim.max_speed / v.norm();
    if (v.norm() < prm.fit.min_speed) v.setZero();
  } else {
    // Seen once with a vote a one-sided view could explain, or with a changing view and one
    // exact centre: it may be moving, nothing says how.
    motion.known = false;
    if (!exact.empty()) motion.centre = exact.back().centre;
  }
  return motion;
}

Movers makeMovers(const std::vector<ObservedFrame>& history, const std::vector<FrameInstances>& frames,
                  const std::vector<Track>& tracks, const KinematicParams& prm) {
  const int n_frames = int(history.size());
  const ObservedFrame& present = history.back();
  const Eigen::Isometry3d T_ego0_world = present.T_world_ego.inverse();
  const Eigen::Matrix3d R_ego0_world = T_ego0_world.linear();
  Movers out;
  for (const Track& tr : tracks) {
    const int missed = n_frames - 1 - tr.last_frame;
    if (missed > prm.max_missed_frames) continue;
    const ObservedFrame& fr = history[size_t(tr.last_frame)];
    Mover m;
    m.id = int(out.movers.size());
    m.cls = tr.cls;
    m.observed_frames = tr.frames_seen;
    m.seen_at_present = missed == 0;
    const float voxel_xy = fr.grid.voxel_size.head<2>().maxCoeff();
    const TrackMotion motion = trackMotion(tr, prm, voxel_xy);
    setMotion(m, motion, R_ego0_world, prm);

    const FrameInstances& fi = frames[size_t(tr.last_frame)];
    const FrameInstance& inst = fi.instances[size_t(tr.last_instance)];
    m.src_voxel_size = fr.grid.voxel_size;
    // Rotation centre and reported centre: the track's (exact where known) centre, at the height
    // of the voxels.
    const Eigen::Vector3d centre_sighting =
        T_ego0_world *
        Eigen::Vector3d(motion.centre.x(), motion.centre.y(), (fr.T_world_ego * inst.centre_ego).z());
    if (m.seen_at_present) {
      m.begin = inst.begin;
      m.end = inst.end;
      m.centre = centre_sighting;
    } else {
      carryToPresent(m, centre_sighting, fr, fi, inst, T_ego0_world, present.stamp, missed, prm, out.carried);
    }
    out.movers.push_back(m);
  }
  dropOccludedDuplicates(out.movers, prm.assoc_gate_m);
  return out;
}

void dropOccludedDuplicates(std::vector<Mover>& movers, double gate) {
  std::vector<Mover> kept;
  kept.reserve(movers.size());
  for (const Mover& m : movers) {
    bool duplicate = false;
    if (!m.seen_at_present)
      for (const Mover& o : movers)
        if (o.seen_at_present && (o.centre - m.centre).head<2>().norm() < gate) duplicate = true;
    if (!duplicate) kept.push_back(m);
  }
  movers.swap(kept);
  for (size_t i = 0; i < movers.size(); ++i) movers[i].id = int(i);
}

}  // namespace occ4d::forecast::kinematic
