// ExportService without DDS: what export and render answer on a map, and why they refuse.

#include <gtest/gtest.h>
#include <octomap/ColorOcTree.h>
#include <octomap/OcTree.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>

#include "export_service.hpp"
#include "service_fixture.hpp"

namespace occ4d::server {
namespace {

namespace fs = std::filesystem;

struct Fixture : ServiceFixture {
  Fixture() : ServiceFixture(withOwnExportDir("occ4d_export_service_")) {}
};

TEST(ExportService, AnEmptyMapIsNotReady) {
  Fixture f;
  const ExportService service(f.map, f.config);
  const ExportOutcome e = service.exportLayers(ExportQuery{});
  EXPECT_EQ(e.status, ReplyStatus::kNotReady) << e.error;
  EXPECT_NE(e.error.find("no layers yet"), std::string::npos) << e.error;
  const RenderOutcome r = service.render(RenderQuery{});
  EXPECT_EQ(r.status, ReplyStatus::kNotReady) << r.error;
  EXPECT_TRUE(r.data.empty());
}

TEST(ExportService, StreamsPcdAndWritesFilesUnderTheExportDir) {
  Fixture f;
  f.fuseDemo();
  const ExportService service(f.map, f.config);
  ExportQuery stream;
  stream.stream = true;
  stream.layer_keys = {0, 1};
  const ExportOutcome s = service.exportLayers(stream);
  ASSERT_TRUE(s.ok()) << s.error;
  ASSERT_EQ(s.streamed.size(), 2u);
  EXPECT_EQ(s.streamed[0].key, 0);
  EXPECT_EQ(s.streamed[1].format, "pcd_binary");
  EXPECT_EQ(s.streamed[0].bytes.rfind("# .PCD", 0), 0u) << "a PCD file's header";
  EXPECT_TRUE(s.written.empty());

  ExportQuery files;
  files.layer_keys = {1};
  files.formats = {"ply", "bt"};
  files.name_prefix = "run1/";
  const ExportOutcome w = service.exportLayers(files);
  ASSERT_TRUE(w.ok()) << w.error;
  ASSERT_EQ(w.written.size(), 2u);
  for (const auto& rel : w.written) {
    EXPECT_EQ(rel.rfind("run1/", 0), 0u) << rel << " is relative to export_dir";
    EXPECT_TRUE(fs::exists(fs::path(f.config.export_dir) / rel)) << rel;
  }
}

TEST(ExportService, RefusesWhatItCannotDoAndSaysWhat) {
  Fixture f;
  f.fuseDemo();
  const ExportService service(f.map, f.config);
  ExportQuery q;
  q.formats = {"las"};
  ExportOutcome a = service.exportLayers(q);
  EXPECT_EQ(a.status, ReplyStatus::kBadRequest);
  EXPECT_NE(a.error.find("unknown export format 'las'"), std::string::npos) << a.error;

  q = {};
  q.layer_keys = {99};
  a = service.exportLayers(q);
  EXPECT_EQ(a.status, ReplyStatus::kBadRequest);
  EXPECT_NE(a.error.find("layer key 99 is not in the map"), std::string::npos) << a.error;

  q = {};
  q.name_prefix = "../outside/";
  a = service.exportLayers(q);
  EXPECT_EQ(a.status, ReplyStatus::kBadRequest);
  EXPECT_NE(a.error.find("name_prefix '../outside/' is refused"), std::string::npos) << a.error;
}

TEST(ExportService, RendersPngAndGifAndRefusesBadModes) {
  Fixture f;
  f.fuseDemo();
  const ExportService service(f.map, f.config);
  RenderQuery q;
  q.layer_keys = {1};
  const RenderOutcome png = service.render(q);
  ASSERT_TRUE(png.ok()) << png.error;
  EXPECT_EQ(png.mime, "image/png");
  ASSERT_GT(png.data.size(), 8u);
  EXPECT_EQ(png.data[1], 'P');
  EXPECT_EQ(png.data[2], 'N');

  q.layer_keys = {1, 2};
  RenderOutcome r = service.render(q);
  EXPECT_EQ(r.status, ReplyStatus::kBadRequest);
  EXPECT_NE(r.error.find("bev renders one layer"), std::string::npos) << r.error;

  q.mode = "gif";
  r = service.render(q);
  ASSERT_TRUE(r.ok()) << r.error;
  EXPECT_EQ(r.mime, "image/gif");

  q.mode = "video";
  r = service.render(q);
  EXPECT_EQ(r.status, ReplyStatus::kBadRequest);
  EXPECT_NE(r.error.find("unknown render mode 'video'"), std::string::npos) << r.error;
}

std::string fileBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// Voxels of each state over a box of map voxels: the map's answers or a file's.
struct ThreeWay {
  size_t occupied = 0, free = 0, unknown = 0;
  bool operator==(const ThreeWay& o) const {
    return occupied == o.occupied && free == o.free && unknown == o.unknown;
  }
};
std::ostream& operator<<(std::ostream& os, const ThreeWay& n) {
  return os << n.occupied << " occupied, " << n.free << " free, " << n.unknown << " unknown";
}

/// Each map voxel's centre in the box (world frame, on the map's 0.2 m cells).
std::vector<Eigen::Vector3d> voxelCentres(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double res) {
  std::vector<Eigen::Vector3d> out;
  for (double x = (std::floor(lo.x() / res) + 0.5) * res; x < hi.x(); x += res)
    for (double y = (std::floor(lo.y() / res) + 0.5) * res; y < hi.y(); y += res)
      for (double z = (std::floor(lo.z() / res) + 0.5) * res; z < hi.z(); z += res) out.push_back({x, y, z});
  return out;
}

// What the octree in the file says at each point (no node = unknown), voxel by voxel against the
// map's answers; returns the file's counts and the voxels whose state differs.
template <class Tree>
ThreeWay statesInFile(const Tree& tree, const std::vector<Eigen::Vector3d>& points,
                      const std::vector<PointAnswer>& answers, size_t* differ) {
  ThreeWay n;
  *differ = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const auto* node = tree.search(points[i].x(), points[i].y(), points[i].z());
    const VoxelState s = !node                       ? VoxelState::kUnknown
                         : tree.isNodeOccupied(node) ? VoxelState::kOccupied
                                                     : VoxelState::kFree;
    (s == VoxelState::kOccupied ? n.occupied : s == VoxelState::kFree ? n.free : n.unknown)++;
    if (s != answers[i].state) ++*differ;
  }
  return n;
}

// Issue 28 item 4: .bt and .ot hold what the map answers, free space included. A box around an
// occupied voxel of layer 1 reaching above the grid (z > 3 m: unknown) is read from both files by
// liboctomap and compared voxel by voxel with the map's occupancy query at the layer's time.
TEST(ExportService, OctreesHoldTheOccupiedFreeAndUnknownVoxelsTheMapAnswers) {
  Fixture f;
  f.fuseDemo();
  const ExportService service(f.map, f.config);
  ExportQuery q;
  q.layer_keys = {1};
  q.formats = {"bt", "ot"};
  const ExportOutcome a = service.exportLayers(q);
  ASSERT_TRUE(a.ok()) << a.error;
  ASSERT_EQ(a.written.size(), 2u);
  const LayerCloud occupied = f.map.layerCloud(1, false, 0.0f);
  ASSERT_FALSE(occupied.points.empty());
  const Eigen::Vector3d c(occupied.points[0].x, occupied.points[0].y, occupied.points[0].z);
  const std::vector<Eigen::Vector3d> points =
      voxelCentres(c - Eigen::Vector3d(3, 3, 8), c + Eigen::Vector3d(3, 3, 8), f.config.map.resolution);
  const std::vector<PointAnswer> answers = f.map.query(points, 0.5);
  ThreeWay server;
  for (const PointAnswer& p : answers)
    (p.state == VoxelState::kOccupied ? server.occupied
     : p.state == VoxelState::kFree   ? server.free
                                      : server.unknown)++;
  EXPECT_GT(server.occupied, 0u);
  EXPECT_GT(server.free, 0u);
  EXPECT_GT(server.unknown, 0u);

  octomap::OcTree bt(0.1);
  ASSERT_TRUE(bt.readBinary((fs::path(f.config.export_dir) / a.written[0]).string())) << a.written[0];
  size_t differ = 0;
  const ThreeWay in_bt = statesInFile(bt, points, answers, &differ);
  EXPECT_EQ(in_bt, server) << "the .bt against the server's answers";
  EXPECT_EQ(differ, 0u) << "voxels of the .bt whose state differs from the server's answer";

  std::unique_ptr<octomap::AbstractOcTree> read(
      octomap::AbstractOcTree::read((fs::path(f.config.export_dir) / a.written[1]).string()));
  const auto* ot = dynamic_cast<const octomap::ColorOcTree*>(read.get());
  ASSERT_NE(ot, nullptr) << a.written[1];
  const ThreeWay in_ot = statesInFile(*ot, points, answers, &differ);
  EXPECT_EQ(in_ot, server) << "the .ot against the server's answers";
  EXPECT_EQ(differ, 0u) << "voxels of the .ot whose state differs from the server's answer";
  std::cout << "layer 1, " << points.size() << " voxels: server " << server << "; .bt " << in_bt << "; .ot "
            << in_ot << "\n";
}

// Issue 28 item 6: a relative export names its files by the offset from the present (the map's
// present at 4.5 s is layer 9: `--relative --layers 0` is layer_+0_t4.500s, not layer_+9_...), and
// a streamed one reports that offset as the key.
TEST(ExportService, RelativeExportsAreNamedByTheirOffsetFromThePresent) {
  Fixture f;
  static_cast<void>(f.map.fuse(f.demo.forecast(4.5, 6, 0.5, f.grid, "test", 0)));
  const ExportService service(f.map, f.config);
  ExportQuery q;
  q.relative_keys = true;
  q.layer_keys = {0, 2};
  const ExportOutcome w = service.exportLayers(q);
  ASSERT_TRUE(w.ok()) << w.error;
  EXPECT_EQ(w.written, (std::vector<std::string>{"layer_+0_t4.500s.pcd", "layer_+2_t5.500s.pcd"}));
  q.stream = true;
  const ExportOutcome s = service.exportLayers(q);
  ASSERT_TRUE(s.ok()) << s.error;
  ASSERT_EQ(s.streamed.size(), 2u);
  EXPECT_EQ(s.streamed[0].key, 0);
  EXPECT_EQ(s.streamed[1].key, 2);
  EXPECT_DOUBLE_EQ(s.streamed[1].t, 5.5);
  // All layers, relative: past ones negative.
  q = {};
  q.relative_keys = true;
  const ExportOutcome all = service.exportLayers(q);
  ASSERT_TRUE(all.ok()) << all.error;
  EXPECT_EQ(all.written.front(), "layer_+0_t4.500s.pcd");
  EXPECT_EQ(all.written.back(), "layer_+6_t7.500s.pcd");
  // Absolute keys name files by the layer's key, as before.
  q = {};
  q.layer_keys = {9};
  const ExportOutcome abs = service.exportLayers(q);
  ASSERT_TRUE(abs.ok()) << abs.error;
  EXPECT_EQ(abs.written, (std::vector<std::string>{"layer_+9_t4.500s.pcd"}));
}

// Issue 28 item 6: --stream sends every format, PLY and the octrees too, with the bytes of the
// file the same export writes on the server.
TEST(ExportService, StreamsEveryFormatWithTheBytesOfItsFile) {
  Fixture f;
  f.fuseDemo();
  const ExportService service(f.map, f.config);
  ExportQuery q;
  q.layer_keys = {2};
  q.formats = {"ply", "ply_ascii", "bt", "ot"};
  const ExportOutcome w = service.exportLayers(q);
  ASSERT_TRUE(w.ok()) << w.error;
  q.stream = true;
  const ExportOutcome s = service.exportLayers(q);
  ASSERT_TRUE(s.ok()) << s.error;
  ASSERT_EQ(s.streamed.size(), 4u);
  ASSERT_EQ(w.written.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(s.streamed[i].key, 2);
    EXPECT_FALSE(s.streamed[i].bytes.empty());
    EXPECT_EQ(s.streamed[i].bytes, fileBytes(fs::path(f.config.export_dir) / w.written[i]))
        << s.streamed[i].format << " against " << w.written[i];
  }
  EXPECT_EQ(s.streamed[0].format, "ply_binary");
  EXPECT_EQ(s.streamed[0].bytes.rfind("ply\nformat binary_little_endian", 0), 0u);
  EXPECT_EQ(s.streamed[1].bytes.rfind("ply\nformat ascii", 0), 0u);
  EXPECT_EQ(s.streamed[3].bytes.rfind("# Octomap OcTree file", 0), 0u);
}

}  // namespace
}  // namespace occ4d::server
