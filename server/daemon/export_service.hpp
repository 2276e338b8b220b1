#pragma once
// export and render as plain calls: a decoded request (requests.hpp) in, an answer out, no DDS.
// endpoints_export.cpp and endpoints_render.cpp only convert DDS samples into these calls and
// their answers into replies; tests/server_daemon/test_export_service.cpp calls them on a map.
// An empty map is kNotReady, a request that cannot be answered as asked kBadRequest (why says
// what to change), a failure to write or encode kServerError.

#include <cstdint>
#include <string>
#include <vector>

#include "occ4d/server/config.hpp"
#include "occ4d/server/time_layered_map.hpp"
#include "requests.hpp"
#include "service_status.hpp"

namespace occ4d::server {

struct ExportAnswer : ServiceStatus {
  std::vector<std::string> written;  ///< files written, relative to export_dir (not streamed)
  struct Streamed {
    int64_t key = 0;
    double t = 0.0;
    std::string format;
    std::string bytes;  ///< the PCD file's bytes
  };
  std::vector<Streamed> streamed;  ///< stream mode: each layer in each format
};

struct RenderAnswer : ServiceStatus {
  std::vector<unsigned char> data;  ///< the encoded image
  std::string mime;                 ///< image/png or image/gif
};

class ExportService {
 public:
  ExportService(TimeLayeredMap& map, const ServerConfig& config);

  /// Layers written under config.export_dir as PCD / PLY / .bt / .ot, or PCD bytes (q.stream).
  [[nodiscard]] ExportAnswer exportLayers(const ExportQuery& q) const;
  /// A BEV PNG of one layer, a strip PNG or a GIF of several, in the newest ego frame.
  [[nodiscard]] RenderAnswer render(const RenderQuery& q) const;

 private:
  TimeLayeredMap& map_;
  const ServerConfig& config_;
};

}  // namespace occ4d::server
