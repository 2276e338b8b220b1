// The sequence files: .npy/.npz bytes, a write/read round trip, numpy reading them (and us reading
// numpy's), and the CLIs: byte-identical output for a seed, clear errors on bad input.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "occ4d/sim/npy.hpp"
#include "occ4d/sim/sequence_io.hpp"

namespace fs = std::filesystem;
using namespace occ4d;
using namespace occ4d::sim;

namespace {

fs::path tempDir(const std::string& name) {
  const fs::path p =
      fs::temp_directory_path() / ("occ4d_test_sim_" + std::to_string(::getpid()) + "_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

int run(const std::string& cmd) {
  const int rc = std::system((cmd + " > /dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string runOutput(const std::string& cmd, int* rc) {
  const fs::path out = fs::temp_directory_path() / ("occ4d_test_sim_out_" + std::to_string(::getpid()));
  const int r = std::system((cmd + " > " + out.string() + " 2>&1").c_str());
  *rc = WIFEXITED(r) ? WEXITSTATUS(r) : -1;
  const std::string s = slurp(out);
  fs::remove(out);
  return s;
}

}  // namespace

TEST(Npy, HeaderIsAlignedAndRoundTrips) {
  const std::vector<int32_t> v = {1, -2, 3, 400000, 5, 6};
  const std::string bytes = npy::toNpy(v, {3, 2});
  EXPECT_EQ(bytes.compare(0, 6, "\x93NUMPY"), 0);
  const size_t header = 10 + size_t(uint8_t(bytes[8])) + 256 * size_t(uint8_t(bytes[9]));
  EXPECT_EQ(header % 64, 0u);  // the format's alignment
  npy::Array a;
  std::string why;
  a = npy::parseNpy(bytes).value();
  EXPECT_EQ(a.descr, "<i4");
  EXPECT_EQ(a.shape, (std::vector<size_t>{3, 2}));
  for (size_t i = 0; i < v.size(); ++i) EXPECT_EQ(a.intAt(i), v[i]);
  const std::string f = npy::toNpy(std::vector<float>{0.5f, -1.25f}, {2});
  a = npy::parseNpy(f).value();
  EXPECT_EQ(a.shape, (std::vector<size_t>{2}));
  EXPECT_DOUBLE_EQ(a.floatAt(1), -1.25);
  why = npy::parseNpy("garbage").status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("magic"), std::string::npos);
}

TEST(Npz, StoredZipRoundTripsAndDetectsCorruption) {
  const fs::path dir = tempDir("npz");
  npy::NpzWriter w;
  w.add("a", npy::toNpy(std::vector<int32_t>{7, 8, 9}, {3}));
  w.add("b", npy::toNpy(std::vector<float>{1.5f}, {1, 1}));
  std::string why;
  why = w.write((dir / "x.npz").string()).message;
  ASSERT_TRUE(why.empty()) << why;
  std::map<std::string, npy::Array> z;
  z = npy::readNpz((dir / "x.npz").string()).value();
  ASSERT_EQ(z.size(), 2u);
  EXPECT_EQ(z["a"].intAt(2), 9);
  EXPECT_DOUBLE_EQ(z["b"].floatAt(0), 1.5);
  EXPECT_EQ(npy::crc32("123456789", 9), 0xCBF43926u);  // the standard check value
  std::string bytes = slurp(dir / "x.npz");
  bytes[100] ^= 0x55;  // inside member a's data
  std::ofstream(dir / "bad.npz", std::ios::binary) << bytes;
  z.clear();
  why = npy::readNpz((dir / "bad.npz").string()).status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("CRC"), std::string::npos) << why;
  fs::remove_all(dir);
}

TEST(SequenceIo, WriteReadRoundTrip) {
  SequenceParams p;
  const SequenceData s = generateSequence(p, 9, 1);
  const fs::path dir = tempDir("roundtrip");
  std::string why;
  why = writeSequence(s, (dir / s.name).string()).message;
  ASSERT_TRUE(why.empty()) << why;
  SequenceData r;
  r = readSequence((dir / s.name).string()).value();
  EXPECT_EQ(r.grid, s.grid);
  EXPECT_EQ(r.future, s.future);
  EXPECT_EQ(r.command, s.command);
  ASSERT_EQ(r.frames.size(), s.frames.size());
  for (size_t i = 0; i < s.frames.size(); ++i) {
    ASSERT_EQ(r.frames[i].semantics.size(), s.frames[i].semantics.size());
    ASSERT_EQ(r.frames[i].movable.size(), s.frames[i].movable.size());
    for (size_t k = 0; k < s.frames[i].movable.size(); ++k) {
      EXPECT_EQ(r.frames[i].movable[k].index, s.frames[i].movable[k].index);
      EXPECT_EQ(r.frames[i].movable[k].instance, s.frames[i].movable[k].instance);
      EXPECT_EQ(r.frames[i].movable[k].flow, s.frames[i].movable[k].flow);  // float32 is exact
    }
    EXPECT_TRUE(r.frames[i].T_world_ego.isApprox(s.frames[i].T_world_ego, 1e-12));
  }
  ASSERT_EQ(r.observed.size(), s.observed.size());
  for (size_t i = 0; i < s.observed.size(); ++i) {
    ASSERT_EQ(r.observed[i].voxels.size(), s.observed[i].voxels.size());
    for (size_t k = 0; k < s.observed[i].voxels.size(); ++k)
      EXPECT_EQ(r.observed[i].voxels[k].flow, s.observed[i].voxels[k].flow);
  }
  ASSERT_EQ(r.ego_trajectory.size(), s.ego_trajectory.size());
  for (size_t j = 0; j < s.ego_trajectory.size(); ++j)
    EXPECT_LT((r.ego_trajectory[j] - s.ego_trajectory[j]).norm(), 1e-12);
  // A missing file is an error that names it.
  fs::remove(dir / s.name / "frame_03.npz");
  why = readSequence((dir / s.name).string()).status().message;
  EXPECT_FALSE(why.empty());
  EXPECT_NE(why.find("frame_03.npz"), std::string::npos) << why;
  fs::remove_all(dir);
}

TEST(SequenceIo, NumpyLoadsOurFilesAndWeLoadNumpys) {
  SequenceParams p;
  p.future = 6;
  const SequenceData s = generateSequence(p, 2, 0);
  const fs::path dir = tempDir("numpy");
  std::string why;
  why = writeSequence(s, (dir / s.name).string()).message;
  ASSERT_TRUE(why.empty()) << why;
  const fs::path written = dir / "from_numpy.npz";
  int rc = 0;
  const std::string out = runOutput(std::string(OCC4D_PYTHON) + " " + OCC4D_CHECK_NPZ_PY + " " +
                                        (dir / s.name).string() + " " + written.string(),
                                    &rc);
  ASSERT_EQ(rc, 0) << out;
  std::map<std::string, npy::Array> z;
  z = npy::readNpz(written.string()).value();
  EXPECT_EQ(z["semantics"].descr, "<i8");
  EXPECT_EQ(z["semantics"].intAt(7), 11);
  EXPECT_DOUBLE_EQ(z["probability"].floatAt(1), 0.75);
  EXPECT_DOUBLE_EQ(z["flow"].floatAt(11), 11.0);
  fs::remove_all(dir);
}

TEST(SimCli, SameSeedGivesByteIdenticalFiles) {
  const fs::path a = tempDir("cli_a"), b = tempDir("cli_b"), c = tempDir("cli_c");
  const std::string exe = OCC4D_SIM_EXE;
  ASSERT_EQ(run(exe + " -q -f -n 3 --seed 17 -j 2 -o " + a.string()), 0);
  ASSERT_EQ(run(exe + " -q -f -n 3 --seed 17 -j 1 -o " + b.string()), 0);
  ASSERT_EQ(run(exe + " -q -f -n 3 --seed 18 -j 1 -o " + c.string()), 0);
  size_t files = 0;
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), a);
    ASSERT_TRUE(fs::exists(b / rel)) << rel;
    EXPECT_EQ(slurp(e.path()), slurp(b / rel)) << rel;
    ++files;
  }
  EXPECT_EQ(files, 1u + 3u * (1u + 7u + 3u));  // dataset.json + per sequence manifest, 7 frames, 3 observed
  EXPECT_NE(slurp(a / "seq_00000" / "frame_02.npz"), slurp(c / "seq_00000" / "frame_02.npz"));
  for (const auto& d : {a, b, c}) fs::remove_all(d);
}

TEST(SimCli, BadInputGetsAClearError) {
  const std::string exe = OCC4D_SIM_EXE;
  int rc = 0;
  std::string out = runOutput(exe + " -n 1", &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("--out"), std::string::npos) << out;
  out = runOutput(exe + " -n 1 --grid medium -o /tmp/never", &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("grid"), std::string::npos) << out;
  out = runOutput(exe + " -n 0 -o /tmp/never", &rc);
  EXPECT_NE(rc, 0);
  const fs::path d = tempDir("cli_twice");
  ASSERT_EQ(run(exe + " -q -n 1 -o " + d.string()), 0);
  out = runOutput(exe + " -q -n 1 -o " + d.string(), &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(out.find("--force"), std::string::npos) << out;
  fs::remove_all(d);
}

TEST(EvalCli, JsonOracleIsPerfectAndBadInputIsRejected) {
  const fs::path gt = tempDir("eval_gt");
  ASSERT_EQ(run(std::string(OCC4D_SIM_EXE) + " -q -f -n 2 --future 6 --seed 3 -o " + gt.string()), 0);
  int rc = 0;
  const fs::path conf = gt / "confusion";
  const std::string out =
      runOutput(std::string(OCC4D_EVAL_EXE) + " -q --json -b oracle -b static --confusion-out " +
                    conf.string() + " -g " + gt.string() + " 2>/dev/null",
                &rc);
  ASSERT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(out);
  ASSERT_EQ(j["methods"].size(), 2u);
  const auto& oracle = j["methods"][0];
  EXPECT_EQ(oracle["method"], "oracle");
  EXPECT_DOUBLE_EQ(oracle["inflated_gmo"]["miou_f"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(oracle["planning"]["l2_noavg"]["3s"].get<double>(), 0.0);
  EXPECT_TRUE(oracle["inflated_gmo"]["vpq_f"].is_number());
  EXPECT_TRUE(fs::exists(conf / "oracle_confusion.json"));
  const auto cj = nlohmann::json::parse(slurp(conf / "static_confusion.json"));
  EXPECT_EQ(cj["fine_semantic"]["steps"].size(), 7u);
  EXPECT_EQ(cj["fine_semantic"]["steps"][0]["matrix"].size(), 17u);
  // A prediction directory read from disk (here the ground truth itself, under a name).
  const std::string self = runOutput(std::string(OCC4D_EVAL_EXE) + " -q --json -p " + gt.string() +
                                         " --name self -g " + gt.string() + " 2>/dev/null",
                                     &rc);
  ASSERT_EQ(rc, 0) << self;
  const auto js = nlohmann::json::parse(self);
  ASSERT_EQ(js["methods"].size(), 1u);
  EXPECT_EQ(js["methods"][0]["method"], "self");
  EXPECT_DOUBLE_EQ(js["methods"][0]["fine_gmo_gso"]["miou_f_weighted"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(js["methods"][0]["inflated_gmo"]["vpq_f"].get<double>(),
                   oracle["inflated_gmo"]["vpq_f"].get<double>());
  // Errors: a missing ground-truth set, a prediction set that does not match.
  std::string err = runOutput(std::string(OCC4D_EVAL_EXE) + " -q -g /nonexistent", &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(err.find("not a directory"), std::string::npos) << err;
  const fs::path other = tempDir("eval_pred");
  ASSERT_EQ(run(std::string(OCC4D_SIM_EXE) + " -q -f -n 2 --future 4 -o " + other.string()), 0);
  err = runOutput(std::string(OCC4D_EVAL_EXE) + " -q -g " + gt.string() + " -p " + other.string(), &rc);
  EXPECT_NE(rc, 0);
  EXPECT_NE(err.find("prediction has no frame t = 5"), std::string::npos) << err;
  fs::remove_all(gt);
  fs::remove_all(other);
}
