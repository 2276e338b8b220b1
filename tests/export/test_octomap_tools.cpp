// octomap-tools and octovis on our octrees (issue 14, defect 6). compare_octrees 1.9.7 reads both
// files with AbstractOcTree::read (the text .ot header only) and casts the result to OcTree
// without a check: a .bt (binary header) or our ColorOcTree .ot gives it a null tree and it
// segfaults. What works, and what docs/EXPORT.md tells users: convert_octree turns our .bt into an
// OcTree .ot, which compare_octrees reads; convert_octree and octovis read our ColorOcTree .ot
// whole. These tests run those paths on exported layers, and check the crash EXPORT.md describes
// so the page is corrected when Debian's octomap-tools is fixed.

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <tuple>

#include "../integration/process.hpp"
#include "occ4d/export/export.hpp"
#include "synthetic_layer.hpp"

#if !defined(OCC4D_COMPARE_OCTREES) || !defined(OCC4D_OCTOVIS)
#error "CMake passes the paths of compare_octrees and octovis"
#endif

namespace occ4d::exporter {
namespace {
namespace fs = std::filesystem;

std::string tool(const std::string& path, const char* name) {
  if (path.empty() || path.find("NOTFOUND") != std::string::npos || !fs::exists(path))
    ADD_FAILURE() << name << " not found; install octomap-tools with tools/setup-debian.sh";
  return path;
}

// Runs a command; returns its exit code and fills `out` with stdout + stderr.
int run(const std::string& cmd, std::string* out) {
  std::unique_ptr<FILE, int (*)(FILE*)> p(popen((cmd + " 2>&1").c_str(), "r"), pclose);
  std::array<char, 4096> buf{};
  out->clear();
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p.get())) > 0) out->append(buf.data(), n);
  const int rc = pclose(p.release());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(OctomapTools, CompareOctreesOnConvertedBt) {
  const std::string compare = tool(OCC4D_COMPARE_OCTREES, "compare_octrees");
  const std::string convert =
      tool((fs::path(compare).parent_path() / "convert_octree").string(), "convert_octree");
  ASSERT_FALSE(HasFailure());
  const fs::path d = fs::temp_directory_path() / ("occ4d_test_octotools_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  std::string err, out;
  LayerCloud a = testing::syntheticLayer(1.0, 1);
  LayerCloud b = a;
  for (size_t i = 0; i < b.points.size(); i += 7) b.points[i].probability = 0.2f;  // some cells turn free
  err = writeBt(a, (d / "a.bt").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  err = writeBt(b, (d / "b.bt").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  for (const char* n : {"a", "b"}) {
    const std::string bt = (d / (std::string(n) + ".bt")).string(),
                      ot = (d / (std::string(n) + "_octree.ot")).string();
    ASSERT_EQ(run("'" + convert + "' '" + bt + "' '" + ot + "'", &out), 0) << out;
  }
  ASSERT_EQ(
      run("'" + compare + "' '" + (d / "a_octree.ot").string() + "' '" + (d / "a_octree.ot").string() + "'",
          &out),
      0)
      << out;
  EXPECT_NE(out.find("KLD: 0\n"), std::string::npos) << out;
  EXPECT_NE(out.find("Expanded num. leafs: " + std::to_string(a.points.size())), std::string::npos) << out;
  ASSERT_EQ(
      run("'" + compare + "' '" + (d / "a_octree.ot").string() + "' '" + (d / "b_octree.ot").string() + "'",
          &out),
      0)
      << out;
  EXPECT_NE(out.find("KLD: "), std::string::npos) << out;
  EXPECT_EQ(out.find("KLD: 0\n"), std::string::npos) << "different trees must differ:\n" << out;
  fs::remove_all(d);
}

fs::path freshDir(const char* name) {
  const fs::path d = fs::temp_directory_path() / (std::string(name) + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

using VoxelKey = std::tuple<long, long, long>;
std::map<VoxelKey, LayerPoint> byVoxel(const LayerCloud& c) {
  std::map<VoxelKey, LayerPoint> m;
  for (const LayerPoint& p : c.points)
    m[{std::lround(std::floor(p.x / c.resolution)), std::lround(std::floor(p.y / c.resolution)),
       std::lround(std::floor(p.z / c.resolution))}] = p;
  return m;
}

// The node count our writer put in a .ot header ("size N"): what a whole read must report.
long headerSize(const fs::path& ot) {
  std::ifstream in(ot, std::ios::binary);
  std::string line;
  while (std::getline(in, line) && line != "data")
    if (line.rfind("size ", 0) == 0) return std::stol(line.substr(5));
  return -1;
}

// convert_octree reads our ColorOcTree .ot through octomap's tree factory and writes it again:
// every voxel must come back with its probability and class colour.
TEST(OctomapTools, ConvertOctreeReadsOurOtWhole) {
  const std::string compare = tool(OCC4D_COMPARE_OCTREES, "compare_octrees");
  const std::string convert =
      tool((fs::path(compare).parent_path() / "convert_octree").string(), "convert_octree");
  ASSERT_FALSE(HasFailure());
  const fs::path d = freshDir("occ4d_test_octotools_ot");
  const LayerCloud layer = testing::syntheticLayer(1.0, 2);
  std::string err, out;
  err = writeOt(layer, (d / "layer.ot").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  ASSERT_EQ(
      run("'" + convert + "' '" + (d / "layer.ot").string() + "' '" + (d / "converted.ot").string() + "'",
          &out),
      0)
      << out;
  EXPECT_NE(out.find("Reading octree type ColorOcTree"), std::string::npos) << out;
  const auto back = readOt((d / "converted.ot").string());
  ASSERT_TRUE(back.ok()) << back.status().message;
  const auto in = byVoxel(layer), got = byVoxel(*back);
  ASSERT_EQ(got.size(), in.size());
  size_t mismatched = 0;
  for (const auto& [key, p] : in) {
    const auto it = got.find(key);
    if (it == got.end() || it->second.label != p.label ||
        std::abs(it->second.probability -
                 std::clamp(p.probability, float(kMinProbability), float(kMaxProbability))) > 1e-4)
      ++mismatched;
  }
  EXPECT_EQ(mismatched, 0u) << "of " << in.size() << " voxels";
  fs::remove_all(d);
}

// docs/EXPORT.md says compare_octrees crashes on our .bt and .ot: keep that sentence true.
TEST(OctomapTools, CompareOctreesCannotReadOurFilesDirectly) {
  const std::string compare = tool(OCC4D_COMPARE_OCTREES, "compare_octrees");
  ASSERT_FALSE(HasFailure());
  const fs::path d = freshDir("occ4d_test_octotools_direct");
  const LayerCloud layer = testing::syntheticLayer(1.0, 3);
  std::string err, out;
  err = writeBt(layer, (d / "layer.bt").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  err = writeOt(layer, (d / "layer.ot").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  for (const char* name : {"layer.bt", "layer.ot"}) {
    const std::string f = (d / name).string();
    const int rc = run("'" + compare + "' '" + f + "' '" + f + "'", &out);
    EXPECT_TRUE(rc != 0 && out.find("KLD: ") == std::string::npos)
        << "compare_octrees now reads our " << name << " directly (exit " << rc
        << "): update docs/EXPORT.md, which tells users to convert first\n"
        << out;
  }
  fs::remove_all(d);
}

// octovis, started headless (Qt offscreen), loads our .ot whole: octomap's reader in it reports
// the node count of the file's header. Its drawing is not checked: offscreen Qt has no OpenGL
// context here, so octovis is killed once the tree is read.
TEST(Octovis, LoadsOurOtWhole) {
  const std::string octovis = tool(OCC4D_OCTOVIS, "octovis");
  ASSERT_FALSE(HasFailure());
  const fs::path d = freshDir("occ4d_test_octovis");
  const LayerCloud layer = testing::syntheticLayer(1.0, 4);
  std::string err;
  err = writeOt(layer, (d / "layer.ot").string()).message;
  ASSERT_TRUE(err.empty()) << err;
  const long nodes = headerSize(d / "layer.ot");
  ASSERT_GT(nodes, long(layer.points.size()));  // leaves plus inner nodes
  // The child inherits the environment: no display, settings and runtime files in the test dir.
  ::setenv("QT_QPA_PLATFORM", "offscreen", 1);
  ::setenv("HOME", d.c_str(), 1);
  ::setenv("XDG_RUNTIME_DIR", d.c_str(), 1);
  testing::ChildProcess viewer({octovis, (d / "layer.ot").string()});
  EXPECT_TRUE(viewer.waitForOutput("Done (" + std::to_string(nodes) + " nodes)", std::chrono::seconds(120)))
      << "octovis did not read all " << nodes << " nodes:\n"
      << viewer.output();
  EXPECT_EQ(viewer.output().find("ERROR"), std::string::npos) << viewer.output();
  viewer.signal(SIGKILL);
  viewer.wait(std::chrono::seconds(30));
  fs::remove_all(d);
}

}  // namespace
}  // namespace occ4d::exporter
