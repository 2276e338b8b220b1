#include "export_shared.hpp"

#include <map>
#include <set>

#include "occ4d/model/fusion.hpp"
#include "request_validation.hpp"

namespace occ4d::server {

namespace fs = std::filesystem;

namespace {

std::string keyList(const std::vector<LayerSummary>& layers) {
  std::string s;
  for (const auto& l : layers) s += (s.empty() ? "" : ",") + std::to_string(l.key);
  return s.empty() ? "none" : s;
}

}  // namespace

size_t maxStreamBytes(const ServerConfig& c) { return size_t(c.requests.max_stream_mb * 1024.0 * 1024.0); }

StatusOr<std::vector<LayerSummary>> resolveLayers(TimeLayeredMap& map, const ServerConfig& config,
                                                  const LayerSelection& sel, bool current_and_future) {
  const auto layers = map.layers();
  if (layers.empty())
    return Status::error("the map has no layers yet (no forecast frame fused); publish frames first");
  if (sel.keys.size() > kMaxRequestKeys)
    return Status::error("at most " + std::to_string(kMaxRequestKeys) + " layer keys per request");
  const int64_t newest = layerKey(map.newestStamp(), config.map.layer_dt);
  std::map<int64_t, LayerSummary> by_key;
  for (const auto& l : layers) by_key[l.key] = l;
  std::vector<LayerSummary> out;
  if (sel.keys.empty()) {
    for (const auto& l : layers)
      if (!current_and_future || l.key >= newest) out.push_back(l);
    if (out.empty())
      return Status::error("no current or future layers (newest layer key " + std::to_string(newest) +
                           "; layers " + keyList(layers) + ")");
    return out;
  }
  std::set<int64_t> seen;
  for (int64_t k : sel.keys) {
    const int64_t key = sel.relative ? newest + k : k;
    auto it = by_key.find(key);
    if (it == by_key.end())
      return Status::error(
          "layer key " + std::to_string(key) +
          (sel.relative ? " (newest " + std::to_string(newest) + " + " + std::to_string(k) + ")" : "") +
          " is not in the map; its layers are " + keyList(layers) +
          (sel.relative ? " (relative keys count steps after the newest layer " + std::to_string(newest) + ")"
                        : "") +
          "; 'occ4d status' lists them");
    if (seen.insert(key).second) out.push_back(it->second);
  }
  return out;
}

StatusOr<fs::path> exportRoot(const std::string& export_dir) {
  std::error_code ec;
  fs::create_directories(export_dir, ec);
  if (ec) return Status::error("cannot create export directory '" + export_dir + "': " + ec.message());
  const fs::path root = fs::weakly_canonical(fs::absolute(export_dir), ec);
  if (ec) return Status::error("cannot resolve export directory '" + export_dir + "': " + ec.message());
  return root;
}

}  // namespace occ4d::server
