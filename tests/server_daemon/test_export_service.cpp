// ExportService without DDS: what export and render answer on a map, and why they refuse.

#include <gtest/gtest.h>

#include <filesystem>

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
  const ExportAnswer e = service.exportLayers(ExportQuery{});
  EXPECT_EQ(e.status, ReplyStatus::kNotReady) << e.error;
  EXPECT_NE(e.error.find("no layers yet"), std::string::npos) << e.error;
  const RenderAnswer r = service.render(RenderQuery{});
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
  const ExportAnswer s = service.exportLayers(stream);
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
  const ExportAnswer w = service.exportLayers(files);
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
  ExportAnswer a = service.exportLayers(q);
  EXPECT_EQ(a.status, ReplyStatus::kBadRequest);
  EXPECT_NE(a.error.find("unknown export format 'las'"), std::string::npos) << a.error;

  q.formats = {"ply"};
  q.stream = true;
  a = service.exportLayers(q);
  EXPECT_EQ(a.status, ReplyStatus::kBadRequest);
  EXPECT_NE(a.error.find("stream mode sends PCD only"), std::string::npos) << a.error;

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
  const RenderAnswer png = service.render(q);
  ASSERT_TRUE(png.ok()) << png.error;
  EXPECT_EQ(png.mime, "image/png");
  ASSERT_GT(png.data.size(), 8u);
  EXPECT_EQ(png.data[1], 'P');
  EXPECT_EQ(png.data[2], 'N');

  q.layer_keys = {1, 2};
  RenderAnswer r = service.render(q);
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

}  // namespace
}  // namespace occ4d::server
