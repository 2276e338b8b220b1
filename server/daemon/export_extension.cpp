// Export and render endpoints, periodic auto-export, and the live dashboard.

#include "export_extension.hpp"

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <thread>

#include "endpoints.hpp"
#include "occ4d/dashboard/dashboard.hpp"
#include "occ4d/export/export.hpp"
#include "occ4d/model/fusion.hpp"
#include "occ4d/render/render.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"

namespace occ4d::server {

namespace fs = std::filesystem;

namespace {

/// Total bytes one streamed export or render reply may carry (config requests.max_stream_mb).
size_t maxStreamBytes(const ServerConfig& c) { return size_t(c.requests.max_stream_mb * 1024.0 * 1024.0); }

struct LayerSelection {
  std::vector<int64_t> keys;
  bool relative = false;
};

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

std::string keyList(const std::vector<LayerSummary>& layers) {
  std::string s;
  for (const auto& l : layers) s += (s.empty() ? "" : ",") + std::to_string(l.key);
  return s.empty() ? "none" : s;
}

/// Resolves a request's layer keys against the map. Empty = `all` (every layer) or, with
/// `current_and_future`, the layers at or after the newest stamp's layer. Returns false with an
/// error the client can act on.
bool resolveLayers(Occ4dServer& server, const LayerSelection& sel, bool current_and_future,
                   std::vector<LayerSummary>* out, std::string* error) {
  const auto layers = server.map().layers();
  if (layers.empty()) {
    *error = "the map has no layers yet (no forecast frame fused); publish frames first";
    return false;
  }
  if (sel.keys.size() > kMaxRequestKeys) {
    *error = "at most " + std::to_string(kMaxRequestKeys) + " layer keys per request";
    return false;
  }
  const int64_t newest = layerKey(server.map().newestStamp(), server.config().map.layer_dt);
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

/// export_dir made absolute and canonical (created if missing), for relative reply paths.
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

std::vector<unsigned char> readFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// ---- export -----------------------------------------------------------------------------------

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
  int32_t status = error.empty() ? kOk : kBadRequest;
  std::vector<std::string> written;
  struct Streamed {
    int64_t key;
    double t;
    std::string format;
    std::string bytes;
  };
  std::vector<Streamed> streamed;

  std::vector<exporter::ExportFormat> formats;
  if (status == kOk) {
    for (const auto& name : job.formats.empty() ? std::vector<std::string>{"pcd"} : job.formats) {
      const auto f = exporter::exportFormatFromName(name);
      if (!f) {
        error = "unknown export format '" + name + "'; use one of " + formatNames();
        status = kBadRequest;
        break;
      }
      if (job.stream && !pcdEncoding(*f)) {
        error = "stream mode sends PCD only; format '" + name +
                "' cannot be streamed (use pcd, pcd_ascii, "
                "pcd_binary or pcd_binary_compressed, or export to files without stream)";
        status = kBadRequest;
        break;
      }
      formats.push_back(*f);
    }
  }
  std::vector<LayerSummary> layers;
  if (status == kOk && !resolveLayers(server, job.sel, false, &layers, &error))
    status = server.map().empty() ? kNotReady : kBadRequest;
  const size_t max_stream = maxStreamBytes(server.config());
  if (status == kOk) {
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
        status = kBadRequest;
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
          status = kBadRequest;
        }
      }
    }
  }

  std::optional<fs::path> root;
  if (status == kOk && !job.stream) {
    std::string why;
    if (!(root = exportRoot(server.config().export_dir, &error))) {
      status = kServerError;
    } else if (!job.prefix.empty() &&
               !exporter::resolveExportPath(server.config().export_dir, job.prefix + "layer", &why)) {
      error = "name_prefix '" + job.prefix + "' is refused: " + why +
              "; give a relative name inside the export directory, e.g. 'run1/'";
      status = kBadRequest;
    }
  }

  if (status == kOk) {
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
            status = kServerError;
            break;
          }
          total += bytes->size();
          if (total > max_stream) {
            error =
                "streamed export would exceed " + std::to_string(max_stream >> 20) +
                " MB; ask for fewer layers (--layers) or export to files on the server instead of streaming";
            status = kBadRequest;
            break;
          }
          streamed.push_back({kl.key, kl.t, std::string(exporter::exportFormatName(f)), std::move(*bytes)});
        }
        if (status != kOk) break;
      }
      if (status != kOk) streamed.clear();
    } else {
      std::vector<std::string> abs;
      if (!exporter::exportLayers(server.config().export_dir, job.prefix, keyed, formats, &abs, &error))
        status = kServerError;
      for (const auto& p : abs) written.push_back(fs::path(p).lexically_relative(*root).string());
    }
  }
  if (status != kOk) {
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

// ---- render -----------------------------------------------------------------------------------

struct RenderJob {
  RequestMeta meta;
  std::string error;
  LayerSelection sel;
  std::string mode;
  double range_m = 0, px_per_m = 0;
};

void answerRender(Occ4dServer& server, size_t endpoint, const RenderJob& job) {
  std::string error = job.error;
  int32_t status = error.empty() ? kOk : kBadRequest;
  std::vector<unsigned char> data;
  std::string mime;
  const std::string mode = job.mode.empty() ? "bev" : job.mode;
  if (status == kOk && mode != "bev" && mode != "strip" && mode != "gif") {
    error = "unknown render mode '" + mode + "'; use bev, strip or gif";
    status = kBadRequest;
  }
  render::RenderOptions opt;
  if (job.range_m > 0) opt.range_m = job.range_m;
  if (job.px_per_m > 0) opt.px_per_m = job.px_per_m;
  if (status == kOk &&
      (!std::isfinite(job.range_m) || !std::isfinite(job.px_per_m) || job.range_m < 0 || job.px_per_m < 0)) {
    error = "range_m and px_per_m must be finite and >= 0 (0 = default)";
    status = kBadRequest;
  }
  if (status == kOk && !render::validateRenderOptions(opt, &error)) status = kBadRequest;
  std::vector<LayerSummary> layers;
  if (status == kOk && !resolveLayers(server, job.sel, true, &layers, &error))
    status = server.map().empty() ? kNotReady : kBadRequest;
  if (status == kOk) {
    // Bound the pixels of every frame before drawing any (an 8192 px strip of many layers does
    // not fit OpenCV's limits, nor memory).
    RenderQuery q;
    q.mode = mode;
    q.range_m = job.range_m;
    q.px_per_m = job.px_per_m;
    if (auto v = validateRenderSize(q, mode == "bev" ? 1 : layers.size(), server.config().requests); !v) {
      error = v.error;
      status = kBadRequest;
    }
  }
  if (status == kOk && mode == "bev" && layers.size() > 1 && !job.sel.keys.empty()) {
    error = "bev renders one layer; give one key, or use --mode strip / gif for several";
    status = kBadRequest;
  }
  if (status == kOk) {
    if (mode == "bev") layers.resize(1);
    std::vector<exporter::LayerCloud> clouds;
    for (const auto& l : layers) clouds.push_back(server.map().layerCloud(l.key, true, 0.0f));
    if (mode == "bev" || mode == "strip") {
      const cv::Mat img = mode == "bev" ? render::renderBev(clouds[0], opt, &error)
                                        : render::renderStrip(clouds, {opt}, &error);
      if (img.empty()) {
        status = kServerError;
      } else {
        data = render::encodePng(img);
        mime = "image/png";
      }
    } else {
      std::vector<cv::Mat> frames;
      for (const auto& c : clouds) {
        frames.push_back(render::renderBev(c, opt, &error));
        if (frames.back().empty()) {
          status = kServerError;
          break;
        }
      }
      if (status == kOk) {
        // The name holds no client text (a client id must never become part of a path).
        static std::atomic<uint64_t> counter{0};
        const std::string tmp =
            (fs::temp_directory_path() / ("occ4d-render-" + std::to_string(::getpid()) + "-" +
                                          std::to_string(counter.fetch_add(1)) + ".gif"))
                .string();
        if (!render::writeGif(frames, tmp, 500, &error)) {
          status = kServerError;
        } else {
          data = readFileBytes(tmp);
          mime = "image/gif";
        }
        std::error_code ec;
        fs::remove(tmp, ec);
      }
    }
    if (status == kOk && data.size() > maxStreamBytes(server.config())) {
      error = "rendered image is larger than " + std::to_string(maxStreamBytes(server.config()) >> 20) +
              " MB (config requests.max_stream_mb); lower px_per_m or range_m";
      status = kBadRequest;
      data.clear();
    }
  }
  if (status != kOk) {
    ++server.stats().bad_requests;
    spdlog::info("render request from '{}' refused: {}", job.meta.client_id, error);
  }
  occ4d_msgs_RenderReply reply{};
  reply.header = replyHeader(job.meta, status, error);
  setSeq(reply.data, data);
  reply.mime = const_cast<char*>(mime.c_str());
  server.reply(endpoint, job.meta, &reply);
}

void registerExportEndpoints(Occ4dServer& server) {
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

  auto render_ep = std::make_shared<size_t>(0);
  *render_ep = server.addEndpoint(
      {transport::kRenderRequestTopic, &occ4d_msgs_RenderRequest_desc, transport::kRenderReplyTopic,
       &occ4d_msgs_RenderReply_desc,
       [&server, render_ep](const void* sample, const RequestMeta& meta) -> Occ4dServer::Job {
         const auto& req = *static_cast<const occ4d_msgs_RenderRequest*>(sample);
         auto job = std::make_shared<RenderJob>();
         job->meta = meta;
         RenderQuery q;
         const RequestVerdict v = decodeRender(req, server.config().requests, &q);
         job->error = v.error;
         job->sel = {std::move(q.layer_keys), q.relative_keys};
         job->mode = std::move(q.mode);
         job->range_m = q.range_m;
         job->px_per_m = q.px_per_m;
         return [&server, render_ep, job]() { answerRender(server, *render_ep, *job); };
       },
       /*heavy=*/true});
}

// ---- auto-export ------------------------------------------------------------------------------

std::string utcStamp() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const int ms =
      int(std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%S", &tm);
  char out[48];
  std::snprintf(out, sizeof(out), "%s.%03dZ", buf, ms);
  return out;
}

class AutoExport : public ServerExtension {
 public:
  explicit AutoExport(Occ4dServer& server)
      : server_(server),
        period_(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(server.config().auto_export_period_s))) {}
  ~AutoExport() override { stop(); }

  void start() override {
    next_ = std::chrono::steady_clock::now() + period_;
    spdlog::info("auto-export every {} s to {}/auto/", server_.config().auto_export_period_s,
                 server_.config().export_dir);
  }

  void tick() override {
    const auto now = std::chrono::steady_clock::now();
    if (now < next_ || busy_) return;
    next_ = now + period_;
    if (worker_.joinable()) worker_.join();
    busy_ = true;
    worker_ = std::thread([this] {
      try {
        runOnce();
      } catch (const std::exception& e) {
        // A thread's escaping exception would end the process: log, count, try again next period.
        ++server_.stats().worker_failures;
        spdlog::error("auto-export failed: {}", e.what());
      }
      busy_ = false;
    });
  }

  void stop() override {
    if (worker_.joinable()) worker_.join();
  }

 private:
  void runOnce() {
    const auto summaries = server_.map().layers();
    if (summaries.empty()) return;
    std::vector<exporter::KeyedLayer> layers;
    for (const auto& l : summaries)
      layers.push_back({l.key, l.t, server_.map().layerCloud(l.key, false, 0.0f)});
    std::string error;
    if (!exportRoot(server_.config().export_dir, &error)) {
      spdlog::warn("auto-export: {}", error);
      return;
    }
    std::vector<std::string> written;
    const std::string prefix = "auto/" + utcStamp() + "/";
    if (!exporter::exportLayers(server_.config().export_dir, prefix, layers,
                                {exporter::ExportFormat::kPcdBinary}, &written, &error)) {
      spdlog::warn("auto-export to {}: {}", prefix, error);
      return;
    }
    const int removed = exporter::pruneOldExports(server_.config().export_dir, "auto", 10, &error);
    if (removed < 0) spdlog::warn("auto-export retention: {}", error);
    spdlog::debug("auto-export: {} files under {}{}", written.size(), server_.config().export_dir,
                  "/" + prefix);
  }

  Occ4dServer& server_;
  std::chrono::steady_clock::duration period_;
  std::chrono::steady_clock::time_point next_;
  std::atomic<bool> busy_{false};
  std::thread worker_;
};

// ---- dashboard --------------------------------------------------------------------------------

class DashboardExtension : public ServerExtension {
 public:
  explicit DashboardExtension(Occ4dServer& server) : server_(server), dashboard_(options(server.config())) {}

  static dashboard::DashboardOptions options(const ServerConfig& c) {
    dashboard::DashboardOptions o;
    o.enabled = true;
    o.bind = c.dashboard_bind;
    o.port = c.dashboard_port;
    return o;
  }

  void start() override {
    const ServerConfig& c = server_.config();
    if (!dashboard::isLoopbackAddress(c.dashboard_bind))
      spdlog::warn(
          "dashboard bound to {} (not loopback): the page has no authentication and shows the map to "
          "anyone who can reach port {}",
          c.dashboard_bind, c.dashboard_port);
    std::string error;
    if (!dashboard_.start(&error)) {
      spdlog::error("dashboard on {}:{} not started: {}", c.dashboard_bind, c.dashboard_port, error);
      return;
    }
    spdlog::info("dashboard on http://{}:{}/ (metrics at /metrics)", c.dashboard_bind, dashboard_.port());
    last_tick_ = std::chrono::steady_clock::now();
    last_queries_ = server_.stats().queries_served.load();
  }

  void tick() override {
    if (!dashboard_.running()) return;
    const auto now = std::chrono::steady_clock::now();
    const double dt = std::chrono::duration<double>(now - last_tick_).count();
    if (dt < 0.5) return;
    ServerStats& st = server_.stats();
    dashboard::DashboardStats s;
    s.frames_fused_total = st.frames_fused.load();
    for (size_t r = 1; r < size_t(RejectReason::kCount); ++r)
      s.rejected_frames_total[std::string(reasonName(RejectReason(r)))] = st.rejected[r].load();
    s.queries_total = st.queries_served.load();
    s.queries_per_second = dt > 0 ? double(s.queries_total - last_queries_) / dt : 0.0;
    s.query_latency_p50_s = st.query_ms.percentile(0.5) / 1000.0;
    s.query_latency_p99_s = st.query_ms.percentile(0.99) / 1000.0;
    s.query_latency_sum_s = st.query_ms.mean() * double(st.query_ms.count()) / 1000.0;
    s.cancelled_queued_total = st.cancelled_queued.load();
    s.cancelled_running_total = st.cancelled_running.load();
    s.uptime_s = server_.uptimeSeconds();
    last_tick_ = now;
    last_queries_ = s.queries_total;

    const auto layers = server_.map().layers();
    const int64_t newest = layerKey(server_.map().newestStamp(), server_.config().map.layer_dt);
    const bool map_changed = s.frames_fused_total != rendered_at_fused_;
    std::set<int64_t> shown;
    for (const auto& l : layers) {
      // Occupied voxels, what the layer's PCD holds: LayerSummary::voxels counts stored leaves,
      // which include voxels a later forecast freed (issue 14). Past layers are counted once.
      if (!occupied_.count(l.key))
        occupied_[l.key] = server_.map().layerCloud(l.key, false, 0.0f).points.size();
      dashboard::LayerInfo info{l.key, l.t, occupied_[l.key]};
      if (!server_.map().empty() && l.key >= newest) {
        shown.insert(l.key);
        if (map_changed || !images_.count(l.key)) {
          const exporter::LayerCloud cloud = server_.map().layerCloud(l.key, true, 0.0f);
          occupied_[l.key] = cloud.points.size();
          std::string error;
          const cv::Mat img = render::renderBev(cloud, render_options_, &error);
          if (img.empty()) {
            spdlog::warn("dashboard: layer {} not rendered: {}", l.key, error);
          } else {
            dashboard_.setLayerImage(l.key, l.t, render::encodePng(img));
            images_.insert(l.key);
          }
        }
        info.occupied_voxels = occupied_[l.key];
      }
      s.layers.push_back(info);
    }
    rendered_at_fused_ = s.frames_fused_total;
    for (auto it = images_.begin(); it != images_.end();) {
      if (shown.count(*it)) {
        ++it;
        continue;
      }
      dashboard_.removeLayer(*it);
      occupied_.erase(*it);
      it = images_.erase(it);
    }
    while (!occupied_.empty() && (layers.empty() || occupied_.begin()->first < layers.front().key))
      occupied_.erase(occupied_.begin());  // evicted layers
    dashboard_.setStats(s);
  }

  void stop() override { dashboard_.stop(); }

 private:
  Occ4dServer& server_;
  dashboard::Dashboard dashboard_;
  render::RenderOptions render_options_;
  std::chrono::steady_clock::time_point last_tick_ = std::chrono::steady_clock::now();
  uint64_t last_queries_ = 0;
  uint64_t rendered_at_fused_ = ~uint64_t(0);
  std::set<int64_t> images_;
  std::map<int64_t, uint64_t> occupied_;
};

}  // namespace

void addExportExtensions(Occ4dServer& server, std::vector<std::unique_ptr<ServerExtension>>& extensions) {
  registerExportEndpoints(server);
  if (server.config().auto_export_period_s > 0) extensions.push_back(std::make_unique<AutoExport>(server));
  if (server.config().dashboard_enabled) extensions.push_back(std::make_unique<DashboardExtension>(server));
}

}  // namespace occ4d::server
