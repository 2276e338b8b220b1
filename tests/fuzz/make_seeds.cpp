// Writes the in-process fuzzers' seed corpora (seed_corpus.hpp; nothing binary is committed):
//   <dir>/frames/   good and bent ForecastFrames and ObservationFrames (first byte: 0 forecast,
//                   1 observation; then CDR), as fuzz_frames reads them;
//   <dir>/requests/ the request seeds of every endpoint fuzz_requests drives (first byte:
//                   endpoint index; then CDR). Export and render are not among them.

#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "endpoints.hpp"
#include "seed_corpus.hpp"
#include "server.hpp"

using namespace occ4d;
namespace fs = std::filesystem;

namespace {

void write(const fs::path& path, uint8_t selector, const std::vector<uint8_t>& cdr) {
  std::ofstream out(path, std::ios::binary);
  out.put(char(selector));
  out.write(reinterpret_cast<const char*>(cdr.data()), std::streamsize(cdr.size()));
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
  for (const fuzz::Seed& s : fuzz::frameSeeds())
    write(dir / "frames" / s.name, s.desc == &occ4d_msgs_ObservationFrame_desc ? 1 : 0, s.cdr);

  // fuzz_requests' first byte is the index of the endpoint in the order the server registers them.
  spdlog::set_level(spdlog::level::off);
  server::ServerConfig config;
  server::Occ4dServer srv(config);
  server::registerQueryEndpoints(srv);
  server::registerPlanEndpoints(srv, nullptr);
  for (const fuzz::Seed& s : fuzz::requestSeeds())
    for (size_t i = 0; i < srv.endpointCount(); ++i)
      if (srv.endpointSpec(i).request_desc == s.desc) write(dir / "requests" / s.name, uint8_t(i), s.cdr);
  std::printf("seeds written to %s\n", dir.c_str());
  return 0;
}
