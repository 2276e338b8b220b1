// octomap-tools on our octrees (issue 14, defect 6). compare_octrees 1.9.7 reads both files with
// AbstractOcTree::read (the text .ot header only) and casts the result to OcTree without a
// check: a .bt (binary header) or our ColorOcTree .ot gives it a null tree and it segfaults.
// What works, and what docs/EXPORT.md tells users: convert_octree turns our .bt into an OcTree
// .ot, which compare_octrees reads. This test runs that path on exported layers.

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "occ4d/export/export.hpp"
#include "synthetic_layer.hpp"

#ifndef OCC4D_COMPARE_OCTREES
#error "CMake passes the path of compare_octrees"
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
  ASSERT_TRUE(writeBt(a, (d / "a.bt").string(), &err)) << err;
  ASSERT_TRUE(writeBt(b, (d / "b.bt").string(), &err)) << err;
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

}  // namespace
}  // namespace occ4d::exporter
