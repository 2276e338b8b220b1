// occ4d-import on the real nuScenes sequence (../shared/data/nuscenes-lidarseg-sequence): the
// written set is read back with the simulator's reader and checked against the raw input with
// geometry computed here, independently of the importer:
//  - static occupancy of consecutive frames agrees in the world frame (IoU printed; the
//    gravity-aligned and the full pose compared),
//  - every tracked box's flow is its displacement between keyframes,
//  - no box voxel falls outside its box,
//  - ray casting: cells behind a return are unobserved, cells between sensor and return free,
//  - observations are the single sweep, stamps the recorded times; the evaluators accept the set.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>
#include <unordered_set>

#include "import_checks.hpp"
#include "occ4d/import/input.hpp"
#include "occ4d/model/classes.hpp"
#include "occ4d/sim/sequence.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using namespace occ4d::import_checks;

namespace {

const fs::path kData = OCC4D_REAL_DATA_DIR;

bool haveData() {
  std::error_code ec;
  if (fs::exists(kData / "sequence.json", ec)) return true;
  std::fprintf(stderr,
               "\n*** The real nuScenes sequence is missing: %s/sequence.json does not exist.\n"
               "*** Point CMake at it with -DOCC4D_REAL_DATA_DIR=/path/to/nuscenes-lidarseg-sequence.\n\n",
               kData.string().c_str());
  return false;
}

#define REQUIRE_REAL_DATA() \
  if (!haveData()) GTEST_SKIP() << "real data missing: " << kData.string() << " (see the message above)"

std::string runOutput(const std::string& cmd, int* rc) {
  const fs::path out = fs::temp_directory_path() / ("occ4d_test_import_out_" + std::to_string(::getpid()));
  const int r = std::system((cmd + " > " + out.string() + " 2>&1").c_str());
  *rc = WIFEXITED(r) ? WEXITSTATUS(r) : -1;
  std::ifstream in(out);
  std::stringstream s;
  s << in.rdbuf();
  fs::remove(out);
  return s.str();
}

/// One import of the real sequence into a temp dir, read back.
struct ImportedSet {
  fs::path dir;
  std::string output;
  std::vector<sim::SequenceData> seqs;
  std::vector<nlohmann::json> manifests;
};

std::map<std::string, ImportedSet>& cache() {
  static std::map<std::string, ImportedSet> c;
  return c;
}

const ImportedSet& imported(const std::string& flags) {
  auto it = cache().find(flags);
  if (it != cache().end()) return it->second;
  ImportedSet s;
  std::string tag = flags;
  for (char& c : tag)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  s.dir = fs::temp_directory_path() / ("occ4d_test_import_real_" + std::to_string(::getpid()) + "_" + tag);
  fs::remove_all(s.dir);
  int rc = 0;
  s.output = runOutput(
      std::string(OCC4D_IMPORT_EXE) + " " + kData.string() + " -o " + s.dir.string() + " -q " + flags, &rc);
  EXPECT_EQ(rc, 0) << s.output;
  const auto listed = sim::listSequences(s.dir.string());
  for (const std::string& name : listed.ok() ? *listed : std::vector<std::string>{}) {
    sim::SequenceData seq;
    seq = sim::readSequence((s.dir / name).string()).value();
    s.seqs.push_back(std::move(seq));
    s.manifests.push_back(nlohmann::json::parse(std::ifstream(s.dir / name / "manifest.json")));
  }
  return cache().emplace(flags, std::move(s)).first->second;
}

const import::InputSequence& raw() {
  static import::InputSequence in;
  static bool loaded = false;
  if (!loaded) {
    std::string why;
    in = import::readInput(kData.string()).value();
    loaded = true;
  }
  return in;
}

class CleanUp : public ::testing::Environment {
 public:
  void TearDown() override {
    for (auto& [k, s] : cache()) fs::remove_all(s.dir);
  }
};
const auto* const kCleanUp = ::testing::AddGlobalTestEnvironment(new CleanUp);

// ---- geometry computed here, from the raw input -------------------------------------------

Eigen::Isometry3d yawOnly(const Eigen::Isometry3d& T) {
  Eigen::Isometry3d o = Eigen::Isometry3d::Identity();
  o.linear() = Eigen::AngleAxisd(std::atan2(T.linear()(1, 0), T.linear()(0, 0)), Eigen::Vector3d::UnitZ())
                   .toRotationMatrix();
  o.translation() = T.translation();
  return o;
}

/// World pose of input frame k's grid frame: ego axes at the LiDAR position.
Eigen::Isometry3d worldGrid(size_t k, bool gravity) {
  const import::InputFrame& f = raw().frames[k];
  Eigen::Isometry3d T_eg = Eigen::Isometry3d::Identity();
  T_eg.translation() = f.T_ego_lidar.translation();
  return (gravity ? yawOnly(f.T_world_ego) : f.T_world_ego) * T_eg;
}

Eigen::Isometry3d worldLidar(size_t k, bool gravity) {
  const import::InputFrame& f = raw().frames[k];
  return (gravity ? yawOnly(f.T_world_ego) : f.T_world_ego) * f.T_ego_lidar;
}

Eigen::Isometry3d worldBox(size_t k, const import::InputBox& b, bool gravity) {
  return worldLidar(k, gravity) * Eigen::Translation3d(b.bottom_centre.cast<double>()) *
         Eigen::AngleAxisd(double(b.yaw), Eigen::Vector3d::UnitZ());
}

const import::InputBox* boxOf(size_t k, uint32_t id) {
  for (const auto& b : raw().frames[k].boxes)
    if (uint32_t(b.instance) == id) return &b;
  return nullptr;
}

size_t presentInputFrame(const nlohmann::json& m) {
  const std::string d = m["import"]["present_input_frame"].get<std::string>();
  for (size_t k = 0; k < raw().frames.size(); ++k)
    if (raw().frames[k].dir == d) return k;
  ADD_FAILURE() << "unknown present frame " << d;
  return 0;
}

struct IoUs {
  double aggregate = 0, sweep = 0;
};

/// Mean IoU in the world frame of the present frames of windows w and w + gap (frames `gap`
/// keyframes apart): the ground truth's and the single sweeps' voxels of the static classes, or of
/// one class.
IoUs worldAgreement(const ImportedSet& s, size_t gap, int only_class = -1) {
  IoUs r;
  size_t n = 0;
  auto sem = [](const sim::SemanticVoxel& v) { return int(v.label); };
  auto obs = [](const sim::ObservedVoxel& v) { return int(v.cls); };
  auto sweep = [&](const sim::SequenceData& q) {
    for (const auto& o : q.observed)
      if (o.t == 0) return cellsOf(o.voxels, obs, only_class);
    return std::unordered_set<uint32_t>{};
  };
  for (size_t w = 0; w + gap < s.seqs.size(); ++w) {
    const sim::SequenceData& a = s.seqs[w];
    const sim::SequenceData& b = s.seqs[w + gap];
    r.aggregate += worldIoU(a.grid, cellsOf(a.frameAt(0)->semantics, sem, only_class), a.T_world_present,
                            cellsOf(b.frameAt(0)->semantics, sem, only_class), b.T_world_present);
    r.sweep += worldIoU(a.grid, sweep(a), a.T_world_present, sweep(b), b.T_world_present);
    ++n;
  }
  r.aggregate /= double(n);
  r.sweep /= double(n);
  return r;
}

}  // namespace

TEST(ImportReal, DefaultCommandMakesFiveWindowsAndSaysWhatItDropped) {
  REQUIRE_REAL_DATA();
  const ImportedSet& s = imported("");
  ASSERT_EQ(s.seqs.size(), 5u) << s.output;  // 11 frames, h = 2, f = 4
  EXPECT_NE(s.output.find("5 sequences of h = 2 + present + f = 4"), std::string::npos) << s.output;
  EXPECT_NE(s.output.find("noise (class 0)"), std::string::npos) << s.output;
  EXPECT_NE(s.output.find("outside the grid"), std::string::npos) << s.output;
  for (const auto& q : s.seqs) {
    EXPECT_EQ(q.frames.size(), 7u);
    EXPECT_EQ(q.observed.size(), 3u);
    EXPECT_EQ(q.actions.size(), 4u);
    EXPECT_EQ(q.grid, GridSpec::coarse());
  }
  const ImportedSet& other = imported("--history 1 --future 1");
  EXPECT_EQ(other.seqs.size(), 9u) << other.output;
}

TEST(ImportReal, StaticOccupancyOfConsecutiveFramesAgreesInTheWorldFrame) {
  REQUIRE_REAL_DATA();
  const ImportedSet& ga = imported("");
  const ImportedSet& full = imported("--full-pose");
  const ImportedSet& fine = imported("--grid fine");
  const ImportedSet& fine_full = imported("--grid fine --full-pose");
  const IoUs c_ga = worldAgreement(ga, 1), c_full = worldAgreement(full, 1);
  const IoUs f_ga = worldAgreement(fine, 1), f_full = worldAgreement(fine_full, 1);
  // The measure: road voxels (driveable surface) of frames a second apart.
  const IoUs rc_ga = worldAgreement(ga, 2, 11), rc_full = worldAgreement(full, 2, 11);
  const IoUs rf_ga = worldAgreement(fine, 2, 11), rf_full = worldAgreement(fine_full, 2, 11);
  std::printf(
      "[ IoU in the world frame of the present frames of consecutive windows ]\n"
      "                                       ground truth (aggregate)   single sweep\n"
      "  static classes, 0.5 s apart, coarse: gravity %5.1f %%  full %5.1f %%   gravity %5.1f %%  full %5.1f "
      "%%\n"
      "  static classes, 0.5 s apart, fine:   gravity %5.1f %%  full %5.1f %%   gravity %5.1f %%  full %5.1f "
      "%%\n"
      "  road only,      1 s apart,   coarse: gravity %5.1f %%  full %5.1f %%   gravity %5.1f %%  full %5.1f "
      "%%\n"
      "  road only,      1 s apart,   fine:   gravity %5.1f %%  full %5.1f %%   gravity %5.1f %%  full %5.1f "
      "%%\n",
      100 * c_ga.aggregate, 100 * c_full.aggregate, 100 * c_ga.sweep, 100 * c_full.sweep,
      100 * f_ga.aggregate, 100 * f_full.aggregate, 100 * f_ga.sweep, 100 * f_full.sweep,
      100 * rc_ga.aggregate, 100 * rc_full.aggregate, 100 * rc_ga.sweep, 100 * rc_full.sweep,
      100 * rf_ga.aggregate, 100 * rf_full.aggregate, 100 * rf_ga.sweep, 100 * rf_full.sweep);
  // The aggregate is one world scene, so frames agree up to re-voxelisation of a moved grid.
  EXPECT_GT(c_ga.aggregate, 0.6);
  EXPECT_GT(f_ga.aggregate, 0.4);
  // The recorded pitch tilts each sweep against the next; gravity alignment lines them up.
  EXPECT_GT(c_ga.aggregate, c_full.aggregate);
  EXPECT_GT(f_ga.aggregate, f_full.aggregate);
  EXPECT_GT(rf_ga.sweep, rf_full.sweep);
}

TEST(ImportReal, PosesAreGravityAlignedByDefaultAndStampsRecorded) {
  REQUIRE_REAL_DATA();
  for (const char* flags : {"", "--full-pose"}) {
    const ImportedSet& s = imported(flags);
    const bool gravity = std::string(flags).empty();
    for (size_t w = 0; w < s.seqs.size(); ++w) {
      const size_t k0 = presentInputFrame(s.manifests[w]);
      EXPECT_TRUE(s.seqs[w].T_world_present.isApprox(worldGrid(k0, gravity), 1e-9))
          << flags << " window " << w;
      for (const sim::FrameData& f : s.seqs[w].frames) {
        const size_t k = size_t(int(k0) + f.t);
        EXPECT_TRUE(f.T_world_ego.isApprox(worldGrid(k, gravity), 1e-9));
        ASSERT_TRUE(f.timestamp_us.has_value());
        EXPECT_EQ(*f.timestamp_us, raw().frames[k].timestamp_us);
        EXPECT_NEAR(f.stamp, double(raw().frames[k].timestamp_us - raw().frames[k0].timestamp_us) * 1e-6,
                    1e-9);
        if (gravity) {
          EXPECT_NEAR(f.T_world_ego.linear()(2, 2), 1.0, 1e-12);  // no roll, no pitch
        }
      }
      EXPECT_NEAR(toObservedFrame(s.seqs[w], -1).stamp, s.seqs[w].frameAt(-1)->stamp, 1e-12);
    }
  }
}

TEST(ImportReal, EveryTrackedBoxFlowMatchesItsDisplacement) {
  REQUIRE_REAL_DATA();
  for (const char* flags : {"", "--grid fine"}) {
    const ImportedSet& s = imported(flags);
    size_t checked = 0, moving = 0, first_sightings = 0;
    double worst = 0;
    for (size_t w = 0; w < s.seqs.size(); ++w) {
      const sim::SequenceData& q = s.seqs[w];
      const size_t k0 = presentInputFrame(s.manifests[w]);
      const Eigen::Isometry3d T_pw = worldGrid(k0, true).inverse();
      for (const sim::FrameData& f : q.frames) {
        const size_t k = size_t(int(k0) + f.t);
        std::map<uint32_t, std::pair<Eigen::Vector3d, size_t>> per_instance;  // mean of voxel + flow
        for (const sim::MovableLabel& m : f.movable) {
          const import::InputBox* now = boxOf(k, m.instance);
          ASSERT_NE(now, nullptr) << "voxel of instance " << m.instance << " with no box at "
                                  << raw().frames[k].dir;
          const import::InputBox* prev = k > 0 ? boxOf(k - 1, m.instance) : nullptr;
          const Eigen::Vector3d centre_prev =
              prev ? T_pw * worldBox(k - 1, *prev, true) * Eigen::Vector3d(0, 0, 0.5 * prev->h)
                   : T_pw * worldBox(k, *now, true) * Eigen::Vector3d(0, 0, 0.5 * now->h);
          const Eigen::Vector3d target = q.grid.centerOfIndex(m.index).cast<double>() + m.flow.cast<double>();
          worst = std::max(worst, (target - centre_prev).norm());
          auto& acc = per_instance.try_emplace(m.instance, Eigen::Vector3d::Zero(), size_t(0)).first->second;
          acc.first += target;
          ++acc.second;
          if (!prev) ++first_sightings;
        }
        // Per box: its voxels' flow points back by exactly the box's displacement since k - 1.
        for (const auto& [id, acc] : per_instance) {
          const import::InputBox* now = boxOf(k, id);
          const import::InputBox* prev = k > 0 ? boxOf(k - 1, id) : nullptr;
          const Eigen::Vector3d c_now = T_pw * worldBox(k, *now, true) * Eigen::Vector3d(0, 0, 0.5 * now->h);
          const Eigen::Vector3d c_prev =
              prev ? T_pw * worldBox(k - 1, *prev, true) * Eigen::Vector3d(0, 0, 0.5 * prev->h) : c_now;
          const Eigen::Vector3d mean_target = acc.first / double(acc.second);
          EXPECT_LT((mean_target - c_prev).norm(), 1e-3)
              << "instance " << id << " at " << raw().frames[k].dir;
          if ((c_now - c_prev).norm() > 1.0) ++moving;
          ++checked;
        }
      }
    }
    std::printf(
        "[ flow %s ] %zu box-frames checked (%zu moved > 1 m since the previous keyframe, %zu voxels at a "
        "first sighting), worst |voxel + flow - box centre at t-1| = %.2g m\n",
        flags, checked, moving, first_sightings, worst);
    EXPECT_LT(worst, 1e-3);
    EXPECT_GT(checked, 50u);
    EXPECT_GT(moving, 5u);  // the sequence has moving traffic: the check covers real displacements
  }
}

TEST(ImportReal, NoBoxVoxelFallsOutsideItsBox) {
  REQUIRE_REAL_DATA();
  for (const char* flags : {"", "--grid fine"}) {
    const ImportedSet& s = imported(flags);
    size_t inflated = 0, fallback = 0, fine_movable = 0;
    for (size_t w = 0; w < s.seqs.size(); ++w) {
      const sim::SequenceData& q = s.seqs[w];
      const GridSpec& g = q.grid;
      const size_t k0 = presentInputFrame(s.manifests[w]);
      const Eigen::Isometry3d T_wp = worldGrid(k0, true);
      const double half_diag = 0.5 * g.voxel_size.cast<double>().norm();
      for (const sim::FrameData& f : q.frames) {
        const size_t k = size_t(int(k0) + f.t);
        std::map<uint32_t, size_t> count;
        for (const sim::MovableLabel& m : f.movable) ++count[m.instance];
        for (const sim::MovableLabel& m : f.movable) {
          const import::InputBox* b = boxOf(k, m.instance);
          ASSERT_NE(b, nullptr);
          EXPECT_EQ(m.cls, b->cls);
          const Eigen::Isometry3d T_bp = worldBox(k, *b, true).inverse() * T_wp;
          const Eigen::Vector3d local = T_bp * g.centerOfIndex(m.index).cast<double>();
          if (inBox(*b, local, 1e-4)) {
            ++inflated;
            continue;
          }
          // Only a box smaller than a voxel may have a voxel whose centre is outside: the one
          // holding the box's centre.
          const Eigen::Vector3d centre = T_bp.inverse() * Eigen::Vector3d(0, 0, 0.5 * b->h);
          EXPECT_EQ(count[m.instance], 1u) << "instance " << m.instance << " at " << raw().frames[k].dir
                                           << ": voxel centre outside its box at " << local.transpose();
          EXPECT_EQ(g.indexOf(centre.cast<float>()).value_or(~0u), m.index);
          ++fallback;
        }
        // Fine-grained movable voxels hold points inside a box of their class at that frame.
        for (const sim::SemanticVoxel& v : f.semantics) {
          if (!isMovableClass(v.label)) continue;
          ++fine_movable;
          bool ok = false;
          for (const import::InputBox& b : raw().frames[k].boxes) {
            if (b.cls != v.label) continue;
            const Eigen::Vector3d local =
                worldBox(k, b, true).inverse() * T_wp * g.centerOfIndex(v.index).cast<double>();
            if (inBox(b, local, half_diag)) ok = true;
          }
          EXPECT_TRUE(ok) << "fine voxel " << v.index << " (" << className(v.label) << ") is in no box at "
                          << raw().frames[k].dir;
        }
      }
    }
    std::printf(
        "[ boxes %s ] %zu inflated voxels inside their box, %zu single-voxel small boxes, %zu fine movable "
        "voxels\n",
        flags, inflated, fallback, fine_movable);
    EXPECT_GT(inflated, 100u);
    EXPECT_GT(fine_movable, 100u);
  }
}

TEST(ImportReal, BehindAReturnIsUnobservedAndBetweenSensorAndReturnIsFree) {
  REQUIRE_REAL_DATA();
  const ImportedSet& s = imported("");
  const sim::SequenceData& q = s.seqs[0];
  const GridSpec& g = q.grid;
  const size_t k0 = presentInputFrame(s.manifests[0]);
  size_t behind_unobserved = 0, between_free = 0, hit_cells = 0, random_unobserved = 0, ambiguous = 0,
         checked = 0;
  for (int t : {0, -1}) {
    const size_t k = size_t(int(k0) + t);
    const import::InputFrame& f = raw().frames[k];
    const Eigen::Isometry3d T_pl = worldGrid(k0, true).inverse() * worldLidar(k, true);
    const Eigen::Vector3d sensor = T_pl.translation();
    std::vector<Eigen::Vector3d> returns;
    for (size_t i = 0; i < f.points.size(); ++i)
      if (f.labels[i] != 0) returns.push_back(T_pl * f.points[i].cast<double>());
    const sim::ObservedData* obs = nullptr;
    for (const auto& o : q.observed)
      if (o.t == t) obs = &o;
    ASSERT_NE(obs, nullptr);
    const ObservedFrame of = toObservedFrame(q, t);
    ASSERT_EQ(of.occupancy.observed_mask.size(), size_t((g.numVoxels() + 7) / 8));
    std::unordered_set<uint32_t> listed;
    for (const auto& v : obs->voxels) listed.insert(v.index);
    // Cells containing a return: exactly the listed ones.
    std::set<uint32_t> hit;
    for (const auto& r : returns)
      if (auto i = g.indexOf(r.cast<float>())) hit.insert(*i);
    EXPECT_EQ(hit.size(), listed.size());
    for (uint32_t i : hit)
      EXPECT_TRUE(listed.count(i)) << "cell " << i << " holds a return but is not listed";
    // Sample cells behind returns, between sensor and returns, and anywhere.
    std::mt19937_64 rng(7 + uint64_t(-t));
    std::vector<std::pair<uint32_t, int>> samples;  // (cell, 0 behind / 1 between / 2 random)
    std::uniform_int_distribution<size_t> pick(0, returns.size() - 1);
    const double vox = double(g.voxel_size.x());
    for (int n = 0; n < 400; ++n) {
      const Eigen::Vector3d& r = returns[pick(rng)];
      const Eigen::Vector3d dir = (r - sensor).normalized();
      for (double m : {1.0, 2.5, 4.0})
        if (auto i = g.indexOf((r + m * vox * dir).cast<float>())) samples.push_back({*i, 0});
      for (double fr : {0.3, 0.6, 0.9})
        if (auto i = g.indexOf((sensor + fr * (r - sensor)).cast<float>())) samples.push_back({*i, 1});
    }
    std::uniform_int_distribution<uint32_t> any(0, uint32_t(g.numVoxels() - 1));
    for (int n = 0; n < 600; ++n) samples.push_back({any(rng), 2});
    for (const auto& [cell, kind] : samples) {
      const Eigen::Vector3d lo =
          (g.origin + g.voxel_size.cwiseProduct(g.cellOfIndex(cell).cast<float>())).cast<double>();
      const Eigen::Vector3d hi = lo + g.voxel_size.cast<double>();
      // Ground truth by brute force over every ray of the sweep.
      bool crossed = false, grazing = false;
      for (const auto& r : returns) {
        const double len = segmentInBox(sensor, r, lo, hi);
        if (len > 1e-5)
          crossed = true;
        else if (segmentInBox(sensor, r, lo.array() - 1e-5, hi.array() + 1e-5) > 0)
          grazing = true;
        if (crossed) break;
      }
      if (!crossed && grazing) {
        ++ambiguous;  // touches a cell edge: either answer is right
        continue;
      }
      ++checked;
      const bool observed = of.occupancy.observed(cell);
      if (hit.count(cell)) {
        EXPECT_TRUE(observed && listed.count(cell));
        ++hit_cells;
      } else if (crossed) {
        EXPECT_TRUE(observed) << "cell " << cell
                              << " lies between the sensor and a return but is not observed";
        EXPECT_FALSE(listed.count(cell))
            << "cell " << cell << " between sensor and return is listed occupied";
        if (kind == 1) ++between_free;
      } else {
        EXPECT_FALSE(observed) << "cell " << cell << " no ray reached ("
                               << (kind == 0 ? "behind a return" : "elsewhere") << ") is marked observed";
        if (kind == 0) ++behind_unobserved;
        if (kind == 2) ++random_unobserved;
      }
    }
  }
  std::printf(
      "[ visibility ] %zu cells checked against every ray of the sweep (t = 0 and -1): %zu behind a return "
      "unobserved, %zu between sensor and return free, %zu holding a return, %zu random cells unobserved; "
      "%zu grazing a ray's edge skipped\n",
      checked, behind_unobserved, between_free, hit_cells, random_unobserved, ambiguous);
  EXPECT_GT(behind_unobserved, 100u);
  EXPECT_GT(between_free, 500u);
}

TEST(ImportReal, ObservationsAreTheSingleSweepNotTheAggregate) {
  REQUIRE_REAL_DATA();
  const ImportedSet& s = imported("");
  for (size_t w = 0; w < s.seqs.size(); ++w) {
    const sim::SequenceData& q = s.seqs[w];
    const size_t k0 = presentInputFrame(s.manifests[w]);
    const import::InputFrame& f = raw().frames[k0];
    const Eigen::Isometry3d T_gl = worldGrid(k0, true).inverse() * worldLidar(k0, true);
    std::map<uint32_t, std::array<int, kNumClasses>> votes;
    for (size_t i = 0; i < f.points.size(); ++i)
      if (f.labels[i] != 0)
        if (auto idx = q.grid.indexOf((T_gl * f.points[i].cast<double>()).cast<float>()))
          ++votes[*idx][f.labels[i]];
    const sim::ObservedData* o = nullptr;
    for (const auto& x : q.observed)
      if (x.t == 0) o = &x;
    ASSERT_NE(o, nullptr);
    ASSERT_EQ(o->voxels.size(), votes.size());
    size_t movable_with_flow = 0;
    for (const auto& v : o->voxels) {
      const auto& c = votes.at(v.index);
      EXPECT_EQ(c[v.cls], *std::max_element(c.begin(), c.end()));
      EXPECT_EQ(v.probability, 1.0f);
      if (!isMovableClass(v.cls)) {
        EXPECT_EQ(v.flow, Eigen::Vector3f::Zero());
      } else if (v.flow != Eigen::Vector3f::Zero()) {
        ++movable_with_flow;
      }
    }
    EXPECT_GT(movable_with_flow, 0u);
    // The ground truth aggregates the whole sequence: far more than one sweep sees.
    EXPECT_GT(q.frameAt(0)->semantics.size(), 2 * o->voxels.size());
  }
}

TEST(ImportReal, EvaluatorsAcceptTheImportedSet) {
  REQUIRE_REAL_DATA();
  const ImportedSet& s = imported("");
  int rc = 0;
  const std::string out =
      runOutput(std::string(OCC4D_EVAL_EXE) + " -g " + s.dir.string() + " -q --json", &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  ASSERT_TRUE(j.contains("methods") || j.is_object()) << out;
  EXPECT_NE(out.find("oracle"), std::string::npos);
#ifdef OCC4D_FORECAST_EVAL_EXE
  const std::string fe =
      runOutput(std::string(OCC4D_FORECAST_EVAL_EXE) + " --gt " + s.dir.string() + " --score", &rc);
  EXPECT_EQ(rc, 0) << fe;
  EXPECT_NE(fe.find("kinematic"), std::string::npos) << fe;
#endif
}
