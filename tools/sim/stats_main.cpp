// occ4d-sim-stats: side-by-side statistics of sequence sets (simulated or imported), to compare
// how a simulated sensor sees the scene with how a real one does (docs/SIMULATOR.md):
//  - per observed frame: objects (movable instances of the ground truth) and those with at least
//    one observed voxel; observed voxels, occupied and free (free = cells of the visibility mask
//    not listed as occupied; "all" where a set has no mask: the whole grid is covered);
//  - points per object by range from the sensor: observed voxels inside the object's box-filled
//    ground truth (its `segmentation` cells), mean per object in 0-10, 10-20, 20-30, 30-50 m;
//  - traffic: speeds of the movable objects from their backward flow, and the share standing
//    still (< 0.5 m/s), vehicles and pedestrians apart.

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <unordered_map>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using namespace occ4d::sim;

namespace {

constexpr double kRangeBins[] = {0.0, 10.0, 20.0, 30.0, 50.0};
constexpr int kBins = 4;
constexpr double kStillSpeed = 0.5;  // m/s: slower counts as standing still (parked, waiting)

struct SetStats {
  std::string label;
  int sequences = 0, frames = 0;
  double objects = 0, seen_objects = 0, occupied = 0, free = 0;
  bool has_mask = false;
  double points[kBins] = {}, objects_in_bin[kBins] = {};
  std::vector<double> vehicle_speeds, pedestrian_speeds;
  /// Per sequence (with any): the share of vehicles standing still, the moving ones' median speed.
  std::vector<double> still_per_sequence, moving_p50_per_sequence;
};

/// One instance of a frame's ground truth: its cells' centres summed, the same displaced by their
/// flow (the centre one step earlier), and its cells.
struct Instance {
  uint8_t cls = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum_prev = Eigen::Vector3d::Zero();
  std::vector<uint32_t> cells;
  Eigen::Vector3d centre() const { return sum / double(cells.size()); }
  Eigen::Vector3d previousCentre() const { return sum_prev / double(cells.size()); }
};

std::map<uint32_t, Instance> instancesOf(const GridSpec& grid, const FrameData& f) {
  std::map<uint32_t, Instance> out;
  for (const MovableLabel& m : f.movable) {
    Instance& in = out[m.instance];
    in.cls = m.cls;
    const Eigen::Vector3d c = grid.centerOfIndex(m.index).cast<double>();
    in.sum += c;
    in.sum_prev += c + m.flow.cast<double>();
    in.cells.push_back(m.index);
  }
  return out;
}

bool isVehicle(uint8_t cls) {
  return isMovableClass(cls) && cls != uint8_t(SemanticClass::kPedestrian) &&
         cls != uint8_t(SemanticClass::kBicycle);
}

double quantile(std::vector<double> v, double q);
double stillShare(const std::vector<double>& v);

/// Speeds of every instance of every frame but the first (whose flow may point to itself).
void addTraffic(const SequenceData& seq, SetStats& s) {
  const size_t first_vehicle = s.vehicle_speeds.size();
  for (size_t k = 1; k < seq.frames.size(); ++k)
    for (const auto& [id, in] : instancesOf(seq.grid, seq.frames[k])) {
      (void)id;
      const double v = (in.centre() - in.previousCentre()).head<2>().norm() / seq.dt;
      if (in.cls == uint8_t(SemanticClass::kPedestrian))
        s.pedestrian_speeds.push_back(v);
      else if (isVehicle(in.cls))
        s.vehicle_speeds.push_back(v);
    }
  const std::vector<double> mine(s.vehicle_speeds.begin() + long(first_vehicle), s.vehicle_speeds.end());
  if (mine.empty()) return;
  s.still_per_sequence.push_back(stillShare(mine));
  std::vector<double> moving;
  for (const double v : mine)
    if (v >= kStillSpeed) moving.push_back(v);
  if (!moving.empty()) s.moving_p50_per_sequence.push_back(quantile(moving, 0.5));
}

size_t popcount(const std::vector<uint8_t>& mask) {
  size_t n = 0;
  for (const uint8_t b : mask) n += size_t(__builtin_popcount(b));
  return n;
}

/// Objects, points per object by range and observed voxels of every observed frame.
void addObservations(const SequenceData& seq, SetStats& s) {
  const Eigen::Isometry3d T_present_world = seq.T_world_present.inverse();
  for (const ObservedData& o : seq.observed) {
    const FrameData* f = seq.frameAt(o.t);
    if (!f) continue;
    ++s.frames;
    const Eigen::Vector3d sensor = (T_present_world * f->T_world_ego).translation();
    std::unordered_map<uint32_t, size_t> observed;  // voxel index -> 1
    for (const ObservedVoxel& v : o.voxels) observed[v.index] = 1;
    s.occupied += double(o.voxels.size());
    if (!o.observed_mask.empty()) {
      s.has_mask = true;
      size_t listed_in_mask = 0;
      for (const ObservedVoxel& v : o.voxels)
        if (o.observed_mask[v.index / 8] & (1u << (v.index % 8))) ++listed_in_mask;
      s.free += double(popcount(o.observed_mask) - listed_in_mask);
    }
    for (const auto& [id, in] : instancesOf(seq.grid, *f)) {
      (void)id;
      size_t points = 0;
      for (const uint32_t c : in.cells) points += observed.count(c);
      s.objects += 1;
      if (points > 0) s.seen_objects += 1;
      const double range = (in.centre() - sensor).head<2>().norm();
      for (int b = 0; b < kBins; ++b)
        if (range >= kRangeBins[b] && range < kRangeBins[b + 1]) {
          s.points[b] += double(points);
          s.objects_in_bin[b] += 1;
        }
    }
  }
}

StatusOr<SetStats> statsOf(const std::string& label, const std::string& dir) {
  const StatusOr<std::vector<std::string>> names = listSequences(dir);
  if (!names.ok()) return names.status();
  SetStats s;
  s.label = label;
  for (const std::string& name : *names) {
    const StatusOr<SequenceData> seq = readSequence((fs::path(dir) / name).string());
    if (!seq.ok()) return Status::error(name + ": " + seq.status().message);
    ++s.sequences;
    addObservations(*seq, s);
    addTraffic(*seq, s);
  }
  return s;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[size_t(std::min(double(v.size() - 1), q * double(v.size() - 1) + 0.5))];
}

double stillShare(const std::vector<double>& v) {
  if (v.empty()) return 0.0;
  return 100.0 * double(std::count_if(v.begin(), v.end(), [](double x) { return x < kStillSpeed; })) /
         double(v.size());
}

void printSensorTable(const std::vector<SetStats>& sets) {
  std::printf(
      "| set | seq | frames | objects/frame | seen/frame | pts/obj 0-10 m | 10-20 m | 20-30 m | 30-50 m | "
      "occupied obs/frame | free obs/frame |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const SetStats& s : sets) {
    const double n = std::max(1, s.frames);
    std::printf("| %s | %d | %d | %.1f | %.1f |", s.label.c_str(), s.sequences, s.frames, s.objects / n,
                s.seen_objects / n);
    for (int b = 0; b < kBins; ++b)
      if (s.objects_in_bin[b] > 0)
        std::printf(" %.1f (%g) |", s.points[b] / s.objects_in_bin[b], s.objects_in_bin[b]);
      else
        std::printf(" - |");
    if (s.has_mask)
      std::printf(" %.0f | %.0f |\n", s.occupied / n, s.free / n);
    else
      std::printf(" %.0f | all |\n", s.occupied / n);
  }
}

void printTrafficTable(const std::vector<SetStats>& sets) {
  std::printf(
      "\n| set | vehicle-frames | still (< %.1f m/s) | per sequence: min-max | moving vehicles' speed p50 / "
      "p90 / max (m/s) | per sequence p50: min-max | pedestrian-frames | still | speed p50 |\n"
      "|---|---|---|---|---|---|---|---|---|\n",
      kStillSpeed);
  for (const SetStats& s : sets) {
    std::vector<double> moving;
    for (const double v : s.vehicle_speeds)
      if (v >= kStillSpeed) moving.push_back(v);
    std::printf(
        "| %s | %zu | %.0f %% | %.0f-%.0f %% | %.1f / %.1f / %.1f | %.1f-%.1f | %zu | %.0f %% | %.1f |\n",
        s.label.c_str(), s.vehicle_speeds.size(), stillShare(s.vehicle_speeds),
        quantile(s.still_per_sequence, 0.0), quantile(s.still_per_sequence, 1.0), quantile(moving, 0.5),
        quantile(moving, 0.9), quantile(moving, 1.0), quantile(s.moving_p50_per_sequence, 0.0),
        quantile(s.moving_p50_per_sequence, 1.0), s.pedestrian_speeds.size(), stillShare(s.pedestrian_speeds),
        quantile(s.pedestrian_speeds, 0.5));
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"occ4d-sim-stats: observation and traffic statistics of sequence sets, side by side"};
  std::vector<std::string> sets;
  app.add_option("sets", sets, "LABEL=DIR or DIR (a set from occ4d-sim or occ4d-import), one row each")
      ->required();
  CLI11_PARSE(app, argc, argv);
  std::vector<SetStats> stats;
  for (const std::string& arg : sets) {
    const size_t eq = arg.find('=');
    const std::string dir = eq == std::string::npos ? arg : arg.substr(eq + 1);
    const std::string label = eq == std::string::npos ? fs::path(arg).filename().string() : arg.substr(0, eq);
    StatusOr<SetStats> s = statsOf(label, dir);
    if (!s.ok()) {
      std::cerr << "occ4d-sim-stats: " << dir << ": " << s.status().message << "\n";
      return 1;
    }
    stats.push_back(std::move(s).value());
  }
  printSensorTable(stats);
  printTrafficTable(stats);
  return 0;
}
