// The kinematic forecaster's named steps on their own (model/forecast/src/kinematic_*.hpp):
// tracking (world instances, exact centres, association), movers (the fit's points, motion from
// a single sighting, occluded movers carried to the present and their duplicates), rasterising
// (the position spread, the splatter's mixture, a mover's splat, a step's merge with the static
// base). Each test pins one rule that the whole-forecaster tests (test_kinematic.cpp) only see
// through its effect.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>
#include <tuple>

#include "kinematic_movers.hpp"
#include "kinematic_raster.hpp"
#include "kinematic_tracking.hpp"
#include "occ4d/model/classes.hpp"
#include "scene.hpp"

namespace occ4d::forecast::kinematic {
namespace {

using test::Box;

const GridSpec kGrid = GridSpec::coarse();

// A frame at `stamp` seen from (x, 0), heading +x.
ObservedFrame frameAt(double stamp, double ego_x) {
  ObservedFrame f;
  f.grid = kGrid;
  f.stamp = stamp;
  f.T_world_ego = test::planarPose(ego_x, 0.0, 0.0);
  return f;
}

Box carAt(double x, double y, int cls = 4) {
  Box b;
  b.cls = cls;
  b.centre_world = {x, y};
  return b;
}

Sighting sighting(int frame, double t, Eigen::Vector2d mean, Eigen::Vector2d vote, bool has_flow = true) {
  Sighting s;
  s.frame = frame;
  s.t = t;
  s.t_prev = t - 0.5;
  s.mean = mean;
  s.vote = vote;
  s.has_flow = has_flow;
  s.voxels = 100;
  s.extent = {4.4f, 1.8f};
  return s;
}

TEST(KinematicTracking, WorldInstancesTakeTheFrameSpacingAndTheFlowVelocity) {
  // Two frames 0.4 s apart, the ego moved 3 m; a car whose flow points 2 m back along +x.
  std::vector<ObservedFrame> h = {frameAt(10.0, 0.0), frameAt(10.4, 3.0)};
  for (ObservedFrame& f : h) test::addBox(f, carAt(12.0, 4.0), carAt(10.0, 4.0).centre3());
  std::vector<FrameInstances> fi;
  for (const ObservedFrame& f : h) fi.push_back(extractInstances(f, InstanceParams{}));
  ASSERT_EQ(fi[1].instances.size(), 1u);
  const WorldInstances w1 = worldInstances(h, 1, fi[1], 0.5);
  EXPECT_NEAR(w1.flow_dt, 0.4, 1e-12);
  const WorldInstances w0 = worldInstances(h, 0, fi[0], 0.5);
  EXPECT_NEAR(w0.flow_dt, 0.4, 1e-12) << "the first frame takes the spacing to the next";
  EXPECT_NEAR(worldInstances({h[0]}, 0, fi[0], 0.5).flow_dt, 0.5, 1e-12) << "one frame: the horizon step";
  // World centre: the ego's pose applied (12, 4 in the world in both frames, to a voxel).
  EXPECT_NEAR(w1.centre_world[0].x(), 12.0, 0.3);
  EXPECT_NEAR(w1.centre_world[0].y(), 4.0, 0.3);
  // The flow's displacement (centre - vote, about 2 m along +x) over the 0.4 s.
  const FrameInstance& car = fi[1].instances[0];
  const Eigen::Vector2d expected =
      (h[1].T_world_ego.linear() * (car.centre_ego - car.vote_ego)).head<2>() / w1.flow_dt;
  EXPECT_EQ(w1.flow_velocity[0], expected);
  EXPECT_NEAR(w1.flow_velocity[0].x(), 5.0, 0.7);
}

TEST(KinematicTracking, ExactCentresDropAFirstVoteThatIsTheNextFramesCentre) {
  Track tr;
  // A first sighting whose flow points at its own centre: the next frame's vote agrees with it.
  tr.sightings = {sighting(0, 1.0, {0.0, 0.0}, {0.0, 0.0}), sighting(1, 1.5, {4.0, 0.0}, {0.1, 0.0}),
                  sighting(2, 2.0, {8.0, 0.0}, {4.0, 0.0})};
  std::vector<TrackPoint> c = exactCentres(tr, 0.3);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_DOUBLE_EQ(c[0].t, 1.0);
  EXPECT_DOUBLE_EQ(c[0].centre.x(), 0.1);
  EXPECT_DOUBLE_EQ(c[1].centre.x(), 4.0);
  // Votes apart by more than the tolerance: the first is an earlier centre and stays.
  tr.sightings[0].vote = {-4.0, 0.0};
  c = exactCentres(tr, 0.3);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_DOUBLE_EQ(c[0].t, 0.5);
  EXPECT_DOUBLE_EQ(c[0].centre.x(), -4.0);
  // A sighting without flow gives no exact centre.
  tr.sightings[1].has_flow = false;
  EXPECT_EQ(exactCentres(tr, 0.3).size(), 2u);
}

TEST(KinematicTracking, TrackVelocityPrefersExactCentresThenPointsThenFlow) {
  Track tr;
  Eigen::Vector2d v;
  EXPECT_FALSE(trackVelocity(tr, 0.3, v));
  tr.has_flow_velocity = true;
  tr.flow_velocity = {1.0, 2.0};
  ASSERT_TRUE(trackVelocity(tr, 0.3, v));
  EXPECT_EQ(v, Eigen::Vector2d(1.0, 2.0));
  tr.points = {{1.0, {0.0, 0.0}}, {1.5, {3.0, 0.0}}};
  ASSERT_TRUE(trackVelocity(tr, 0.3, v));
  EXPECT_DOUBLE_EQ(v.x(), 6.0);
  tr.sightings = {sighting(0, 1.0, {0.0, 0.0}, {-4.0, 0.0}), sighting(1, 1.5, {4.0, 0.0}, {0.0, 0.0})};
  ASSERT_TRUE(trackVelocity(tr, 0.3, v));
  EXPECT_DOUBLE_EQ(v.x(), 8.0) << "the chord of the exact centres (-4 at 0.5 s, 0 at 1.0 s)";
}

// One frame with cars at `xs` (y = 0 world, flow-less unless `flow`), after tracks of the last.
struct AssocScene {
  std::vector<ObservedFrame> history;
  std::vector<FrameInstances> frames;
};

AssocScene assocScene(const std::vector<std::vector<Box>>& boxes_per_frame) {
  AssocScene s;
  for (size_t k = 0; k < boxes_per_frame.size(); ++k) {
    ObservedFrame f = frameAt(10.0 + 0.5 * double(k), 0.0);
    for (const Box& b : boxes_per_frame[k]) test::addBox(f, b, std::nullopt, false);
    s.frames.push_back(extractInstances(f, InstanceParams{}));
    s.history.push_back(std::move(f));
  }
  return s;
}

TEST(KinematicTracking, CandidatesAreGatedPenalisedForAClassChangeAndNearestFirst) {
  KinematicParams prm;
  // Frame 0: a car at x = 10 and a truck at x = 30; frame 1: both 0.5 m on, the truck now a car.
  AssocScene s = assocScene({{carAt(10.0, 5.0), carAt(30.0, 5.0, 9)}, {carAt(10.5, 5.0), carAt(30.5, 5.0)}});
  std::vector<Track> tracks;
  const WorldInstances w0 = worldInstances(s.history, 0, s.frames[0], 0.5);
  for (size_t i = 0; i < 2; ++i) extendTrack(tracks.emplace_back(), w0, i);
  const WorldInstances w1 = worldInstances(s.history, 1, s.frames[1], 0.5);
  const std::vector<Candidate> c = associationCandidates(tracks, w1, prm);
  ASSERT_EQ(c.size(), 2u) << "the far pairs lie outside the 2 m gate";
  for (size_t i = 1; i < c.size(); ++i) EXPECT_LE(c[i - 1].distance, c[i].distance);
  // Both moved 0.5 m; the truck's pair costs 1 m more for the class change.
  EXPECT_EQ(tracks[size_t(c[0].track)].cls, 4);
  EXPECT_NEAR(c[0].distance, 0.5, 0.3);
  EXPECT_EQ(tracks[size_t(c[1].track)].cls, 9);
  EXPECT_NEAR(c[1].distance - c[0].distance, prm.class_mismatch_penalty_m, 0.1);
  prm.class_mismatch_penalty_m = 0.0;
  EXPECT_NEAR(associationCandidates(tracks, w1, prm)[1].distance, c[0].distance, 0.1);
}

TEST(KinematicTracking, GateGrowsWithMissedFramesAndOldTracksDrop) {
  KinematicParams prm;
  // Seen at frame 0, missed at frame 1, 2.5 m on at frame 2: inside 2 m * (1 + 0.5).
  AssocScene s = assocScene({{carAt(10.0, 5.0)}, {}, {carAt(12.5, 5.0)}});
  std::vector<Track> tracks = trackInstances(s.history, s.frames, 0.5, prm);
  ASSERT_EQ(tracks.size(), 1u);
  EXPECT_EQ(tracks[0].frames_seen, 2);
  EXPECT_EQ(tracks[0].last_frame, 2);
  // The same 2.5 m without the missed frame in between is a new object.
  s = assocScene({{carAt(10.0, 5.0)}, {carAt(12.5, 5.0)}});
  EXPECT_EQ(trackInstances(s.history, s.frames, 0.5, prm).size(), 2u);
  // Missed for more frames than max_missed_frames: no candidate at all.
  prm.max_missed_frames = 0;
  s = assocScene({{carAt(10.0, 5.0)}, {}, {carAt(10.0, 5.0)}});
  EXPECT_EQ(trackInstances(s.history, s.frames, 0.5, prm).size(), 2u);
}

TEST(KinematicTracking, EachTrackAndInstanceIsUsedOnceNearestFirst) {
  KinematicParams prm;
  // Two cars 3 m apart both move 1 m along +x: each track takes its own car, not the other one.
  AssocScene s = assocScene(
      {{carAt(10.0, 5.0), carAt(10.0, 8.0)}, {carAt(11.0, 5.0), carAt(11.0, 8.0), carAt(-20.0, 5.0)}});
  std::vector<Track> tracks = trackInstances(s.history, s.frames, 0.5, prm);
  ASSERT_EQ(tracks.size(), 3u) << "two chained, one new";
  int chained = 0;
  for (const Track& t : tracks) {
    if (t.frames_seen != 2) continue;
    ++chained;
    EXPECT_NEAR(t.sightings[1].mean.y() - t.sightings[0].mean.y(), 0.0, 0.3);
    EXPECT_NEAR(t.sightings[1].mean.x() - t.sightings[0].mean.x(), 1.0, 0.6);
  }
  EXPECT_EQ(chained, 2);
}

TEST(KinematicTracking, ExtendTrackKeepsAVoteOnePeriodBackAndTheMeanAsProvisional) {
  // Flow 4 m back: the vote is the centre 0.5 s before; the mean is provisional for now.
  std::vector<ObservedFrame> h = {frameAt(10.0, 0.0), frameAt(10.5, 0.0)};
  test::addBox(h[0], carAt(10.0, 5.0), carAt(6.0, 5.0).centre3());
  test::addBox(h[1], carAt(14.0, 5.0), carAt(10.0, 5.0).centre3());
  std::vector<FrameInstances> fi;
  for (const ObservedFrame& f : h) fi.push_back(extractInstances(f, InstanceParams{}));
  Track tr;
  extendTrack(tr, worldInstances(h, 0, fi[0], 0.5), 0);
  ASSERT_EQ(tr.points.size(), 2u);
  EXPECT_DOUBLE_EQ(tr.points[0].t, 9.5);
  EXPECT_NEAR(tr.points[0].centre.x(), 6.0, 0.3);
  EXPECT_EQ(tr.provisional, (std::vector<char>{0, 1}));
  // The next frame's vote is the centre at 10.0: it replaces the provisional mean.
  extendTrack(tr, worldInstances(h, 1, fi[1], 0.5), 0);
  ASSERT_EQ(tr.points.size(), 3u);
  EXPECT_DOUBLE_EQ(tr.points[1].t, 10.0);
  EXPECT_EQ(tr.provisional, (std::vector<char>{0, 0, 1}));
  EXPECT_EQ(tr.frames_seen, 2);
  EXPECT_FALSE(tr.sightings[1].at_edge);
  EXPECT_NEAR(tr.sightings[1].extent.x(), 4.4f, 0.6f);
}

TEST(KinematicMovers, FitPointsFollowTheEvidenceThereIs) {
  KinematicParams prm;
  const float voxel = 0.512f;
  Track tr;
  tr.points = {{1.0, {0.0, 0.0}}, {1.5, {1.0, 0.0}}};
  tr.sightings = {sighting(0, 1.0, {0.0, 0.0}, {0.0, 0.0}, false),
                  sighting(1, 1.5, {1.0, 0.0}, {0.0, 0.0}, false)};
  EXPECT_EQ(fitPoints(tr, {}, prm, voxel).size(), 2u) << "no flow: the track's points";
  // One exact centre at t = 1.0 (the second frame's vote), the front of the car 2 m ahead in both
  // frames: the first frame's mean joins, shifted back by the 2 m.
  tr.sightings = {sighting(0, 1.0, {2.0, 0.0}, {0.0, 0.0}, false), sighting(1, 1.5, {6.0, 0.0}, {0.0, 0.0})};
  tr.sightings[1].t_prev = 1.0;
  const std::vector<TrackPoint> exact = {{1.0, {0.0, 0.0}}};
  std::vector<TrackPoint> fit = fitPoints(tr, exact, prm, voxel);
  ASSERT_EQ(fit.size(), 2u);
  EXPECT_DOUBLE_EQ(fit[1].t, 1.5);
  EXPECT_DOUBLE_EQ(fit[1].centre.x(), 4.0);
  // The seen part changes size: its mean is no evidence, only the exact centre is.
  tr.sightings[1].voxels = 300;
  EXPECT_EQ(fitPoints(tr, exact, prm, voxel).size(), 1u);
  tr.sightings[1].voxels = 100;
  tr.sightings[0].at_edge = true;
  EXPECT_EQ(fitPoints(tr, exact, prm, voxel).size(), 1u);
}

TEST(KinematicMovers, MotionFromAVoteOnePeriodBackOrUnknown) {
  KinematicParams prm;
  Track tr;
  tr.cls = int(SemanticClass::kCar);
  tr.last_mean = {10.0, 0.0};
  tr.last_t = 1.0;
  // Seen once: its vote (the centre 0.5 s before) and its mean give 6 m/s along +x.
  tr.sightings = {sighting(0, 1.0, {10.0, 0.0}, {7.0, 0.0})};
  TrackMotion m = trackMotion(tr, prm, 0.512f);
  EXPECT_TRUE(m.known);
  EXPECT_NEAR(m.velocity.x(), 6.0, 1e-9);
  EXPECT_NEAR(m.velocity.y(), 0.0, 1e-9);
  EXPECT_NEAR(m.centre.x(), 10.0, 1e-9);
  // One exact centre and a view that changes (cut off by the grid's edge): nothing says how it
  // moves; its centre is the exact one.
  tr.sightings = {sighting(0, 0.5, {6.0, 0.0}, {0.0, 0.0}, false), sighting(1, 1.0, {10.0, 0.0}, {7.0, 0.0})};
  tr.sightings[0].at_edge = true;
  m = trackMotion(tr, prm, 0.512f);
  EXPECT_FALSE(m.known);
  EXPECT_EQ(m.velocity, Eigen::Vector2d::Zero());
  EXPECT_EQ(m.centre, Eigen::Vector2d(7.0, 0.0));
  // Stationary (the vote where the mean is): not moving, at the exact centre.
  tr.sightings = {sighting(0, 1.0, {10.0, 0.0}, {10.05, 0.0})};
  m = trackMotion(tr, prm, 0.512f);
  EXPECT_TRUE(m.known);
  EXPECT_LT(m.velocity.norm(), prm.fit.min_speed);
  EXPECT_EQ(m.centre, Eigen::Vector2d(10.05, 0.0));
}

TEST(KinematicMovers, AnOccludedMoverIsCarriedToThePresentAndFades) {
  KinematicParams prm;
  // A car at 8 m/s along +x seen in frames 0 and 1, hidden in frame 2 (the present).
  std::vector<ObservedFrame> h = {frameAt(10.0, 0.0), frameAt(10.5, 0.0), frameAt(11.0, 0.0)};
  for (int k = 0; k < 2; ++k)
    test::addBox(h[size_t(k)], carAt(10.0 + 4.0 * k, 5.0), carAt(6.0 + 4.0 * k, 5.0).centre3());
  std::vector<FrameInstances> fi;
  for (const ObservedFrame& f : h) fi.push_back(extractInstances(f, prm.instances));
  const Movers m = makeMovers(h, fi, trackInstances(h, fi, 0.5, prm), prm);
  ASSERT_EQ(m.movers.size(), 1u);
  const Mover& car = m.movers[0];
  EXPECT_FALSE(car.seen_at_present);
  EXPECT_FLOAT_EQ(car.probability_factor, prm.occluded_factor);
  EXPECT_NEAR(car.speed, 8.0, 0.5);
  EXPECT_NEAR(car.centre.x(), 18.0, 0.5) << "carried 0.5 s on from 14 m";
  ASSERT_EQ(car.end - car.begin, fi[1].voxels.size());
  double mean_x = 0.0;
  for (uint32_t i = car.begin; i < car.end; ++i) mean_x += m.voxelsOf(car, fi.back())[i].p_ego.x();
  EXPECT_NEAR(mean_x / double(car.end - car.begin), 18.0, 0.5);
}

TEST(KinematicMovers, AnOccludedMoverOnAnObjectSeenNowIsDropped) {
  std::vector<Mover> movers(3);
  movers[0].centre = {10.0, 0.0, 0.0};
  movers[1].centre = {11.5, 0.0, 0.0};
  movers[1].seen_at_present = false;
  movers[2].centre = {20.0, 0.0, 0.0};
  movers[2].seen_at_present = false;
  dropOccludedDuplicates(movers, 2.0);
  ASSERT_EQ(movers.size(), 2u);
  EXPECT_EQ(movers[1].centre.x(), 20.0);
  EXPECT_EQ(movers[1].id, 1) << "renumbered";
  // Two occluded movers close together are not each other's duplicates.
  movers[0].seen_at_present = false;
  movers[0].centre = {19.0, 0.0, 0.0};
  dropOccludedDuplicates(movers, 2.0);
  EXPECT_EQ(movers.size(), 2u);
}

TEST(KinematicRaster, SpreadSamplesAreSymmetricNormalisedAndBounded) {
  KinematicParams prm;
  std::vector<double> offsets;
  std::vector<float> weights;
  spreadSamples(prm, 10.0, 0.0, 0.512f, offsets, weights);
  EXPECT_EQ(offsets, std::vector<double>{0.0}) << "no time, no spread";
  spreadSamples(prm, 10.0, 2.0, 0.512f, offsets, weights);
  ASSERT_EQ(offsets.size(), size_t(prm.max_spread_samples));
  float total = 0.0f;
  for (size_t k = 0; k < offsets.size(); ++k) {
    EXPECT_DOUBLE_EQ(offsets[k], -offsets[offsets.size() - 1 - k]);
    EXPECT_FLOAT_EQ(weights[k], weights[offsets.size() - 1 - k]);
    total += weights[k];
  }
  EXPECT_NEAR(total, 1.0f, 1e-6f);
  EXPECT_GT(weights[offsets.size() / 2], weights[0]) << "the nominal position weighs most";
  prm.max_spread_samples = 4;  // even: one fewer
  spreadSamples(prm, 10.0, 2.0, 0.512f, offsets, weights);
  EXPECT_EQ(offsets.size(), 3u);
}

TEST(KinematicRaster, SplatterTakesTheMaxWithinATagAndTheSumAcross) {
  detail::DenseIndex& map = detail::DenseIndex::forThread(1, kGrid.numVoxels());
  detail::ClearOnExit clear{map};
  Splatter s(map, kGrid.numVoxels());
  const Eigen::Vector3f flow(1.0f, 0.0f, 0.0f);
  s.add(7, 0.3f, 0.0f, 0, 0, 4, flow);
  s.add(7, 0.4f, 0.0f, 0, 0, 4, flow);  // same object at the same sample: max
  EXPECT_FLOAT_EQ(s.slots()[0].probability(), 0.4f);
  s.add(7, 0.5f, 0.0f, 1, 1, 9, -flow);  // another sample: adds
  EXPECT_FLOAT_EQ(s.slots()[0].probability(), 0.9f);
  EXPECT_EQ(s.slots()[0].cls, 9) << "the strongest single contribution names the class";
  EXPECT_EQ(s.slots()[0].mover, 1);
  s.add(7, 0.5f, 0.0f, 2, 1, 9, -flow);
  EXPECT_FLOAT_EQ(s.slots()[0].probability(), 1.0f) << "capped";
  s.add(9, 0.1f, 0.8f, 0, 0, 4, flow);
  EXPECT_FLOAT_EQ(s.slots()[1].probability(), 0.8f) << "the nominal position's own confidence";
  EXPECT_TRUE(s.has(7));
  EXPECT_FALSE(s.has(8));
  s.clear();
  EXPECT_FALSE(s.has(7));
  EXPECT_TRUE(s.slots().empty());
}

// A mover of one voxel per cell of `cells` (present ego frame), moving at `speed` along +x.
struct OneMover {
  Mover m;
  std::vector<MovableVoxel> voxels;
};

OneMover oneMover(const std::vector<uint32_t>& cells, double speed) {
  OneMover o;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (uint32_t c : cells) {
    MovableVoxel v;
    v.p_ego = kGrid.centerOfIndex(c);
    v.cls = 4;
    o.voxels.push_back(v);
    sum += v.p_ego.cast<double>();
  }
  o.m.cls = 4;
  o.m.end = uint32_t(cells.size());
  o.m.src_voxel_size = kGrid.voxel_size;
  o.m.centre = sum / double(cells.size());
  o.m.speed = speed;
  o.m.moving = speed > 0.0;
  o.m.velocity = {speed, 0.0};
  return o;
}

TEST(KinematicRaster, AMoverIsSplattedWhereItsPathTakesIt) {
  KinematicParams prm;
  prm.max_spread_samples = 1;
  const std::vector<uint32_t> cells = {kGrid.linearIndex({100, 100, 5}), kGrid.linearIndex({101, 100, 5})};
  const detail::CellMapper mapper(kGrid);
  detail::DenseIndex& map = detail::DenseIndex::forThread(1, kGrid.numVoxels());
  detail::ClearOnExit clear{map};
  Splatter s(map, kGrid.numVoxels());
  // 2.048 m/s: 2 cells per 0.5 s step.
  const OneMover o = oneMover(cells, 2.0 * 0.512 / 0.5);
  splatMover(s, o.m, o.voxels.data(), 0, 0.5, mapper, prm);
  std::set<uint32_t> got;
  for (const Slot& sl : s.slots()) got.insert(sl.cell);
  EXPECT_EQ(got, std::set<uint32_t>(cells.begin(), cells.end())) << "step 0: where it is";
  s.clear();
  splatMover(s, o.m, o.voxels.data(), 2, 0.5, mapper, prm);
  got.clear();
  for (const Slot& sl : s.slots()) got.insert(sl.cell);
  EXPECT_EQ(got, (std::set<uint32_t>{kGrid.linearIndex({104, 100, 5}), kGrid.linearIndex({105, 100, 5})}));
  EXPECT_FLOAT_EQ(s.slots()[0].probability(), 1.0f);
  // Unknown motion: it stays and fades by unknown_motion_decay per step.
  s.clear();
  OneMover unknown = oneMover(cells, 0.0);
  unknown.m.motion_known = false;
  splatMover(s, unknown.m, unknown.voxels.data(), 2, 0.5, mapper, prm);
  ASSERT_EQ(s.slots().size(), 2u);
  EXPECT_EQ(s.slots()[0].cell, cells[0]);
  EXPECT_FLOAT_EQ(s.slots()[0].probability(), prm.unknown_motion_decay * prm.unknown_motion_decay);
  s.clear();
}

TEST(KinematicRaster, AStepKeepsTheMoreProbableOfStaticAndMoverAndFlowPointsBack) {
  KinematicParams prm;
  const detail::CellMapper mapper(kGrid);
  const uint32_t a = kGrid.linearIndex({100, 100, 5}), b = kGrid.linearIndex({101, 100, 5});
  std::vector<VoxelReport> base(2);
  base[0].index = a;
  base[0].cls = 11;
  base[0].probability = 0.4f;  // below the mover's
  base[1].index = b;
  base[1].cls = 11;
  base[1].probability = 1.0f;  // holds its cell
  OneMover o = oneMover({a, b}, 0.0);
  o.m.probability_factor = 0.7f;
  const std::vector<Mover> movers = {o.m};
  const std::vector<std::vector<Eigen::Vector3d>> centres = nominalCentres(movers, 2, 0.5);
  ASSERT_EQ(centres[0].size(), 4u) << "j = -1..2";
  detail::DenseIndex& map = detail::DenseIndex::forThread(1, kGrid.numVoxels());
  detail::ClearOnExit clear{map};
  Splatter s(map, kGrid.numVoxels());
  ObservedFrame present = frameAt(10.0, 0.0);
  const PresentObservation observed(present, kGrid);
  splatMover(s, o.m, o.voxels.data(), 1, 0.5, mapper, prm);
  ForecastStep step;
  emitStep(step, 1, base, s, movers, centres, observed, 0.1f, kGrid, prm);
  s.clear();
  ASSERT_EQ(step.occupancy.voxels.size(), 2u);
  std::map<uint32_t, VoxelReport> by_cell;
  for (const VoxelReport& v : step.occupancy.voxels) by_cell[v.index] = v;
  EXPECT_EQ(by_cell[a].cls, 4) << "the mover's 0.7 beats the static 0.4";
  EXPECT_FLOAT_EQ(by_cell[a].probability, 0.7f);
  EXPECT_EQ(by_cell[b].cls, 11) << "the static 1.0 beats the mover's 0.7";
  const Eigen::Vector3f to_centre = (centres[0][1] - kGrid.centerOfIndex(a).cast<double>()).cast<float>();
  EXPECT_EQ(by_cell[a].flow, to_centre);
}

TEST(KinematicRaster, CarriedForwardObjectsAreNotDrawnWhereThePresentLooked) {
  KinematicParams prm;
  const detail::CellMapper mapper(kGrid);
  const uint32_t a = kGrid.linearIndex({100, 100, 5}), b = kGrid.linearIndex({150, 100, 5});
  OneMover o = oneMover({a, b}, 0.0);
  o.m.seen_at_present = false;
  const std::vector<Mover> movers = {o.m};
  const auto centres = nominalCentres(movers, 1, 0.5);
  ObservedFrame present = frameAt(10.0, 0.0);
  present.occupancy.observed_mask.assign(size_t((kGrid.numVoxels() + 7) / 8), 0);
  present.occupancy.observed_mask[a >> 3] |= uint8_t(1u << (a & 7));
  ASSERT_TRUE(present.occupancy.observed(a));
  ASSERT_FALSE(present.occupancy.observed(b));
  const PresentObservation observed(present, kGrid);
  detail::DenseIndex& map = detail::DenseIndex::forThread(1, kGrid.numVoxels());
  detail::ClearOnExit clear{map};
  Splatter s(map, kGrid.numVoxels());
  for (uint32_t j = 0; j <= 1; ++j) {
    splatMover(s, o.m, o.voxels.data(), j, 0.5, mapper, prm);
    ForecastStep step;
    emitStep(step, j, {}, s, movers, centres, observed, 0.1f, kGrid, prm);
    s.clear();
    std::set<uint32_t> got;
    for (const VoxelReport& v : step.occupancy.voxels) got.insert(v.index);
    const std::set<uint32_t> expected = j == 0 ? std::set<uint32_t>{b} : std::set<uint32_t>{a, b};
    EXPECT_EQ(got, expected) << "step " << j;
  }
}

TEST(KinematicRaster, StaticBaseOnAnotherGridKeepsOneReportPerCell) {
  ObservedFrame present;
  present.grid = GridSpec::fine();
  present.T_world_ego = Eigen::Isometry3d::Identity();
  const GridSpec& fine = present.grid;
  // Two fine voxels in one coarse cell with different probabilities, and a movable voxel.
  const Eigen::Vector3f p = kGrid.centerOfIndex(kGrid.linearIndex({100, 100, 5}));
  const Eigen::Vector3f q = p + Eigen::Vector3f(0.1f, 0.1f, 0.0f);
  for (const auto& [pos, prob, cls] :
       {std::tuple{p, 0.6f, 11}, std::tuple{q, 0.9f, 11}, std::tuple{p, 1.0f, 4}}) {
    VoxelReport v;
    v.index = *fine.indexOf(pos);
    v.probability = prob;
    v.cls = uint8_t(cls);
    present.occupancy.voxels.push_back(v);
  }
  const detail::CellMapper mapper(kGrid);
  const std::vector<VoxelReport> base = staticBase(present, kGrid, mapper);
  ASSERT_EQ(base.size(), 1u);
  EXPECT_EQ(base[0].index, kGrid.linearIndex({100, 100, 5}));
  EXPECT_FLOAT_EQ(base[0].probability, 0.9f);
  // On its own grid the static voxels are copied as they are.
  present.grid = kGrid;
  for (VoxelReport& v : present.occupancy.voxels) v.index = *kGrid.indexOf(p);
  EXPECT_EQ(staticBase(present, kGrid, mapper).size(), 2u);
}

}  // namespace
}  // namespace occ4d::forecast::kinematic
