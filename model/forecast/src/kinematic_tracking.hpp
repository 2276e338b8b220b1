#pragma once
// Internal, the kinematic forecaster's first step: the instances of each history frame chained
// into tracks (world frame, planar) by greedy nearest association. Its own header so that
// tests/forecast can check the association and the exact centres on their own.

#include <Eigen/Core>
#include <vector>

#include "occ4d/forecast/instances.hpp"
#include "occ4d/forecast/kinematic.hpp"
#include "occ4d/forecast/motion.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::forecast::kinematic {

/// One frame in which a track's instance was seen (world frame, planar).
struct Sighting {
  int frame = 0;
  double t = 0.0;                                  ///< stamp of the frame
  double t_prev = 0.0;                             ///< the time its flow points to (one frame earlier)
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();  ///< mean of the seen voxels
  Eigen::Vector2d vote = Eigen::Vector2d::Zero();  ///< mean of voxel + flow
  bool has_flow = false;
  uint32_t voxels = 0;
  Eigen::Vector2f extent = Eigen::Vector2f::Zero();  ///< length, width of the seen voxels (m)
  bool at_edge = false;                              ///< a voxel in the grid's outermost xy cells
};

/// A chain of one object's centres over the history frames (world frame).
struct Track {
  int cls = 0;
  std::vector<Sighting> sightings;
  /// Centres for the motion fit. A frame's flow votes give the exact centre one frame earlier
  /// (not quantised to voxels like the mean of the voxels); the mean of the newest frame is kept
  /// as provisional until the next frame's vote replaces it.
  std::vector<TrackPoint> points;
  std::vector<char> provisional;
  Eigen::Vector2d last_mean = Eigen::Vector2d::Zero();  ///< voxel mean at the last sighting
  double last_t = 0.0;
  int frames_seen = 0;
  int last_frame = -1;
  int last_instance = -1;
  bool has_flow_velocity = false;
  Eigen::Vector2d flow_velocity = Eigen::Vector2d::Zero();  ///< world, from the last frame's flow
};

/// The instances of history frame `k` in the world frame: their centres and the velocity their
/// flow says.
struct WorldInstances {
  int k = 0;
  const ObservedFrame& frame;
  const FrameInstances& instances;
  /// Backward flow points at the centre one frame earlier, so centre - vote is the displacement
  /// over this frame spacing.
  double flow_dt = 0.0;
  std::vector<Eigen::Vector3d> centre_world;
  std::vector<Eigen::Vector2d> flow_velocity;
};

/// Frame `k` of `history` with its instances `fi` in the world frame; `horizon_dt` is the flow's
/// frame spacing when the history has a single frame.
WorldInstances worldInstances(const std::vector<ObservedFrame>& history, int k, const FrameInstances& fi,
                              double horizon_dt);

/// The track's exact centres, oldest first: each frame's flow vote is its instance's centre one
/// frame earlier -- except, possibly, at the track's first frame, where an object the producer saw
/// for the first time points at its own centre now. The next frame's vote (the centre at that first
/// frame) tells the two apart: when they agree (within `tolerance` m) the first vote adds nothing.
std::vector<TrackPoint> exactCentres(const Track& tr, double tolerance);

/// Velocity for association only: the chord of the last two exact centres, else the last chord
/// of the track's points, else the flow of the last frame; false when the track has none.
bool trackVelocity(const Track& t, double tolerance, Eigen::Vector2d& v);

/// A track and an instance of the next frame that may be the same object, `distance` m apart
/// (class changes penalised).
struct Candidate {
  double distance;
  int track, inst;
};

/// Every (track, instance) pair within the association gate (grown by half per missed frame),
/// nearest first. Tracks missed for more than `max_missed_frames` frames take no part.
std::vector<Candidate> associationCandidates(const std::vector<Track>& tracks, const WorldInstances& wi,
                                             const KinematicParams& prm);

/// Adds instance `i` of `wi` to `tr`: a sighting, and its centres for the motion fit.
void extendTrack(Track& tr, const WorldInstances& wi, size_t i);

/// Chains the instances of `frames` (one per history frame) into tracks: per frame the nearest
/// candidates first, each track and instance used once, the rest of the instances new tracks.
std::vector<Track> trackInstances(const std::vector<ObservedFrame>& history,
                                  const std::vector<FrameInstances>& frames, double horizon_dt,
                                  const KinematicParams& prm);

}  // namespace occ4d::forecast::kinematic
