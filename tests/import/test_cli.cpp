// occ4d-import on tiny synthetic inputs written to a temp dir: a valid one imports, and each kind
// of bad input stops the program with a nonzero exit and a message naming the file and the fault.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "occ4d/sim/npy.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using nlohmann::json;

namespace {

std::string runOutput(const std::string& cmd, int* rc) {
  const fs::path out =
      fs::temp_directory_path() / ("occ4d_test_import_cli_out_" + std::to_string(::getpid()));
  const int r = std::system((cmd + " > " + out.string() + " 2>&1").c_str());
  *rc = WIFEXITED(r) ? WEXITSTATUS(r) : -1;
  std::ifstream in(out);
  std::stringstream s;
  s << in.rdbuf();
  fs::remove(out);
  return s.str();
}

void writeNpy(const fs::path& p, const std::string& bytes) { std::ofstream(p, std::ios::binary) << bytes; }

std::string floats(const std::vector<float>& v, const std::vector<size_t>& shape) {
  return sim::npy::toNpy(v, shape);
}
std::string bytesU8(const std::vector<uint8_t>& v) { return sim::npy::toNpy(v, {v.size()}); }
std::string ints(const std::vector<int32_t>& v) { return sim::npy::toNpy(v, {v.size()}); }

/// A small valid input: 8 frames, a ring of road points and a wall, one car driving along +y of the
/// LiDAR frame (x right, y forward), one traffic cone.
struct Synthetic {
  fs::path root;
  json manifest;

  explicit Synthetic(const std::string& name) {
    root = fs::temp_directory_path() / ("occ4d_test_import_cli_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(root);
    fs::create_directories(root);
    manifest["classes"] = {
        "noise",      "barrier",    "bicycle",      "bus",     "car",       "construction_vehicle",
        "motorcycle", "pedestrian", "traffic_cone", "trailer", "truck",     "driveable_surface",
        "other_flat", "sidewalk",   "terrain",      "manmade", "vegetation"};
    json frames = json::array();
    for (int k = 0; k < 8; ++k) {
      char dir[16];
      std::snprintf(dir, sizeof(dir), "frame_%02d", k);
      fs::create_directories(root / dir);
      std::vector<float> pts;
      std::vector<uint8_t> lab;
      for (int i = 0; i < 60; ++i) {  // road ring, 1.84 m below the sensor
        const double a = i * 2 * M_PI / 60;
        pts.insert(pts.end(), {float(8 * std::cos(a)), float(8 * std::sin(a)), -1.84f, 10.f});
        lab.push_back(11);
      }
      for (int i = 0; i < 20; ++i) {  // a wall at x = 15 m
        pts.insert(pts.end(), {15.f, float(-5 + 0.5 * i), 0.f, 10.f});
        lab.push_back(15);
      }
      const float car_y = 10.f + 2.f * float(k);
      for (int i = 0; i < 10; ++i) {  // the car's left side facing the sensor
        pts.insert(pts.end(), {-4.1f, car_y - 2.f + 0.4f * float(i), -0.8f, 10.f});
        lab.push_back(4);
      }
      pts.insert(pts.end(), {0.1f, 0.1f, -0.3f, 1.f});  // the ego's own body: noise
      lab.push_back(0);
      writeNpy(root / dir / "points.npy", floats(pts, {pts.size() / 4, 4}));
      writeNpy(root / dir / "labels.npy", bytesU8(lab));
      writeNpy(root / dir / "boxes.npy",
               floats({-5.f, car_y, -1.84f, 2.f, 4.6f, 1.6f, 0.f, 6.f, 3.f, -1.84f, 0.4f, 0.4f, 0.7f, 0.f},
                      {2, 7}));
      writeNpy(root / dir / "box_class.npy", bytesU8({4, 8}));
      writeNpy(root / dir / "box_instance.npy", ints({5, 9}));
      json f;
      f["dir"] = dir;
      f["timestamp_us"] = 1000000 + int64_t(k) * 500000 + (k % 2) * 30000;
      f["T_world_ego"] = {{"rotation_wxyz", {1.0, 0.0, 0.0, 0.0}},
                          {"translation", {100.0 + 4.0 * k, 50.0, 0.0}}};
      f["T_ego_lidar"] = {{"rotation_wxyz", {0.70710678, 0.0, 0.0, -0.70710678}},
                          {"translation", {0.94, 0.0, 1.84}}};
      f["points"] = lab.size();
      f["boxes"] = 2;
      frames.push_back(f);
    }
    manifest["frames"] = frames;
    save();
  }
  ~Synthetic() { fs::remove_all(root); }
  void save() const { std::ofstream(root / "sequence.json") << manifest.dump(1); }

  /// Runs the importer into root/out; returns its output.
  std::string import(int* rc, const std::string& flags = "") const {
    return runOutput(std::string(OCC4D_IMPORT_EXE) + " " + root.string() + " -o " + (root / "out").string() +
                         " -q " + flags,
                     rc);
  }
};

void expectRefused(const Synthetic& s, const std::vector<std::string>& needles) {
  int rc = 0;
  const std::string out = s.import(&rc);
  EXPECT_NE(rc, 0) << out;
  EXPECT_LT(rc, 128) << "crashed: " << out;  // an error exit, not a signal
  for (const std::string& n : needles)
    EXPECT_NE(out.find(n), std::string::npos) << "missing '" << n << "' in: " << out;
  EXPECT_FALSE(fs::exists(s.root / "out" / "dataset.json"));
}

}  // namespace

TEST(ImportCli, HelpAnswers) {
  int rc = 0;
  const std::string out = runOutput(std::string(OCC4D_IMPORT_EXE) + " --help", &rc);
  EXPECT_EQ(rc, 0);
  for (const char* s :
       {"--grid", "--history", "--future", "--full-pose", "--observe-all", "sequence.json", "docs/IMPORT.md"})
    EXPECT_NE(out.find(s), std::string::npos) << s << " not in --help:\n" << out;
}

TEST(ImportCli, ValidSyntheticInputImports) {
  Synthetic s("valid");
  int rc = 0;
  const std::string out = s.import(&rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("8 frames"), std::string::npos) << out;
  EXPECT_NE(out.find("2 sequences"), std::string::npos) << out;  // 8 - 2 - 4
  const auto listed = sim::listSequences((s.root / "out").string());
  ASSERT_TRUE(listed.ok()) << listed.status().message;
  const std::vector<std::string>& names = *listed;
  ASSERT_EQ(names.size(), 2u);
  sim::SequenceData q;
  q = sim::readSequence((s.root / "out" / names[0]).string()).value();
  // The car drives 2 m per frame along the LiDAR's +y (the ego's forward) in the LiDAR frame,
  // and the ego 4 m along the world's x: 6 m per frame in the world, so in the present frame its
  // backward flow averages 6 m backwards.
  const sim::FrameData* f = q.frameAt(1);
  ASSERT_NE(f, nullptr);
  ASSERT_FALSE(f->movable.empty());
  Eigen::Vector3f mean = Eigen::Vector3f::Zero();
  for (const auto& m : f->movable) {
    EXPECT_EQ(m.instance, 5u);
    mean += m.flow;
  }
  mean /= float(f->movable.size());
  EXPECT_NEAR(mean.x(), -6.0f, 0.3f);
  EXPECT_NEAR(mean.y(), 0.0f, 0.3f);
  const json summary = json::parse(std::ifstream(s.root / "out" / "dataset.json"))["summary"];
  EXPECT_EQ(summary["noise_points"], 8);
  EXPECT_EQ(summary["static_class_boxes"], 8);  // the cone
  EXPECT_NEAR(q.frameAt(1)->stamp, 0.53, 1e-9);
  ASSERT_EQ(q.observed.size(), 3u);
  EXPECT_FALSE(q.observed[0].observed_mask.empty());
  // --observe-all: observations for the future frames too.
  const std::string out2 = s.import(&rc, "--force --observe-all --history 1 --future 1");
  ASSERT_EQ(rc, 0) << out2;
  q = sim::readSequence((s.root / "out" / "seq_00000").string()).value();
  EXPECT_EQ(q.observed.size(), 3u);
  // An existing set is not overwritten without --force.
  const std::string out3 = s.import(&rc);
  EXPECT_EQ(rc, 2);
  EXPECT_NE(out3.find("--force"), std::string::npos) << out3;
}

TEST(ImportCli, MissingFileIsNamed) {
  Synthetic s("missing");
  fs::remove(s.root / "frame_03" / "labels.npy");
  expectRefused(s, {"frame_03/labels.npy", "missing"});
}

TEST(ImportCli, MissingSequenceJsonOrFrameDirIsNamed) {
  Synthetic s("nojson");
  fs::remove_all(s.root / "frame_05");
  expectRefused(s, {"frame_05/points.npy", "missing"});
  fs::remove(s.root / "sequence.json");
  expectRefused(s, {"sequence.json", "missing"});
}

TEST(ImportCli, MismatchedArrayLengthsAreNamed) {
  Synthetic s("lengths");
  writeNpy(s.root / "frame_02" / "labels.npy", bytesU8(std::vector<uint8_t>(12, 11)));
  expectRefused(s, {"frame_02/labels.npy", "has 12 labels but points.npy has 91 points"});
  Synthetic b("boxlengths");
  writeNpy(b.root / "frame_04" / "box_instance.npy", ints({5}));
  expectRefused(b, {"frame_04/box_instance.npy", "one instance id per box"});
  Synthetic c("manifestcount");
  c.manifest["frames"][1]["points"] = 5000;
  c.save();
  expectRefused(c, {"sequence.json", "frame_01", "'points' says 5000 but frame_01/points.npy has 91"});
}

TEST(ImportCli, NanPointIsNamed) {
  Synthetic s("nan");
  std::vector<float> pts(91 * 4, 1.0f);
  pts[4 * 17 + 1] = std::nanf("");
  writeNpy(s.root / "frame_01" / "points.npy", floats(pts, {91, 4}));
  expectRefused(s, {"frame_01/points.npy", "point 17 is not finite"});
}

TEST(ImportCli, UnknownClassIdsAreNamed) {
  Synthetic s("class");
  std::vector<uint8_t> lab(91, 11);
  lab[40] = 23;
  writeNpy(s.root / "frame_06" / "labels.npy", bytesU8(lab));
  expectRefused(s, {"frame_06/labels.npy", "point 40 has class id 23"});
  Synthetic b("boxclass");
  writeNpy(b.root / "frame_00" / "box_class.npy", bytesU8({4, 40}));
  expectRefused(b, {"frame_00/box_class.npy", "box 1 has class id 40"});
  Synthetic c("classlist");
  c.manifest["classes"][4] = "automobile";
  c.save();
  expectRefused(c, {"sequence.json", "classes[4] must be 'car'"});
}

TEST(ImportCli, NonUnitQuaternionIsNamed) {
  Synthetic s("quat");
  s.manifest["frames"][3]["T_world_ego"]["rotation_wxyz"] = {0.9, 0.1, 0.0, 0.0};
  s.save();
  expectRefused(s, {"sequence.json", "frame_03", "T_world_ego", "not a unit quaternion"});
}

TEST(ImportCli, TimestampsGoingBackwardsAreNamed) {
  Synthetic s("time");
  s.manifest["frames"][4]["timestamp_us"] = 1200000;
  s.save();
  expectRefused(s, {"sequence.json", "frame_04", "timestamp_us 1200000 is not after frame_03"});
}

TEST(ImportCli, BadJsonIsNamed) {
  Synthetic s("json");
  std::ofstream(s.root / "sequence.json") << "{\"frames\": [ {\"dir\": \"frame_00\", ";
  expectRefused(s, {"sequence.json", "not valid JSON"});
  Synthetic b("jsonfields");
  b.manifest["frames"][2].erase("T_ego_lidar");
  b.save();
  expectRefused(b, {"sequence.json", "frame_02", "'T_ego_lidar' is missing"});
}

TEST(ImportCli, BadNpyIsNamed) {
  Synthetic s("npy");
  std::ofstream(s.root / "frame_07" / "boxes.npy") << "not an array";
  expectRefused(s, {"frame_07/boxes.npy", "magic"});
  Synthetic b("boxnan");
  writeNpy(b.root / "frame_07" / "boxes.npy", floats({1, 2, 3, 4, 5, 6, 7, 1, 2, 3, -4, 5, 6, 7}, {2, 7}));
  expectRefused(b, {"frame_07/boxes.npy", "box 1 has a size (w, l, h) that is not positive"});
}

TEST(ImportCli, FarAwayPointsAndHugeBoxesAreCountedNotFatal) {
  Synthetic s("huge");
  std::vector<float> pts(91 * 4, 1.0f);
  pts[4 * 3] = 1e30f;       // far beyond any grid
  pts[4 * 5 + 2] = -3e38f;  // near float's limit
  writeNpy(s.root / "frame_03" / "points.npy", floats(pts, {91, 4}));
  writeNpy(
      s.root / "frame_03" / "boxes.npy",
      floats({-5.f, 10.f, -1.84f, 1e20f, 4.6f, 1.6f, 0.f, 6.f, 3.f, -1.84f, 0.4f, 0.4f, 0.7f, 0.f}, {2, 7}));
  int rc = 0;
  const std::string out = s.import(&rc);
  ASSERT_EQ(rc, 0) << out;
  const json summary = json::parse(std::ifstream(s.root / "out" / "dataset.json"))["summary"];
  EXPECT_GE(summary["points_outside_grid"].get<int>(), 2) << summary.dump();
}

TEST(ImportCli, TooFewFramesForTheWindowSaysWhatToChange) {
  Synthetic s("short");
  int rc = 0;
  const std::string out = s.import(&rc, "--history 4 --future 6");
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("needs 11"), std::string::npos) << out;
  EXPECT_NE(out.find("lower --history or --future"), std::string::npos) << out;
}
