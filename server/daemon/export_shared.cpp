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

bool resolveLayers(TimeLayeredMap& map, const ServerConfig& config, const LayerSelection& sel,
                   bool current_and_future, std::vector<LayerSummary>* out, std::string* error) {
  const auto layers = map.layers();
  if (layers.empty()) {
    *error = "the map has no layers yet (no forecast frame fused); publish frames first";
    return false;
  }
  if (sel.keys.size() > kMaxRequestKeys) {
    *error = "at most " + std::to_string(kMaxRequestKeys) + " layer keys per request";
    return false;
  }
  const int64_t newest = layerKey(map.newestStamp(), config.map.layer_dt);
  std::map<int64_t, LayerSummary> by_key;
  for (const auto& l : layers) by_key[l.key] = l;
  out->clear();
  if (sel.keys.empty()) {
    for (const auto& l : layers)
      if (!current_and_future || l.key >= newest) out->push_back(l);
    if (out->empty()) {
      *error = "no current or future layers (newest layer key " + std::to_string(newest) + "; layers " +
               keyList(layers) + ")";
      return false;
    }
    return true;
  }
  std::set<int64_t> seen;
  for (int64_t k : sel.keys) {
    const int64_t key = sel.relative ? newest + k : k;
    auto it = by_key.find(key);
    if (it == by_key.end()) {
      *error =
          "layer key " + std::to_string(key) +
          (sel.relative ? " (newest " + std::to_string(newest) + " + " + std::to_string(k) + ")" : "") +
          " is not in the map; its layers are " + keyList(layers) +
          (sel.relative ? " (relative keys count steps after the newest layer " + std::to_string(newest) + ")"
                        : "") +
          "; 'occ4d status' lists them";
      return false;
    }
    if (seen.insert(key).second) out->push_back(it->second);
  }
  return true;
}

std::optional<fs::path> exportRoot(const std::string& export_dir, std::string* error) {
  std::error_code ec;
  fs::create_directories(export_dir, ec);
  if (ec) {
    *error = "cannot create export directory '" + export_dir + "': " + ec.message();
    return std::nullopt;
  }
  const fs::path root = fs::weakly_canonical(fs::absolute(export_dir), ec);
  if (ec) {
    *error = "cannot resolve export directory '" + export_dir + "': " + ec.message();
    return std::nullopt;
  }
  return root;
}

}  // namespace occ4d::server
