#include "kinematic_tracking.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

namespace occ4d::forecast::kinematic {
namespace {

// The distance between track `tr` and instance `i` of `wi`, `gap` seconds after the track's last
// sighting: the smallest of the ways the two can be compared (with its velocity `v_tr` when
// `tr_known`), plus the class-change penalty.
double associationDistance(const Track& tr, const WorldInstances& wi, size_t i, double gap, bool tr_known,
                           const Eigen::Vector2d& v_tr, const KinematicParams& prm) {
  const FrameInstance& inst = wi.instances.instances[i];
  const Eigen::Vector2d& last = tr.last_mean;
  const Eigen::Vector2d c = wi.centre_world[i].head<2>();
  double d = std::numeric_limits<double>::infinity();
  if (inst.has_flow) d = std::min(d, (c - wi.flow_velocity[i] * gap - last).norm());
  // Flow votes are centres whatever part of the object is seen: this frame's vote against
  // the track's last vote, as it stands (a parked object, a first sighting) or carried on
  // by the track's velocity (votes one frame apart differ by the motion over that frame).
  if (inst.has_flow && !tr.sightings.empty() && tr.sightings.back().has_flow) {
    const Eigen::Vector2d vote = (wi.frame.T_world_ego * inst.vote_ego).head<2>();
    const Eigen::Vector2d& last_vote = tr.sightings.back().vote;
    d = std::min(d, (vote - last_vote).norm());
    if (tr_known) d = std::min(d, (vote - (last_vote + v_tr * gap)).norm());
  }
  if (tr_known) d = std::min(d, (c - (last + v_tr * gap)).norm());
  if (!inst.has_flow && !tr_known) d = (c - last).norm();
  if (inst.cls != tr.cls) d += prm.class_mismatch_penalty_m;
  return d;
}

// Adds the frame's centres of instance `inst` (world `mean` of its voxels, `vote` of its flow)
// to the track's points for the motion fit.
void addFitPoints(Track& tr, const WorldInstances& wi, const FrameInstance& inst, const Eigen::Vector2d& mean,
                  const Eigen::Vector2d& vote) {
  const ObservedFrame& fr = wi.frame;
  // At an instance's first frame its flow points at its own centre (docs/DESIGN.md), which looks
  // like a vote within a voxel of the mean: then the vote is the centre now.
  const double own_centre_radius = 0.5 * double(fr.grid.voxel_size.head<2>().maxCoeff()) + 0.05;
  if (inst.has_flow && (vote - mean).norm() > own_centre_radius) {
    const double tv = fr.stamp - wi.flow_dt;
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
}

// Voxel count, extent along the principal axes and whether the instance touches the grid's edge.
void measureSeenPart(Sighting& sg, const ObservedFrame& fr, const FrameInstances& fi,
                     const FrameInstance& inst) {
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
}

}  // namespace

WorldInstances worldInstances(const std::vector<ObservedFrame>& history, int k, const FrameInstances& fi,
                              double horizon_dt) {
  const int n_frames = int(history.size());
  const ObservedFrame& fr = history[size_t(k)];
  // The frame spacing (the horizon step when there is no earlier frame).
  const double flow_dt = k > 0 ? fr.stamp - history[size_t(k) - 1].stamp
                               : (n_frames > 1 ? history[1].stamp - history[0].stamp : horizon_dt);
  const size_t n_inst = fi.instances.size();
  WorldInstances wi{k,
                    fr,
                    fi,
                    flow_dt,
                    std::vector<Eigen::Vector3d>(n_inst),
                    std::vector<Eigen::Vector2d>(n_inst, Eigen::Vector2d::Zero())};
  for (size_t i = 0; i < n_inst; ++i) {
    const FrameInstance& inst = fi.instances[i];
    wi.centre_world[i] = fr.T_world_ego * inst.centre_ego;
    if (inst.has_flow)
      wi.flow_velocity[i] = (fr.T_world_ego.linear() * (inst.centre_ego - inst.vote_ego)).head<2>() / flow_dt;
  }
  return wi;
}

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

std::vector<Candidate> associationCandidates(const std::vector<Track>& tracks, const WorldInstances& wi,
                                             const KinematicParams& prm) {
  std::vector<Candidate> pairs;
  const size_t n_inst = wi.instances.instances.size();
  for (size_t ti = 0; ti < tracks.size(); ++ti) {
    const Track& tr = tracks[ti];
    const int missed = wi.k - tr.last_frame - 1;
    if (missed > prm.max_missed_frames) continue;
    const double gap = wi.frame.stamp - tr.last_t;
    Eigen::Vector2d v_tr = Eigen::Vector2d::Zero();  // set by trackVelocity when it returns true
    const bool tr_known = trackVelocity(tr, prm.same_centre_tolerance_m, v_tr);
    const double gate = prm.assoc_gate_m * (1.0 + 0.5 * missed);
    for (size_t i = 0; i < n_inst; ++i) {
      const double d = associationDistance(tr, wi, i, gap, tr_known, v_tr, prm);
      if (d < gate) pairs.push_back({d, int(ti), int(i)});
    }
  }
  std::sort(pairs.begin(), pairs.end(),
            [](const Candidate& a, const Candidate& b) { return a.distance < b.distance; });
  return pairs;
}

void extendTrack(Track& tr, const WorldInstances& wi, size_t i) {
  const ObservedFrame& fr = wi.frame;
  const FrameInstance& inst = wi.instances.instances[i];
  const Eigen::Vector2d mean = wi.centre_world[i].head<2>();
  const Eigen::Vector2d vote = (fr.T_world_ego * inst.vote_ego).head<2>();
  addFitPoints(tr, wi, inst, mean, vote);
  Sighting sg;
  sg.frame = wi.k;
  sg.t = fr.stamp;
  sg.t_prev = fr.stamp - wi.flow_dt;
  sg.mean = mean;
  sg.vote = vote;
  sg.has_flow = inst.has_flow;
  measureSeenPart(sg, fr, wi.instances, inst);
  tr.sightings.push_back(sg);
  tr.last_mean = mean;
  tr.last_t = fr.stamp;
  ++tr.frames_seen;
  tr.last_frame = wi.k;
  tr.last_instance = int(i);
  tr.cls = inst.cls;
  tr.has_flow_velocity = inst.has_flow;
  tr.flow_velocity = wi.flow_velocity[i];
}

std::vector<Track> trackInstances(const std::vector<ObservedFrame>& history,
                                  const std::vector<FrameInstances>& frames, double horizon_dt,
                                  const KinematicParams& prm) {
  std::vector<Track> tracks;
  for (int k = 0; k < int(history.size()); ++k) {
    const WorldInstances wi = worldInstances(history, k, frames[size_t(k)], horizon_dt);
    const size_t n_inst = wi.instances.instances.size();
    const std::vector<Candidate> pairs = associationCandidates(tracks, wi, prm);
    std::vector<char> inst_used(n_inst, 0), track_used(tracks.size(), 0);
    for (const Candidate& p : pairs) {
      if (inst_used[size_t(p.inst)] || track_used[size_t(p.track)]) continue;
      inst_used[size_t(p.inst)] = track_used[size_t(p.track)] = 1;
      extendTrack(tracks[size_t(p.track)], wi, size_t(p.inst));
    }
    for (size_t i = 0; i < n_inst; ++i) {
      if (inst_used[i]) continue;
      tracks.emplace_back();
      extendTrack(tracks.back(), wi, i);
    }
  }
  return tracks;
}

}  // namespace occ4d::forecast::kinematic
