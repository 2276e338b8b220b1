// The export endpoint: layers written under config().export_dir as PCD / PLY / .bt / .ot, or
// PCD bytes streamed back in the reply; on the planning pool.

#include <spdlog/spdlog.h>

#include <filesystem>
#include <optional>

#include "endpoints.hpp"
#include "export_shared.hpp"
#include "occ4d/export/export.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"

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

struct ExportJob {
  RequestMeta meta;
  std::string error;  ///< from prepare: the request itself is malformed
  LayerSelection sel;
  bool ego = false;
  std::vector<std::string> formats;
  std::string prefix;
  bool stream = false;
};

void answerExport(Occ4dServer& server, size_t endpoint, const ExportJob& job) {
  std::string error = job.error;
  ReplyStatus status = error.empty() ? ReplyStatus::kOk : ReplyStatus::kBadRequest;
  std::vector<std::string> written;
  struct Streamed {
    int64_t key;
    double t;
    std::string format;
    std::string bytes;
  };
  std::vector<Streamed> streamed;

  std::vector<exporter::ExportFormat> formats;
  if (status == ReplyStatus::kOk) {
    for (const auto& name : job.formats.empty() ? std::vector<std::string>{"pcd"} : job.formats) {
      const auto f = exporter::exportFormatFromName(name);
      if (!f) {
        error = "unknown export format '" + name + "'; use one of " + formatNames();
        status = ReplyStatus::kBadRequest;
        break;
      }
      if (job.stream && !pcdEncoding(*f)) {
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
  if (status == ReplyStatus::kOk && !resolveLayers(server, job.sel, false, &layers, &error))
    status = server.map().empty() ? ReplyStatus::kNotReady : ReplyStatus::kBadRequest;
  const size_t max_stream = maxStreamBytes(server.config());
  if (status == ReplyStatus::kOk) {
    // Bound before encoding: every layer's voxels in every format.
    uint64_t points = 0;
    for (const auto& l : layers) points += uint64_t(l.voxels);
    uint64_t estimate = 0;
    for (auto f : formats) estimate += points * bytesPerPoint(f);
    const double limit_mb = server.config().requests.export_max_disk_mb;
    if (job.stream) {
      if (points * 13 > max_stream) {  // 13 B: the smallest PCD point (x y z label probability, binary)
        error = "streamed export of " + std::to_string(points) + " voxels would exceed " +
                std::to_string(max_stream >> 20) +
                " MB (config requests.max_stream_mb); ask for fewer layers";
        status = ReplyStatus::kBadRequest;
      }
    } else if (limit_mb > 0) {
      std::string why;
      if (auto r = exportRoot(server.config().export_dir, &why)) {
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
  if (status == ReplyStatus::kOk && !job.stream) {
    std::string why;
    if (!(root = exportRoot(server.config().export_dir, &error))) {
      status = ReplyStatus::kServerError;
    } else if (!job.prefix.empty() &&
               !exporter::resolveExportPath(server.config().export_dir, job.prefix + "layer", &why)) {
      error = "name_prefix '" + job.prefix + "' is refused: " + why +
              "; give a relative name inside the export directory, e.g. 'run1/'";
      status = ReplyStatus::kBadRequest;
    }
  }

  if (status == ReplyStatus::kOk) {
    std::vector<exporter::KeyedLayer> keyed;
    for (const auto& l : layers) keyed.push_back({l.key, l.t, server.map().layerCloud(l.key, job.ego, 0.0f)});
    if (job.stream) {
      size_t total = 0;
      for (const auto& kl : keyed) {
        for (auto f : formats) {
          std::string why;
          auto bytes = exporter::encodePcd(kl.cloud, *pcdEncoding(f), &why);
          if (!bytes) {
            error = "layer " + std::to_string(kl.key) + ": " + why;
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
      if (!exporter::exportLayers(server.config().export_dir, job.prefix, keyed, formats, &abs, &error))
        status = ReplyStatus::kServerError;
      for (const auto& p : abs) written.push_back(fs::path(p).lexically_relative(*root).string());
    }
  }
  if (status != ReplyStatus::kOk) {
    ++server.stats().bad_requests;
    spdlog::info("export request from '{}' refused: {}", job.meta.client_id, error);
  }

  occ4d_msgs_ExportReply reply{};
  std::vector<char*> written_ptrs;
  for (auto& w : written) written_ptrs.push_back(const_cast<char*>(w.c_str()));
  std::vector<occ4d_msgs_StreamedLayer> layers_msg;
  for (auto& s : streamed) {
    occ4d_msgs_StreamedLayer m{};
    m.key = s.key;
    m.t = s.t;
    m.format = const_cast<char*>(s.format.c_str());
    m.data._buffer = reinterpret_cast<uint8_t*>(s.bytes.data());
    m.data._length = m.data._maximum = uint32_t(s.bytes.size());
    m.data._release = false;
    layers_msg.push_back(m);
  }
  reply.header = replyHeader(job.meta, status, error);
  setSeq(reply.written, written_ptrs);
  setSeq(reply.layers, layers_msg);
  server.reply(endpoint, job.meta, &reply);
}

}  // namespace

void registerExportEndpoint(Occ4dServer& server) {
  auto export_ep = std::make_shared<size_t>(0);
  *export_ep = server.addEndpoint(
      {transport::kExportRequestTopic, &occ4d_msgs_ExportRequest_desc, transport::kExportReplyTopic,
       &occ4d_msgs_ExportReply_desc,
       [&server, export_ep](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_ExportRequest*>(sample);
         auto job = std::make_shared<ExportJob>();
         job->meta = meta;
         ExportQuery q;
         const RequestVerdict v = decodeExport(req, server.config().requests, &q);
         job->error = v.error;
         job->sel = {std::move(q.layer_keys), q.relative_keys};
         job->ego = q.ego_frame;
         job->formats = std::move(q.formats);
         job->prefix = std::move(q.name_prefix);
         job->stream = q.stream;
         return [&server, export_ep, job]() { answerExport(server, *export_ep, *job); };
       },
       /*heavy=*/true});
}

}  // namespace occ4d::server
