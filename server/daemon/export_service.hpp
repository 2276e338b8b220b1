#pragma once
// export and render as plain calls: a decoded request (requests.hpp) in, an answer out, no DDS.
// endpoints_export.cpp and endpoints_render.cpp only convert DDS samples into these calls and
// their answers into replies; tests/server_daemon/test_export_service.cpp calls them on a map.
// An empty map is kNotReady, a request that cannot be answered as asked kBadRequest (why says
// what to change), a failure to write or encode kServerError.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "occ4d/export/export.hpp"
#include "occ4d/server/config.hpp"
#include "occ4d/server/time_layered_map.hpp"
#include "requests.hpp"
#include "service_status.hpp"

namespace occ4d::server {

struct ExportOutcome : ServiceStatus {
  std::vector<std::string> written;  ///< files written, relative to export_dir (not streamed)
  struct Streamed {
    int64_t key = 0;
    double t = 0.0;
    std::string format;
    std::string bytes;  ///< the file's bytes (PCD, PLY, .bt or .ot, as written to a file)
  };
  /// stream mode: each layer in each format. Keys (and file names) are the layers' own, or with
  /// relative keys their offsets from the present.
  std::vector<Streamed> streamed;
};

struct RenderOutcome : ServiceStatus {
  std::vector<unsigned char> data;  ///< the encoded image
  std::string mime;                 ///< image/png or image/gif
};

class ExportService {
 public:
  ExportService(TimeLayeredMap& map, const ServerConfig& config);

  /// Layers written under config.export_dir as PCD / PLY / .bt / .ot, or those files' bytes
  /// (q.stream). The octrees hold the observed free voxels too (TimeLayeredMap::observedLayer).
  [[nodiscard]] ExportOutcome exportLayers(const ExportQuery& q) const;
  /// A BEV PNG of one layer, a strip PNG or a GIF of several, in the newest ego frame.
  [[nodiscard]] RenderOutcome render(const RenderQuery& q) const;

 private:
  /// One layer as export writes it, named by `reported_key`; with its free voxels for octrees.
  exporter::KeyedLayer keyedLayer(const LayerSummary& l, int64_t reported_key, bool ego_frame,
                                  bool with_free) const;
  void streamLayers(const ExportQuery& q, const std::vector<LayerSummary>& layers,
                    const std::vector<int64_t>& reported, const std::vector<exporter::ExportFormat>& formats,
                    ExportOutcome& a) const;
  void writeLayers(const ExportQuery& q, const std::vector<LayerSummary>& layers,
                   const std::vector<int64_t>& reported, const std::vector<exporter::ExportFormat>& formats,
                   const std::filesystem::path& root, ExportOutcome& a) const;

  TimeLayeredMap& map_;
  const ServerConfig& config_;
};

}  // namespace occ4d::server
