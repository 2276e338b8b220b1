#include "export_service.hpp"

#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>

#include "export_shared.hpp"
#include "occ4d/export/export.hpp"
#include "occ4d/model/fusion.hpp"
#include "occ4d/render/render.hpp"
#include "requests.hpp"

namespace occ4d::server {

namespace fs = std::filesystem;

namespace {

/// Bytes under `root` (regular files, symlinks not followed).
uint64_t directoryBytes(const fs::path& root) {
  uint64_t total = 0;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(root, fs::directory_options::skip_permission_denied, ec), end;
       !ec && it != end; it.increment(ec)) {
    std::error_code fe;
    if (it->is_regular_file(fe)) total += it->file_size(fe);
  }
  return total;
}

/// Bytes one exported point may take on disk in `f` (upper estimates: ASCII PCD/PLY lines are
/// the longest; octrees store a node per voxel and its parents).
uint64_t bytesPerPoint(exporter::ExportFormat f) {
  switch (f) {
    case exporter::ExportFormat::kPcdBinary:
    case exporter::ExportFormat::kPcdBinaryCompressed:
    case exporter::ExportFormat::kPlyBinary:
      return 40;
    default:
      return 120;
  }
}

std::string formatNames() {
  return "pcd, pcd_ascii, pcd_binary, pcd_binary_compressed, ply, ply_ascii, ply_binary, bt, ot";
}

std::vector<unsigned char> readFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

bool isOctree(exporter::ExportFormat f) {
  return f == exporter::ExportFormat::kBt || f == exporter::ExportFormat::kOt;
}

/// The request's formats (none = binary PCD), or a refusal naming the known ones.
std::vector<exporter::ExportFormat> requestedFormats(const ExportQuery& q, ExportOutcome& a) {
  std::vector<exporter::ExportFormat> formats;
  for (const auto& name : q.formats.empty() ? std::vector<std::string>{"pcd"} : q.formats) {
    const auto f = exporter::exportFormatFromName(name);
    if (!f) {
      a.fail(ReplyStatus::kBadRequest, "unknown export format '" + name + "'; use one of " + formatNames());
      return {};
    }
    formats.push_back(*f);
  }
  return formats;
}

/// Refuses an export whose voxels would not fit: streamed, the reply bound; to files, the
/// export directory's disk bound (what it holds plus an upper estimate of what this adds).
void checkExportSize(const std::vector<LayerSummary>& layers,
                     const std::vector<exporter::ExportFormat>& formats, bool stream,
                     const ServerConfig& config, ExportOutcome& a) {
  uint64_t points = 0;
  for (const auto& l : layers) points += uint64_t(l.voxels);
  if (stream) {
    const size_t max_stream = maxStreamBytes(config);
    if (points * 13 > max_stream)  // 13 B: the smallest PCD point (x y z label probability, binary)
      a.fail(ReplyStatus::kBadRequest, "streamed export of " + std::to_string(points) +
                                           " voxels would exceed " + std::to_string(max_stream >> 20) +
                                           " MB (config requests.max_stream_mb); ask for fewer layers");
    return;
  }
  const double limit_mb = config.requests.export_max_disk_mb;
  if (!(limit_mb > 0)) return;
  const auto root = exportRoot(config.export_dir);
  if (!root.ok()) return;  // exportTarget reports it
  uint64_t estimate = 0;
  for (auto f : formats) estimate += points * bytesPerPoint(f);
  const uint64_t used = directoryBytes(*root);
  const uint64_t limit = uint64_t(limit_mb * 1024.0 * 1024.0);
  if (used + estimate > limit)
    a.fail(ReplyStatus::kBadRequest,
           "export refused: export_dir holds " + std::to_string(used >> 20) + " MB and this export may add " +
               std::to_string(estimate >> 20) + " MB, above the bound of " +
               std::to_string(uint64_t(limit_mb)) +
               " MB (config requests.export_max_disk_mb); remove old exports or raise the bound");
}

/// The export directory (made if missing) for reply paths relative to it, the prefix checked.
std::optional<fs::path> exportTarget(const ExportQuery& q, const ServerConfig& config, ExportOutcome& a) {
  auto root = exportRoot(config.export_dir);
  if (!root.ok()) {
    a.fail(ReplyStatus::kServerError, root.status().message);
    return std::nullopt;
  }
  if (!q.name_prefix.empty()) {
    if (const auto p = exporter::resolveExportPath(config.export_dir, q.name_prefix + "layer"); !p.ok()) {
      a.fail(ReplyStatus::kBadRequest,
             "name_prefix '" + q.name_prefix + "' is refused: " + p.status().message +
                 "; give a relative name inside the export directory, e.g. 'run1/'");
      return std::nullopt;
    }
  }
  return *std::move(root);
}

/// The key each layer is named and reported by: its own, or for a relative request its offset
/// from the present (the newest stamp's layer), as the request counted (`--relative --layers 0`
/// names the present's files layer_+0_...). `newest` is the present's key when the layers were
/// resolved; requested keys are their own offsets (exact even if the present moved since).
std::vector<int64_t> reportedKeys(const ExportQuery& q, const std::vector<LayerSummary>& layers,
                                  int64_t newest) {
  std::vector<int64_t> keys;
  for (const auto& l : layers) keys.push_back(q.relative_keys ? l.key - newest : l.key);
  if (q.relative_keys && !q.layer_keys.empty()) {
    // resolveLayers keeps the requested order, each key once.
    keys.clear();
    for (int64_t k : q.layer_keys)
      if (std::find(keys.begin(), keys.end(), k) == keys.end()) keys.push_back(k);
  }
  return keys;
}

}  // namespace

ExportService::ExportService(TimeLayeredMap& map, const ServerConfig& config) : map_(map), config_(config) {}

exporter::KeyedLayer ExportService::keyedLayer(const LayerSummary& l, int64_t reported_key, bool ego_frame,
                                               bool with_free) const {
  if (!with_free) return {reported_key, l.t, map_.layerCloud(l.key, ego_frame, 0.0f), {}, false};
  // .bt / .ot hold the three states the map answers: occupied (stored and, rarely, implicit) and free.
  ObservedLayer seen = map_.observedLayer(l.key, ego_frame);
  exporter::KeyedLayer keyed{reported_key, l.t, std::move(seen.occupied), std::move(seen.free), true};
  if (!seen.implicit_occupied.points.empty()) {
    // PCD / PLY keep the stored occupied voxels (what layerCloud gives); the octrees all of them.
    keyed.cloud.points.insert(keyed.cloud.points.end(), seen.implicit_occupied.points.begin(),
                              seen.implicit_occupied.points.end());
  }
  return keyed;
}

void ExportService::streamLayers(const ExportQuery& q, const std::vector<LayerSummary>& layers,
                                 const std::vector<int64_t>& reported,
                                 const std::vector<exporter::ExportFormat>& formats, ExportOutcome& a) const {
  const size_t max_stream = maxStreamBytes(config_);
  const bool with_free = std::any_of(formats.begin(), formats.end(), isOctree);
  size_t total = 0;
  for (size_t i = 0; i < layers.size() && a.ok(); ++i) {
    const exporter::KeyedLayer kl = keyedLayer(layers[i], reported[i], q.ego_frame, with_free);
    for (auto f : formats) {
      auto bytes = exporter::encodeLayer(kl.cloud, kl.with_free_space ? &kl.free : nullptr, f);
      if (!bytes.ok()) {
        a.fail(ReplyStatus::kServerError, "layer " + std::to_string(kl.key) + ": " + bytes.status().message);
        break;
      }
      total += bytes->size();
      if (total > max_stream) {
        a.fail(
            ReplyStatus::kBadRequest,
            "streamed export would exceed " + std::to_string(max_stream >> 20) +
                " MB; ask for fewer layers (--layers) or export to files on the server instead of streaming");
        break;
      }
      a.streamed.push_back({kl.key, kl.t, std::string(exporter::exportFormatName(f)), std::move(*bytes)});
    }
  }
  if (!a.ok()) a.streamed.clear();
}

void ExportService::writeLayers(const ExportQuery& q, const std::vector<LayerSummary>& layers,
                                const std::vector<int64_t>& reported,
                                const std::vector<exporter::ExportFormat>& formats, const fs::path& root,
                                ExportOutcome& a) const {
  // One layer at a time: a layer's free space can be millions of voxels, so the layers are not
  // all held at once.
  const bool with_free = std::any_of(formats.begin(), formats.end(), isOctree);
  for (size_t i = 0; i < layers.size() && a.ok(); ++i) {
    std::vector<std::string> abs;
    const Status st =
        exporter::exportLayers(config_.export_dir, q.name_prefix,
                               {keyedLayer(layers[i], reported[i], q.ego_frame, with_free)}, formats, &abs);
    // Files written before a failure are still reported.
    for (const auto& p : abs) a.written.push_back(fs::path(p).lexically_relative(root).string());
    if (!st.ok()) a.fail(ReplyStatus::kServerError, st.message);
  }
}

ExportOutcome ExportService::exportLayers(const ExportQuery& q) const {
  ExportOutcome a;
  const std::vector<exporter::ExportFormat> formats = requestedFormats(q, a);
  if (!a.ok()) return a;
  const int64_t newest = layerKey(map_.newestStamp(), config_.map.layer_dt);
  auto resolved = resolveLayers(map_, config_, LayerSelection{q.layer_keys, q.relative_keys}, false);
  if (!resolved.ok()) {
    a.fail(map_.empty() ? ReplyStatus::kNotReady : ReplyStatus::kBadRequest, resolved.status().message);
    return a;
  }
  const std::vector<LayerSummary> layers = *std::move(resolved);
  checkExportSize(layers, formats, q.stream, config_, a);
  if (!a.ok()) return a;
  const std::vector<int64_t> reported = reportedKeys(q, layers, newest);
  if (q.stream) {
    streamLayers(q, layers, reported, formats, a);
  } else if (const std::optional<fs::path> root = exportTarget(q, config_, a)) {
    writeLayers(q, layers, reported, formats, *root, a);
  }
  return a;
}

RenderOutcome ExportService::render(const RenderQuery& q) const {
  std::string error;
  ReplyStatus status = ReplyStatus::kOk;
  const LayerSelection sel{q.layer_keys, q.relative_keys};
  std::vector<unsigned char> data;
  std::string mime;
  const std::string mode = q.mode.empty() ? "bev" : q.mode;
  if (status == ReplyStatus::kOk && mode != "bev" && mode != "strip" && mode != "gif") {
    error = "unknown render mode '" + mode + "'; use bev, strip or gif";
    status = ReplyStatus::kBadRequest;
  }
  render::RenderOptions opt;
  if (q.range_m > 0) opt.range_m = q.range_m;
  if (q.px_per_m > 0) opt.px_per_m = q.px_per_m;
  if (status == ReplyStatus::kOk &&
      (!std::isfinite(q.range_m) || !std::isfinite(q.px_per_m) || q.range_m < 0 || q.px_per_m < 0)) {
    error = "range_m and px_per_m must be finite and >= 0 (0 = default)";
    status = ReplyStatus::kBadRequest;
  }
  if (status == ReplyStatus::kOk) {
    if (Status st = render::validateRenderOptions(opt); !st.ok()) {
      error = std::move(st.message);
      status = ReplyStatus::kBadRequest;
    }
  }
  std::vector<LayerSummary> layers;
  if (status == ReplyStatus::kOk) {
    if (auto resolved = resolveLayers(map_, config_, sel, true); resolved.ok()) {
      layers = *std::move(resolved);
    } else {
      error = resolved.status().message;
      status = map_.empty() ? ReplyStatus::kNotReady : ReplyStatus::kBadRequest;
    }
  }
  if (status == ReplyStatus::kOk) {
    // Bound the pixels of every frame before drawing any (an 8192 px strip of many layers does
    // not fit OpenCV's limits, nor memory).
    RenderQuery sized = q;
    sized.mode = mode;
    if (auto v = validateRenderSize(sized, mode == "bev" ? 1 : layers.size(), config_.requests); !v.ok()) {
      error = v.message;
      status = ReplyStatus::kBadRequest;
    }
  }
  if (status == ReplyStatus::kOk && mode == "bev" && layers.size() > 1 && !sel.keys.empty()) {
    error = "bev renders one layer; give one key, or use --mode strip / gif for several";
    status = ReplyStatus::kBadRequest;
  }
  if (status == ReplyStatus::kOk) {
    if (mode == "bev") layers.resize(1);
    std::vector<LayerCloud> clouds;
    for (const auto& l : layers) clouds.push_back(map_.layerCloud(l.key, true, 0.0f));
    if (mode == "bev" || mode == "strip") {
      const StatusOr<cv::Mat> img =
          mode == "bev" ? render::renderBev(clouds[0], opt) : render::renderStrip(clouds, {opt});
      if (!img.ok()) {
        error = img.status().message;
        status = ReplyStatus::kServerError;
      } else {
        data = render::encodePng(*img);
        mime = "image/png";
      }
    } else {
      std::vector<cv::Mat> frames;
      for (const auto& c : clouds) {
        StatusOr<cv::Mat> frame = render::renderBev(c, opt);
        if (!frame.ok()) {
          error = frame.status().message;
          status = ReplyStatus::kServerError;
          break;
        }
        frames.push_back(*std::move(frame));
      }
      if (status == ReplyStatus::kOk) {
        // The GIF writer opens its file by name. In the shared temp directory a predictable name
        // ("occ4d-render-<pid>-<n>.gif" before) lets anyone plant a link that is written through
        // (issue 30 S2): the file goes into a fresh mode-0700 directory with a random name.
        // The name holds no client text (a client id must never become part of a path).
        std::string dir_template = (fs::temp_directory_path() / "occ4d-render-XXXXXX").string();
        if (::mkdtemp(dir_template.data()) == nullptr) {
          error = "cannot create a temporary directory for the GIF in " + fs::temp_directory_path().string() +
                  ": " + std::strerror(errno);
          status = ReplyStatus::kServerError;
        } else {
          const std::string tmp = (fs::path(dir_template) / "render.gif").string();
          if (Status st = render::writeGif(frames, tmp, 500); !st.ok()) {
            error = std::move(st.message);
            status = ReplyStatus::kServerError;
          } else {
            data = readFileBytes(tmp);
            mime = "image/gif";
          }
          std::error_code ec;
          fs::remove_all(dir_template, ec);
        }
      }
    }
    if (status == ReplyStatus::kOk && data.size() > maxStreamBytes(config_)) {
      error = "rendered image is larger than " + std::to_string(maxStreamBytes(config_) >> 20) +
              " MB (config requests.max_stream_mb); lower px_per_m or range_m";
      status = ReplyStatus::kBadRequest;
      data.clear();
    }
  }
  RenderOutcome a;
  if (status != ReplyStatus::kOk) a.fail(status, error);
  a.data = std::move(data);
  a.mime = std::move(mime);
  return a;
}

}  // namespace occ4d::server
