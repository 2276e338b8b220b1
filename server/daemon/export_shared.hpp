#pragma once
// What the export and render endpoints and auto-export share: a request's layer selection
// resolved against the map, the export directory, and the bound on streamed bytes.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"
#include "occ4d/server/config.hpp"
#include "occ4d/server/time_layered_map.hpp"

namespace occ4d::server {

/// Total bytes one streamed export or render reply may carry (config requests.max_stream_mb).
size_t maxStreamBytes(const ServerConfig& c);

struct LayerSelection {
  std::vector<int64_t> keys;
  bool relative = false;
};

/// Resolves a request's layer keys against the map. Empty = `all` (every layer) or, with
/// `current_and_future`, the layers at or after the newest stamp's layer. Else why not, in words
/// the client can act on.
StatusOr<std::vector<LayerSummary>> resolveLayers(TimeLayeredMap& map, const ServerConfig& config,
                                                  const LayerSelection& sel, bool current_and_future);

/// export_dir made absolute and canonical (created if missing), for relative reply paths.
StatusOr<std::filesystem::path> exportRoot(const std::string& export_dir);

}  // namespace occ4d::server
