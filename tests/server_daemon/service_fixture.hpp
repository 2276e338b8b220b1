#pragma once
// What the endpoint service tests (test_plan_service, test_export_service, test_query_service)
// share: a server config, a map on it, and the demo scene's oracle forecast to fuse into it.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <utility>

#include "occ4d/scene/box_scene.hpp"
#include "occ4d/server/config.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::server {

struct ServiceFixture {
  ServerConfig config;
  TimeLayeredMap map{config.map};
  const GridSpec grid = GridSpec::coarse();
  const scene::BoxScene demo = scene::BoxScene::demo();

  explicit ServiceFixture(ServerConfig c = {}) : config(std::move(c)) {}
  /// Removes a test's own export directory (withOwnExportDir), nothing else.
  ~ServiceFixture() {
    if (config.export_dir.rfind(::testing::TempDir(), 0) == 0) {
      std::error_code ec;
      std::filesystem::remove_all(config.export_dir, ec);
    }
  }
  ServiceFixture(const ServiceFixture&) = delete;
  ServiceFixture& operator=(const ServiceFixture&) = delete;

  /// The demo's oracle forecast at t = 0 (now and 6 future steps, 0.5 s apart): its ego frame is
  /// the world, so ego-frame and world-frame points are the same.
  void fuseDemo() { static_cast<void>(map.fuse(demo.forecast(0.0, 6, 0.5, grid, "test", 0))); }

  /// A config whose export_dir is the running test's own, emptied: ctest runs the cases of a file
  /// in parallel processes.
  static ServerConfig withOwnExportDir(const std::string& prefix) {
    ServerConfig c;
    // Per process (gtest's TempDir() is /tmp/ for every user: another user's directory of the
    // same name cannot be removed).
    c.export_dir = ::testing::TempDir() + prefix +
                   ::testing::UnitTest::GetInstance()->current_test_info()->name() + "_" +
                   std::to_string(::getpid());
    std::filesystem::remove_all(c.export_dir);
    return c;
  }
};

}  // namespace occ4d::server
