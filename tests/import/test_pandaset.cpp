// occ4d-import on PandaSet scene 002 in its devkit layout (../shared/data/pandaset-002; licence:
// read in place, never copied into the repository). The same checks as test_real.cpp does on
// nuScenes, against geometry computed here from the converted input (the converter run into a
// temp dir) and from poses.json read here:
//  - the PandaSet summary, window counts (--future 6, --keyframe-step), second-LiDAR duplicates,
//  - the road at z ~ -1.84 m in the grid frame (and at -M with --sensor-height M),
//  - ego poses from the LiDAR poses (gravity-aligned, origin on the road),
//  - static occupancy of consecutive frames agrees in the world frame,
//  - every tracked box's flow is its displacement from the previous keyframe (the 10 Hz track's
//    box 0.5 s before), no box voxel outside its box,
//  - ray casting: behind a return unobserved, between sensor and return free,
//  - the evaluators accept a 3 s future set;
// and, without the data, a broken synthetic PandaSet scene is refused with the file named.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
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

const fs::path kData = OCC4D_PANDASET_DATA_DIR;
constexpr double kGridHeight = 1.84;  // occ4d-import's PandaSet default --sensor-height

bool havePandas() {
  return std::system((std::string(OCC4D_PYTHON3) + " -c 'import pandas' > /dev/null 2>&1").c_str()) == 0;
}

bool haveData() {
  std::error_code ec;
  if (!fs::exists(kData / "lidar" / "poses.json", ec)) {
    std::fprintf(stderr,
                 "\n*** PandaSet scene 002 is missing: %s/lidar/poses.json does not exist.\n"
                 "*** Point CMake at it with -DOCC4D_PANDASET_DATA_DIR=/path/to/pandaset-002.\n\n",
                 kData.string().c_str());
    return false;
  }
  if (!havePandas()) {
    std::fprintf(stderr, "\n*** %s cannot import pandas: install python3-pandas (tools/setup-debian.sh).\n\n",
                 OCC4D_PYTHON3);
    return false;
  }
  return true;
}

#define REQUIRE_PANDASET() \
  if (!haveData())         \
  GTEST_SKIP() << "PandaSet or pandas missing: " << kData.string() << " (see the message above)"

std::string runOutput(const std::string& cmd, int* rc) {
  const fs::path out = fs::temp_directory_path() / ("occ4d_test_pandaset_out_" + std::to_string(::getpid()));
  const int r = std::system((cmd + " > " + out.string() + " 2>&1").c_str());
  *rc = WIFEXITED(r) ? WEXITSTATUS(r) : -1;
  std::ifstream in(out);
  std::stringstream s;
  s << in.rdbuf();
  fs::remove(out);
  return s.str();
}

struct ImportedSet {
  fs::path dir;
  std::string output;
  std::vector<sim::SequenceData> seqs;
  std::vector<nlohmann::json> manifests;
  nlohmann::json dataset;
};

std::map<std::string, ImportedSet>& cache() {
  static std::map<std::string, ImportedSet> c;
  return c;
}

fs::path tempPath(const std::string& tag) {
  return fs::temp_directory_path() / ("occ4d_test_pandaset_" + std::to_string(::getpid()) + "_" + tag);
}

/// This process's own TMPDIR for the importer: its converter's temporary directory goes there, so
/// that the check that it is removed sees no other test process's (ctest runs them in parallel).
const fs::path& importerTmp() {
  static const fs::path dir = [] {
    const fs::path d = tempPath("importer_tmp");
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

const ImportedSet& imported(const std::string& flags) {
  auto it = cache().find(flags);
  if (it != cache().end()) return it->second;
  ImportedSet s;
  std::string tag = flags;
  for (char& c : tag)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  s.dir = tempPath("set" + tag);
  fs::remove_all(s.dir);
  int rc = 0;
  s.output = runOutput("TMPDIR=" + importerTmp().string() + " " + std::string(OCC4D_IMPORT_EXE) + " " +
                           kData.string() + " -o " + s.dir.string() + " -q " + flags,
                       &rc);
  EXPECT_EQ(rc, 0) << s.output;
  const auto listed = sim::listSequences(s.dir.string());
  for (const std::string& name : listed.ok() ? *listed : std::vector<std::string>{}) {
    s.seqs.push_back(sim::readSequence((s.dir / name).string()).value());
    s.manifests.push_back(nlohmann::json::parse(std::ifstream(s.dir / name / "manifest.json")));
  }
  if (fs::exists(s.dir / "dataset.json"))
    s.dataset = nlohmann::json::parse(std::ifstream(s.dir / "dataset.json"));
  return cache().emplace(flags, std::move(s)).first->second;
}

/// The scene converted here into occ4d's import format (the importer's input), read back.
const import::InputSequence& raw() {
  static import::InputSequence in;
  static bool loaded = false;
  if (!loaded) {
    const fs::path dir = tempPath("converted");
    fs::remove_all(dir);
    int rc = 0;
    const std::string out = runOutput(std::string(OCC4D_PYTHON3) + " " + OCC4D_PANDASET_SCRIPT + " " +
                                          kData.string() + " " + dir.string() + " --quiet",
                                      &rc);
    EXPECT_EQ(rc, 0) << out;
    in = import::readInput(dir.string()).value();
    fs::remove_all(dir);
    loaded = true;
  }
  return in;
}

/// PandaSet's own LiDAR poses (lidar/poses.json), read here.
const nlohmann::json& lidarPoses() {
  static const nlohmann::json j = nlohmann::json::parse(std::ifstream(kData / "lidar" / "poses.json"));
  return j;
}

class CleanUp : public ::testing::Environment {
 public:
  void TearDown() override {
    for (auto& [k, s] : cache()) fs::remove_all(s.dir);
    fs::remove_all(importerTmp());
  }
};
const auto* const kCleanUp = ::testing::AddGlobalTestEnvironment(new CleanUp);

// ---- geometry computed here, from the converted input ---------------------------------------

/// World pose of input frame k's grid frame: ego axes, at the LiDAR's x and y, `height` above
/// the ego origin (the road).
Eigen::Isometry3d worldGrid(size_t k, double height = kGridHeight) {
  const import::InputFrame& f = raw().frames[k];
  Eigen::Isometry3d T_eg = Eigen::Isometry3d::Identity();
  T_eg.translation() = f.T_ego_lidar.translation();
  T_eg.translation().z() = height;
  return f.T_world_ego * T_eg;
}

Eigen::Isometry3d worldLidar(size_t k) { return raw().frames[k].T_world_ego * raw().frames[k].T_ego_lidar; }

Eigen::Isometry3d worldBox(size_t k, const import::InputBox& b) {
  return worldLidar(k) * Eigen::Translation3d(b.bottom_centre.cast<double>()) *
         Eigen::AngleAxisd(double(b.yaw), Eigen::Vector3d::UnitZ());
}

const import::InputBox* boxOf(size_t k, uint32_t id) {
  for (const auto& b : raw().frames[k].boxes)
    if (uint32_t(b.instance) == id) return &b;
  return nullptr;
}

size_t inputFrameOf(const std::string& dir) {
  for (size_t k = 0; k < raw().frames.size(); ++k)
    if (raw().frames[k].dir == dir) return k;
  ADD_FAILURE() << "unknown frame " << dir;
  return 0;
}

size_t presentInputFrame(const nlohmann::json& m) {
  return inputFrameOf(m["import"]["present_input_frame"].get<std::string>());
}

struct IoUs {
  double aggregate = 0, sweep = 0;
};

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

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + long(v.size() / 2), v.end());
  return v[v.size() / 2];
}

/// Median height in the grid frame of input frame k of its road points 3..12 m from the LiDAR.
double roadHeightInGrid(size_t k, double height) {
  const import::InputFrame& f = raw().frames[k];
  const Eigen::Isometry3d T_gl = worldGrid(k, height).inverse() * worldLidar(k);
  std::vector<double> z;
  for (size_t i = 0; i < f.points.size(); ++i) {
    const double r = f.points[i].head<2>().norm();
    if (f.labels[i] == 11 && r > 3 && r < 12) z.push_back((T_gl * f.points[i].cast<double>()).z());
  }
  return median(z);
}

}  // namespace

TEST(ImportPandaSet, DefaultCommandMakesTenWindowsAndSaysWhatItDid) {
  REQUIRE_PANDASET();
  const ImportedSet& s = imported("");
  ASSERT_EQ(s.seqs.size(), 10u) << s.output;  // 16 keyframes, h = 2, f = 4
  EXPECT_NE(s.output.find("16 sweeps (frames 00..75), sensor 0"), std::string::npos) << s.output;
  EXPECT_NE(s.output.find("second-LiDAR duplicates"), std::string::npos) << s.output;
  EXPECT_NE(s.output.find("m above the road"), std::string::npos) << s.output;
  EXPECT_NE(s.output.find("10 sequences of h = 2 + present + f = 4"), std::string::npos) << s.output;
  EXPECT_EQ(s.dataset["format"], "pandaset");
  EXPECT_EQ(s.dataset["source"], fs::absolute(kData).lexically_normal().string());
  for (const auto& q : s.seqs) {
    EXPECT_EQ(q.frames.size(), 7u);
    EXPECT_EQ(q.observed.size(), 3u);
    EXPECT_NEAR(q.dt, 0.5, 1e-9);
  }
  // docs/IMPORT.md: frame 00 holds 91 objects once the second LiDAR's copies are dropped.
  EXPECT_EQ(raw().frames[0].boxes.size(), 91u);
  EXPECT_EQ(raw().frames.size(), 16u);
  // A 3 s future: 16 - 2 - 6 = 8 windows; every 2nd keyframe (1 Hz): 8 frames, 2 windows.
  EXPECT_EQ(imported("--future 6").seqs.size(), 8u) << imported("--future 6").output;
  const ImportedSet& k2 = imported("--keyframe-step 2");
  ASSERT_EQ(k2.seqs.size(), 2u) << k2.output;
  EXPECT_NEAR(k2.seqs[0].dt, 1.0, 1e-9);
  EXPECT_EQ(k2.manifests[0]["import"]["input_frames"][1], "frame_10");
  // The converter's temp dir is gone (from this process's importer TMPDIR).
  for (const auto& e : fs::directory_iterator(importerTmp()))
    if (e.path().filename().string().rfind("occ4d-import-pandaset-", 0) == 0)
      ADD_FAILURE() << "temp dir left behind: " << e.path();
}

TEST(ImportPandaSet, RoadLiesAtTheSensorHeightBelowTheGridOrigin) {
  REQUIRE_PANDASET();
  // The LiDAR's own height above the road, as the converter measured it.
  const double lidar = imported("").dataset["pandaset"]["lidar_height_above_road_m"].get<double>();
  EXPECT_GT(lidar, 0.2);
  EXPECT_LT(lidar, 0.4);
  for (double h : {kGridHeight, 2.5}) {
    const ImportedSet& s = imported(h == kGridHeight ? "" : "--sensor-height 2.5");
    std::vector<double> sweep_road, voxel_road;
    for (size_t w = 0; w < s.seqs.size(); ++w) {
      const size_t k = presentInputFrame(s.manifests[w]);
      sweep_road.push_back(roadHeightInGrid(k, h));
      const sim::SequenceData& q = s.seqs[w];
      std::vector<double> z;
      for (const auto& v : q.frameAt(0)->semantics)
        if (v.label == 11) {
          const Eigen::Vector3f c = q.grid.centerOfIndex(v.index);
          if (c.head<2>().norm() < 12) z.push_back(c.z());
        }
      voxel_road.push_back(median(z));
    }
    const double ms = median(sweep_road), mv = median(voxel_road);
    std::printf(
        "[ road, --sensor-height %.2f ] LiDAR %.3f m above the road; road points 3-12 m away at z = %.3f m "
        "in the grid frame (median over presents), road voxels' centres at %.3f m\n",
        h, lidar, ms, mv);
    EXPECT_NEAR(ms, -h, 0.05);
    EXPECT_NEAR(mv, -h, 0.5 * double(s.seqs[0].grid.voxel_size.z()) + 0.05);
  }
}

TEST(ImportPandaSet, EgoPosesComeFromTheLidarPosesOnTheRoad) {
  REQUIRE_PANDASET();
  const ImportedSet& s = imported("");
  const double lidar = s.dataset["pandaset"]["lidar_height_above_road_m"].get<double>();
  const nlohmann::json& poses = lidarPoses();
  ASSERT_EQ(poses.size(), 80u);
  for (size_t w = 0; w < s.seqs.size(); ++w) {
    const size_t k0 = presentInputFrame(s.manifests[w]);
    EXPECT_TRUE(s.seqs[w].T_world_present.isApprox(worldGrid(k0), 1e-9));
    for (const sim::FrameData& f : s.seqs[w].frames) {
      const size_t k = size_t(int(k0) + f.t);
      const int pandaset_frame = std::stoi(raw().frames[k].dir.substr(6));
      const nlohmann::json& p = poses[size_t(pandaset_frame)];
      const Eigen::Vector3d pos(p["position"]["x"], p["position"]["y"], p["position"]["z"]);
      const Eigen::Quaterniond q(p["heading"]["w"], p["heading"]["x"], p["heading"]["y"], p["heading"]["z"]);
      // Grid origin: the LiDAR's position, raised to 1.84 m above the road below it.
      EXPECT_LT((f.T_world_ego.translation() - (pos + Eigen::Vector3d(0, 0, kGridHeight - lidar))).norm(),
                1e-6);
      // Ego x (forward) = the LiDAR's y axis on the ground; z up: gravity-aligned.
      Eigen::Vector3d fwd = q.toRotationMatrix().col(1);
      fwd.z() = 0;
      EXPECT_LT((f.T_world_ego.linear().col(0) - fwd.normalized()).norm(), 1e-6);
      EXPECT_NEAR(f.T_world_ego.linear()(2, 2), 1.0, 1e-12);
      // The LiDAR itself is where poses.json says.
      EXPECT_LT((worldLidar(k).translation() - pos).norm(), 1e-6);
    }
  }
}

TEST(ImportPandaSet, StaticOccupancyOfConsecutiveFramesAgreesInTheWorldFrame) {
  REQUIRE_PANDASET();
  const IoUs c = worldAgreement(imported(""), 1), f = worldAgreement(imported("--grid fine"), 1);
  const IoUs rc = worldAgreement(imported(""), 2, 11), rf = worldAgreement(imported("--grid fine"), 2, 11);
  std::printf(
      "[ IoU in the world frame of the present frames of consecutive windows ] ground truth / single sweep\n"
      "  static classes, 0.5 s apart: coarse %5.1f %% / %5.1f %%, fine %5.1f %% / %5.1f %%\n"
      "  road only,      1 s apart:   coarse %5.1f %% / %5.1f %%, fine %5.1f %% / %5.1f %%\n",
      100 * c.aggregate, 100 * c.sweep, 100 * f.aggregate, 100 * f.sweep, 100 * rc.aggregate, 100 * rc.sweep,
      100 * rf.aggregate, 100 * rf.sweep);
  EXPECT_GT(c.aggregate, 0.6);
  EXPECT_GT(f.aggregate, 0.4);
  EXPECT_GT(rc.aggregate, 0.6);
}

TEST(ImportPandaSet, EveryTrackedBoxFlowMatchesItsDisplacement) {
  REQUIRE_PANDASET();
  for (const char* flags : {"", "--grid fine", "--keyframe-step 2"}) {
    const ImportedSet& s = imported(flags);
    const size_t step = std::string(flags) == "--keyframe-step 2" ? 2 : 1;
    size_t checked = 0, moving = 0;
    double worst = 0;
    for (size_t w = 0; w < s.seqs.size(); ++w) {
      const sim::SequenceData& q = s.seqs[w];
      const size_t p0 = presentInputFrame(s.manifests[w]);  // in raw(), which holds every keyframe
      const Eigen::Isometry3d T_pw = worldGrid(p0).inverse();
      for (const sim::FrameData& f : q.frames) {
        const long kk = long(p0) + long(step) * f.t;
        ASSERT_GE(kk, 0);
        const size_t k = size_t(kk);
        std::map<uint32_t, std::pair<Eigen::Vector3d, size_t>> per_instance;
        for (const sim::MovableLabel& m : f.movable) {
          const Eigen::Vector3d target = q.grid.centerOfIndex(m.index).cast<double>() + m.flow.cast<double>();
          auto& acc = per_instance.try_emplace(m.instance, Eigen::Vector3d::Zero(), size_t(0)).first->second;
          acc.first += target;
          ++acc.second;
        }
        for (const auto& [id, acc] : per_instance) {
          const import::InputBox* now = boxOf(k, id);
          ASSERT_NE(now, nullptr) << "instance " << id << " has voxels but no box at " << raw().frames[k].dir;
          // The box 0.5 s x step before: the 10 Hz track's box step keyframes earlier.
          const import::InputBox* prev = k >= step ? boxOf(k - step, id) : nullptr;
          const Eigen::Vector3d c_now = T_pw * worldBox(k, *now) * Eigen::Vector3d(0, 0, 0.5 * now->h);
          const Eigen::Vector3d c_prev =
              prev ? T_pw * worldBox(k - step, *prev) * Eigen::Vector3d(0, 0, 0.5 * prev->h) : c_now;
          const double err = (acc.first / double(acc.second) - c_prev).norm();
          worst = std::max(worst, err);
          EXPECT_LT(err, 1e-3) << "instance " << id << " at " << raw().frames[k].dir << " " << flags;
          if ((c_now - c_prev).norm() > 1.0) ++moving;
          ++checked;
        }
      }
    }
    std::printf(
        "[ flow %s ] %zu box-frames checked (%zu moved > 1 m since the previous keyframe), worst |mean(voxel "
        "+ "
        "flow) - box centre at t-1| = %.2g m\n",
        flags, checked, moving, worst);
    EXPECT_GT(checked, 50u);
    EXPECT_GT(moving, 5u);
  }
}

TEST(ImportPandaSet, NoBoxVoxelFallsOutsideItsBox) {
  REQUIRE_PANDASET();
  for (const char* flags : {"", "--grid fine"}) {
    const ImportedSet& s = imported(flags);
    size_t inflated = 0, fallback = 0, fine_movable = 0;
    for (size_t w = 0; w < s.seqs.size(); ++w) {
      const sim::SequenceData& q = s.seqs[w];
      const GridSpec& g = q.grid;
      const size_t k0 = presentInputFrame(s.manifests[w]);
      const Eigen::Isometry3d T_wp = worldGrid(k0);
      const double half_diag = 0.5 * g.voxel_size.cast<double>().norm();
      for (const sim::FrameData& f : q.frames) {
        const size_t k = size_t(int(k0) + f.t);
        std::map<uint32_t, size_t> count;
        for (const sim::MovableLabel& m : f.movable) ++count[m.instance];
        for (const sim::MovableLabel& m : f.movable) {
          const import::InputBox* b = boxOf(k, m.instance);
          ASSERT_NE(b, nullptr);
          EXPECT_EQ(m.cls, b->cls);
          const Eigen::Isometry3d T_bp = worldBox(k, *b).inverse() * T_wp;
          if (inBox(*b, T_bp * g.centerOfIndex(m.index).cast<double>(), 1e-4)) {
            ++inflated;
            continue;
          }
          const Eigen::Vector3d centre = T_bp.inverse() * Eigen::Vector3d(0, 0, 0.5 * b->h);
          EXPECT_EQ(count[m.instance], 1u) << "instance " << m.instance << " at " << raw().frames[k].dir;
          EXPECT_EQ(g.indexOf(centre.cast<float>()).value_or(~0u), m.index);
          ++fallback;
        }
        for (const sim::SemanticVoxel& v : f.semantics) {
          if (!isMovableClass(v.label)) continue;
          ++fine_movable;
          bool ok = false;
          for (const import::InputBox& b : raw().frames[k].boxes)
            if (b.cls == v.label &&
                inBox(b, worldBox(k, b).inverse() * T_wp * g.centerOfIndex(v.index).cast<double>(),
                      half_diag))
              ok = true;
          EXPECT_TRUE(ok) << "fine voxel " << v.index << " (" << className(v.label) << ") is in no box at "
                          << raw().frames[k].dir;
        }
      }
    }
    std::printf(
        "[ boxes %s ] %zu inflated voxels inside their box, %zu single-voxel small boxes, %zu fine "
        "movable voxels\n",
        flags, inflated, fallback, fine_movable);
    EXPECT_GT(inflated, 100u);
    EXPECT_GT(fine_movable, 100u);
  }
}

TEST(ImportPandaSet, BehindAReturnIsUnobservedAndBetweenSensorAndReturnIsFree) {
  REQUIRE_PANDASET();
  const ImportedSet& s = imported("");
  const sim::SequenceData& q = s.seqs[0];
  const GridSpec& g = q.grid;
  const size_t k0 = presentInputFrame(s.manifests[0]);
  size_t behind_unobserved = 0, between_free = 0, hit_cells = 0, random_unobserved = 0, ambiguous = 0,
         checked = 0;
  for (int t : {0, -1}) {
    const size_t k = size_t(int(k0) + t);
    const import::InputFrame& f = raw().frames[k];
    const Eigen::Isometry3d T_pl = worldGrid(k0).inverse() * worldLidar(k);
    const Eigen::Vector3d sensor = T_pl.translation();
    std::vector<Eigen::Vector3d> returns;
    for (size_t i = 0; i < f.points.size(); ++i)
      if (f.labels[i] != 0) returns.push_back(T_pl * f.points[i].cast<double>());
    const ObservedFrame of = toObservedFrame(q, t);
    const sim::ObservedData* obs = nullptr;
    for (const auto& o : q.observed)
      if (o.t == t) obs = &o;
    ASSERT_NE(obs, nullptr);
    std::unordered_set<uint32_t> listed;
    for (const auto& v : obs->voxels) listed.insert(v.index);
    std::set<uint32_t> hit;
    for (const auto& r : returns)
      if (auto i = g.indexOf(r.cast<float>())) hit.insert(*i);
    EXPECT_EQ(hit.size(), listed.size());
    // Sensor below the grid origin: PandaSet's LiDAR is 0.28 m above the road, the origin 1.84 m.
    EXPECT_LT(sensor.z(), -1.0);
    std::mt19937_64 rng(11 + uint64_t(-t));
    std::vector<std::pair<uint32_t, int>> samples;
    std::uniform_int_distribution<size_t> pick(0, returns.size() - 1);
    const double vox = double(g.voxel_size.x());
    for (int n = 0; n < 300; ++n) {
      const Eigen::Vector3d& r = returns[pick(rng)];
      const Eigen::Vector3d dir = (r - sensor).normalized();
      for (double m : {1.0, 2.5, 4.0})
        if (auto i = g.indexOf((r + m * vox * dir).cast<float>())) samples.push_back({*i, 0});
      for (double fr : {0.3, 0.6, 0.9})
        if (auto i = g.indexOf((sensor + fr * (r - sensor)).cast<float>())) samples.push_back({*i, 1});
    }
    std::uniform_int_distribution<uint32_t> any(0, uint32_t(g.numVoxels() - 1));
    for (int n = 0; n < 400; ++n) samples.push_back({any(rng), 2});
    for (const auto& [cell, kind] : samples) {
      const Eigen::Vector3d lo =
          (g.origin + g.voxel_size.cwiseProduct(g.cellOfIndex(cell).cast<float>())).cast<double>();
      const Eigen::Vector3d hi = lo + g.voxel_size.cast<double>();
      bool crossed = false, grazing = false;
      for (const auto& r : returns) {
        if (segmentInBox(sensor, r, lo, hi) > 1e-5) {
          crossed = true;
          break;
        }
        if (segmentInBox(sensor, r, lo.array() - 1e-5, hi.array() + 1e-5) > 0) grazing = true;
      }
      if (!crossed && grazing) {
        ++ambiguous;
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
        EXPECT_FALSE(observed) << "cell " << cell << " no ray reached is marked observed";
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
  EXPECT_GT(between_free, 300u);
}

TEST(ImportPandaSet, EvaluatorsAcceptAThreeSecondFutureSet) {
  REQUIRE_PANDASET();
  const ImportedSet& s = imported("--future 6");
  ASSERT_EQ(s.seqs.size(), 8u);
  int rc = 0;
#ifdef OCC4D_FORECAST_EVAL_EXE
  const std::string fe =
      runOutput(std::string(OCC4D_FORECAST_EVAL_EXE) + " --gt " + s.dir.string() + " --score --inflate", &rc);
  EXPECT_EQ(rc, 0) << fe;
  EXPECT_NE(fe.find("kinematic"), std::string::npos) << fe;
#endif
#ifdef OCC4D_PLAN_EVAL_EXE
  const std::string pe = runOutput(
      std::string(OCC4D_PLAN_EVAL_EXE) + " --gt " + s.dir.string() + " -f oracle -f kinematic", &rc);
  EXPECT_EQ(rc, 0) << pe;
  EXPECT_NE(pe.find("8 sequences"), std::string::npos) << pe;
  EXPECT_NE(pe.find("6 steps x 0.5 s"), std::string::npos) << pe;
#endif
  (void)rc;
}

// A broken PandaSet scene (no data needed): a tiny synthetic sweep and cuboid pickle, no poses.json.
TEST(ImportPandaSetCli, MissingPosesJsonIsRefusedWithTheFileNamed) {
  if (!havePandas()) GTEST_SKIP() << OCC4D_PYTHON3 << " cannot import pandas (install python3-pandas)";
  const fs::path dir = tempPath("broken");
  fs::remove_all(dir);
  fs::create_directories(dir / "lidar");
  fs::create_directories(dir / "annotations" / "cuboids");
  fs::create_directories(dir / "annotations" / "semseg");
  int rc = 0;
  const std::string make =
      runOutput(std::string(OCC4D_PYTHON3) + " -c \"import pandas as pd; d = '" + dir.string() +
                    "'; pd.DataFrame({'x': [1.0], 'y': [2.0], 'z': [0.0], 'i': [5.0], 't': [0.0], 'd': [0]})"
                    ".to_pickle(d + '/lidar/00.pkl.gz'); pd.DataFrame({'class': [7]}).to_pickle(d + "
                    "'/annotations/semseg/00.pkl.gz')\"",
                &rc);
  ASSERT_EQ(rc, 0) << make;
  const fs::path out = tempPath("broken_out");
  const std::string o =
      runOutput(std::string(OCC4D_IMPORT_EXE) + " " + dir.string() + " -o " + out.string(), &rc);
  EXPECT_EQ(rc, 1) << o;
  EXPECT_NE(o.find((dir / "lidar" / "poses.json").string() + ": missing"), std::string::npos) << o;
  EXPECT_FALSE(fs::exists(out / "dataset.json"));
  // Said to be PandaSet but holding no lidar/: named too.
  fs::remove_all(dir / "lidar");
  const std::string o2 = runOutput(
      std::string(OCC4D_IMPORT_EXE) + " " + dir.string() + " -o " + out.string() + " --format pandaset", &rc);
  EXPECT_EQ(rc, 1) << o2;
  EXPECT_NE(o2.find((dir / "lidar").string() + ": missing"), std::string::npos) << o2;
  fs::remove_all(dir);
  fs::remove_all(out);
}
