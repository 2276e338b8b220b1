#pragma once
// Internal, the kinematic forecaster's second step: the tracks alive at the present become movers,
// each with its motion (CTRV from its exact centres or its flow) and its voxels in the present
// ego frame (an occluded track's carried on to the present).

#include <Eigen/Core>
#include <vector>

#include "kinematic_tracking.hpp"
#include "occ4d/forecast/instances.hpp"
#include "occ4d/forecast/kinematic.hpp"
#include "occ4d/forecast/motion.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::forecast::kinematic {

/// An instance ready to roll out: voxels and state in the present ego frame at the present time.
struct Mover {
  int id = 0;
  int cls = 0;
  uint32_t begin = 0, end = 0;  ///< into its voxel buffer (Movers::voxelsOf)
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

  /// Nominal centre after tau seconds (tau < 0: before the present).
  Eigen::Vector3d centreAt(double tau) const {
    if (!moving) return centre;
    const PlanarStep s = ctrvStep(heading, curvature, speed * tau);
    return centre + Eigen::Vector3d(s.displacement.x(), s.displacement.y(), 0.0);
  }
};

/// The movers of a forecast and the voxels they roll out.
struct Movers {
  std::vector<Mover> movers;
  /// Occluded movers' voxels, carried into the present ego frame; a mover seen at the present
  /// uses the present frame's instance voxels.
  std::vector<MovableVoxel> carried;
  const MovableVoxel* voxelsOf(const Mover& m, const FrameInstances& present) const {
    return m.seen_at_present ? present.voxels.data() : carried.data();
  }
};

/// Half the typical length of a movable class (m): how far the mean of a one-sided view can lie
/// from the object's centre.
double typicalHalfLength(int cls);

/// Whether the voxel means of two sightings describe the same part of the object, so that their
/// difference is motion: neither is cut off by the grid's edge and the seen part keeps its size.
bool comparableMeans(const Sighting& a, const Sighting& b, const KinematicParams& prm, float voxel_xy);

/// The centres the motion fit takes (`exact`: exactCentres of the track): the exact centres; with
/// fewer than three, also the voxel means of the frames that have no exact centre -- but only when
/// every sighting shows a comparable part of the object, and shifted by the offset of that part
/// from the exact centre where a frame has both. Without flow, the track's points.
std::vector<TrackPoint> fitPoints(const Track& tr, const std::vector<TrackPoint>& exact,
                                  const KinematicParams& prm, float voxel_xy);

/// A track's motion at its last sighting (world frame, planar).
struct TrackMotion {
  Eigen::Vector2d velocity = Eigen::Vector2d::Zero();
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  double yaw_rate = 0.0;
  bool known = true;  ///< false: it may be moving, nothing says how
};

/// The motion of `tr` (`voxel_xy`: the xy voxel size of its last frame): fitted to fitPoints,
/// or from the flow of a single sighting whose vote lies further from its voxels than a
/// one-sided view can put them, else unknown.
TrackMotion trackMotion(const Track& tr, const KinematicParams& prm, float voxel_xy);

/// The movers of `tracks` (instances `frames` of `history`): the tracks seen within the last
/// max_missed_frames frames, in the present ego frame, without an occluded track that lands on an
/// object seen now (that object after a failed association). Ids are their index.
Movers makeMovers(const std::vector<ObservedFrame>& history, const std::vector<FrameInstances>& frames,
                  const std::vector<Track>& tracks, const KinematicParams& prm);

/// Removes the movers not seen at the present that lie within `gate` m (xy) of one seen at the
/// present, and numbers the rest by their index.
void dropOccludedDuplicates(std::vector<Mover>& movers, double gate);

}  // namespace occ4d::forecast::kinematic
