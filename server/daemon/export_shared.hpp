#pragma once
// What the export and render endpoints and auto-export share: a request's layer selection
// resolved against the map, the export directory, and the bound on streamed bytes.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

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
/// `current_and_future`, the layers at or after the newest stamp's layer. Returns false with an
/// error the client can act on.
[[nodiscard]] bool resolveLayers(TimeLayeredMap& map, const ServerConfig& config, const LayerSelection& sel,
                                 bool current_and_future, std::vector<LayerSummary>* out, std::string* error);

/// export_dir made absolute and canonical (created if missing), for relative reply paths.
[[nodiscard]] std::optional<std::filesystem::path> exportRoot(const std::string& export_dir,
                                                              std::string* error);

}  // namespace occ4d::server
