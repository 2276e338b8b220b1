#include "export_service.hpp"

#include <stdlib.h>
#include <unistd.h>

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

std::optional<exporter::PcdEncoding> pcdEncoding(exporter::ExportFormat f) {
  switch (f) {
    case exporter::ExportFormat::kPcdAscii:
      return exporter::PcdEncoding::kAscii;
    case exporter::ExportFormat::kPcdBinary:
      return exporter::PcdEncoding::kBinary;
    case exporter::ExportFormat::kPcdBinaryCompressed:
      return exporter::PcdEncoding::kBinaryCompressed;
    default:
      return std::nullopt;
  }
}

std::vector<unsigned char> readFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace

ExportService::ExportService(TimeLayeredMap& map, const ServerConfig& config) : map_(map), config_(config) {}

ExportAnswer ExportService::exportLayers(const ExportQuery& q) const {
  std::string error;
  ReplyStatus status = ReplyStatus::kOk;
  std::vector<std::string> written;
  std::vector<ExportAnswer::Streamed> streamed;
  const LayerSelection sel{q.layer_keys, q.relative_keys};

  std::vector<exporter::ExportFormat> formats;
  if (status == ReplyStatus::kOk) {
    for (const auto& name : q.formats.empty() ? std::vector<std::string>{"pcd"} : q.formats) {
      const auto f = exporter::exportFormatFromName(name);
      if (!f) {
        error = "unknown export format '" + name + "'; use one of " + formatNames();
        status = ReplyStatus::kBadRequest;
        break;
      }
      if (q.stream && !pcdEncoding(*f)) {
        error = "stream mode sends PCD only; format '" + name +
                "' cannot be streamed (use pcd, pcd_ascii, "
                "pcd_binary or pcd_binary_compressed, or export to files without stream)";
        status = ReplyStatus::kBadRequest;
        break;
      }
      formats.push_back(*f);
    }
  }
  std::vector<LayerSummary> layers;
  if (status == ReplyStatus::kOk) {
    if (auto resolved = resolveLayers(map_, config_, sel, false); resolved.ok()) {
      layers = *std::move(resolved);
    } else {
      error = resolved.status().message;
      status = map_.empty() ? ReplyStatus::kNotReady : ReplyStatus::kBadRequest;
    }
  }
  const size_t max_stream = maxStreamBytes(config_);
  if (status == ReplyStatus::kOk) {
    // Bound before encoding: every layer's voxels in every format.
    uint64_t points = 0;
    for (const auto& l : layers) points += uint64_t(l.voxels);
    uint64_t estimate = 0;
    for (auto f : formats) estimate += points * bytesPerPoint(f);
    const double limit_mb = config_.requests.export_max_disk_mb;
    if (q.stream) {
      if (points * 13 > max_stream) {  // 13 B: the smallest PCD point (x y z label probability, binary)
        error = "streamed export of " + std::to_string(points) + " voxels would exceed " +
                std::to_string(max_stream >> 20) +
                " MB (config requests.max_stream_mb); ask for fewer layers";
        status = ReplyStatus::kBadRequest;
      }
    } else if (limit_mb > 0) {
      if (const auto r = exportRoot(config_.export_dir); r.ok()) {
        const uint64_t used = directoryBytes(*r);
        const uint64_t limit = uint64_t(limit_mb * 1024.0 * 1024.0);
        if (used + estimate > limit) {
          error = "export refused: export_dir holds " + std::to_string(used >> 20) +
                  " MB and this export may add " + std::to_string(estimate >> 20) +
                  " MB, above the bound of " + std::to_string(uint64_t(limit_mb)) +
                  " MB (config requests.export_max_disk_mb); remove old exports or raise the bound";
          status = ReplyStatus::kBadRequest;
        }
      }
    }
  }

  std::optional<fs::path> root;
  if (status == ReplyStatus::kOk && !q.stream) {
    if (auto r = exportRoot(config_.export_dir); !r.ok()) {
      error = r.status().message;
      status = ReplyStatus::kServerError;
    } else {
      root = *std::move(r);
      if (!q.name_prefix.empty()) {
        if (const auto p = exporter::resolveExportPath(config_.export_dir, q.name_prefix + "layer");
            !p.ok()) {
          error = "name_prefix '" + q.name_prefix + "' is refused: " + p.status().message +
                  "; give a relative name inside the export directory, e.g. 'run1/'";
          status = ReplyStatus::kBadRequest;
        }
      }
    }
  }

  if (status == ReplyStatus::kOk) {
    std::vector<exporter::KeyedLayer> keyed;
    for (const auto& l : layers) keyed.push_back({l.key, l.t, map_.layerCloud(l.key, q.ego_frame, 0.0f)});
    if (q.stream) {
      size_t total = 0;
      for (const auto& kl : keyed) {
        for (auto f : formats) {
          auto bytes = exporter::encodePcd(kl.cloud, *pcdEncoding(f));
          if (!bytes.ok()) {
            error = "layer " + std::to_string(kl.key) + ": " + bytes.status().message;
            status = ReplyStatus::kServerError;
            break;
          }
          total += bytes->size();
          if (total > max_stream) {
            error =
                "streamed export would exceed " + std::to_string(max_stream >> 20) +
                " MB; ask for fewer layers (--layers) or export to files on the server instead of streaming";
            status = ReplyStatus::kBadRequest;
            break;
          }
          streamed.push_back({kl.key, kl.t, std::string(exporter::exportFormatName(f)), std::move(*bytes)});
        }
        if (status != ReplyStatus::kOk) break;
      }
      if (status != ReplyStatus::kOk) streamed.clear();
    } else {
      std::vector<std::string> abs;
      if (Status st = exporter::exportLayers(config_.export_dir, q.name_prefix, keyed, formats, &abs);
          !st.ok()) {
        error = std::move(st.message);
        status = ReplyStatus::kServerError;
      }
      for (const auto& p : abs) written.push_back(fs::path(p).lexically_relative(*root).string());
    }
  }
  ExportAnswer a;
  if (status != ReplyStatus::kOk) a.fail(status, error);
  a.written = std::move(written);
  a.streamed = std::move(streamed);
  return a;
}

RenderAnswer ExportService::render(const RenderQuery& q) const {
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
  RenderAnswer a;
  if (status != ReplyStatus::kOk) a.fail(status, error);
  a.data = std::move(data);
  a.mime = std::move(mime);
  return a;
}

}  // namespace occ4d::server
