// Writes the fuzzers' seed corpora, generated from code (nothing binary is committed):
//   <dir>/frames/   good and bent ForecastFrames and ObservationFrames (first byte: 0 forecast,
//                   1 observation; then CDR), as fuzz_frames reads them;
//   <dir>/requests/ one request of each endpoint fuzz_requests drives (first byte: endpoint index;
//                   then CDR), with a few points / trajectories where the type has them.

#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "../robustness/raw_frames.hpp"
#include "cdr.hpp"
#include "endpoints.hpp"
#include "occ4d_plan.h"
#include "occ4d_query.h"
#include "server.hpp"

using namespace occ4d;
namespace fs = std::filesystem;

namespace {

void write(const fs::path& path, uint8_t selector, const std::vector<uint8_t>& cdr) {
  std::ofstream out(path, std::ios::binary);
  out.put(char(selector));
  out.write(reinterpret_cast<const char*>(cdr.data()), std::streamsize(cdr.size()));
}

hostile::RawForecast smallForecast() {
  hostile::RawForecast f;
  f.grid = {-4, -4, -1, 0.5f, 0.5f, 0.5f, 16, 16, 4};
  for (uint32_t j = 0; j < 3; ++j)
    f.steps.push_back(
        {j, 0.1f, {{5 + j, 4, 0.9f, 0.1f, 0, 0}, {70, 1, 0.6f, 0, 0, 0}, {300 + j, 9, 0.99f, 0, 0.2f, 0}}});
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR   (writes OUT_DIR/frames and OUT_DIR/requests)\n", argv[0]);
    return 2;
  }
  const fs::path dir = argv[1];
  fs::create_directories(dir / "frames");
  fs::create_directories(dir / "requests");

  // Frames: a good one and bent ones (each a corpus case of tests/robustness in miniature).
  std::vector<std::pair<std::string, hostile::RawForecast>> forecasts;
  forecasts.emplace_back("good", smallForecast());
  auto bend = [&](const std::string& name, auto&& f) {
    auto r = smallForecast();
    f(r);
    forecasts.emplace_back(name, std::move(r));
  };
  bend("coarse_grid", [](auto& r) { r.grid = {-51.2f, -51.2f, -5, 0.512f, 0.512f, 0.5f, 200, 200, 16}; });
  bend("yawed", [](auto& r) { r.pose = {10, 5, 0, 0.9238795, 0, 0, 0.3826834}; });
  bend("pitched", [](auto& r) { r.pose = {0, 0, 0, 0.9961947, 0.0871557, 0, 0}; });
  bend("grid_2e30", [](auto& r) { r.grid.nx = r.grid.ny = 1u << 30; });
  bend("voxel_100m", [](auto& r) { r.grid.voxel_x = r.grid.voxel_y = r.grid.voxel_z = 100; });
  bend("quaternion_2", [](auto& r) { r.pose.qw = 2; });
  bend("stamp_1e30", [](auto& r) { r.stamp = 1e30; });
  bend("duplicate", [](auto& r) { r.steps[0].voxels.push_back(r.steps[0].voxels[0]); });
  bend("no_steps", [](auto& r) { r.steps.clear(); });
  for (auto& [name, r] : forecasts)
    write(dir / "frames" / ("forecast_" + name), 0, fuzz::encode(occ4d_msgs_ForecastFrame_desc, r.sample()));
  hostile::RawObservation o;
  o.grid = {-4, -4, -1, 0.5f, 0.5f, 0.5f, 16, 16, 4};
  o.voxels = {{5, 4, 0.9f, 0, 0, 0}, {6, 4, 0.9f, 0, 0, 0}};
  write(dir / "frames" / "observation_good", 1, fuzz::encode(occ4d_msgs_ObservationFrame_desc, o.sample()));
  o.grid.nx = 65535;
  o.grid.ny = 65535;
  write(dir / "frames" / "observation_grid_65535", 1,
        fuzz::encode(occ4d_msgs_ObservationFrame_desc, o.sample()));

  // Requests: one zeroed sample per endpoint with a client id, then a few typed ones.
  spdlog::set_level(spdlog::level::off);
  server::ServerConfig config;
  server::Occ4dServer srv(config);
  server::registerQueryEndpoints(srv);
  server::registerPlanEndpoints(srv, nullptr);
  char client_id[] = "fuzz-client";
  for (size_t i = 0; i < srv.endpointCount(); ++i) {
    const auto& ep = srv.endpointSpec(i);
    std::vector<uint8_t> storage(ep.request_desc->m_size, 0);
    // Every request type starts with its RequestHeader {client_id, session, seq, nonce}.
    auto* header = reinterpret_cast<occ4d_msgs_RequestHeader*>(storage.data());
    header->client_id = client_id;
    header->session = 1;
    header->seq = 1;
    write(dir / "requests" / (ep.request_topic + "_empty"), uint8_t(i),
          fuzz::encode(*ep.request_desc, storage.data()));
  }
  std::vector<occ4d_msgs_Vec3> points = {{40, 0, -1}, {52, 0, -1}, {0, 0, 0}};
  std::vector<float> packed;  // the same points as an occupancy request packs them (PackedPoints)
  for (const auto& p : points) packed.insert(packed.end(), {float(p.x), float(p.y), float(p.z)});
  for (size_t i = 0; i < srv.endpointCount(); ++i) {
    const auto& ep = srv.endpointSpec(i);
    if (ep.request_desc == &occ4d_msgs_OccupancyRequest_desc) {
      occ4d_msgs_OccupancyRequest r{};
      r.header = {client_id, /*session=*/1, /*seq=*/2, /*nonce=*/0};
      r.time = {1.5, true, false};
      r.points.xyz = {uint32_t(packed.size()), uint32_t(packed.size()), packed.data(), false};
      write(dir / "requests" / "occupancy_points", uint8_t(i), fuzz::encode(*ep.request_desc, &r));
      r.points.origin = {1024, -2048, 0};  // far from the world origin: offsets from it
      write(dir / "requests" / "occupancy_origin", uint8_t(i), fuzz::encode(*ep.request_desc, &r));
    } else if (ep.request_desc == &occ4d_msgs_FlowRequest_desc) {
      occ4d_msgs_FlowRequest r{};
      r.header = {client_id, /*session=*/1, /*seq=*/3, /*nonce=*/0};
      r.time = {0, true, false};
      r.follow_dt = 1.5;
      r.points = {uint32_t(points.size()), uint32_t(points.size()), points.data(), false};
      write(dir / "requests" / "flow_follow", uint8_t(i), fuzz::encode(*ep.request_desc, &r));
    } else if (ep.request_desc == &occ4d_msgs_BoxRequest_desc) {
      occ4d_msgs_BoxRequest r{};
      r.header = {client_id, /*session=*/1, /*seq=*/4, /*nonce=*/0};
      r.min_corner = {-5, -5, -2};
      r.max_corner = {5, 5, 2};
      r.max_voxels = 1000;
      write(dir / "requests" / "box_10m", uint8_t(i), fuzz::encode(*ep.request_desc, &r));
    }
  }
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}
