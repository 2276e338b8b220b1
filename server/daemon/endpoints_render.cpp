// The render endpoint: a BEV PNG of one layer, a strip PNG or a GIF of several, drawn from the
// map's layers in the newest ego frame and sent back in the reply; on the planning pool.

#include <spdlog/spdlog.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "endpoints.hpp"
#include "export_shared.hpp"
#include "occ4d/render/render.hpp"
#include "occ4d/transport/export_topics.hpp"
#include "occ4d_export.h"

namespace occ4d::server {

namespace fs = std::filesystem;

namespace {

std::vector<unsigned char> readFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::vector<unsigned char>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

struct RenderJob {
  RequestMeta meta;
  std::string error;
  LayerSelection sel;
  std::string mode;
  double range_m = 0, px_per_m = 0;
};

void answerRender(Occ4dServer& server, size_t endpoint, const RenderJob& job) {
  std::string error = job.error;
  ReplyStatus status = error.empty() ? ReplyStatus::kOk : ReplyStatus::kBadRequest;
  std::vector<unsigned char> data;
  std::string mime;
  const std::string mode = job.mode.empty() ? "bev" : job.mode;
  if (status == ReplyStatus::kOk && mode != "bev" && mode != "strip" && mode != "gif") {
    error = "unknown render mode '" + mode + "'; use bev, strip or gif";
    status = ReplyStatus::kBadRequest;
  }
  render::RenderOptions opt;
  if (job.range_m > 0) opt.range_m = job.range_m;
  if (job.px_per_m > 0) opt.px_per_m = job.px_per_m;
  if (status == ReplyStatus::kOk &&
      (!std::isfinite(job.range_m) || !std::isfinite(job.px_per_m) || job.range_m < 0 || job.px_per_m < 0)) {
    error = "range_m and px_per_m must be finite and >= 0 (0 = default)";
    status = ReplyStatus::kBadRequest;
  }
  if (status == ReplyStatus::kOk && !render::validateRenderOptions(opt, &error))
    status = ReplyStatus::kBadRequest;
  std::vector<LayerSummary> layers;
  if (status == ReplyStatus::kOk && !resolveLayers(server, job.sel, true, &layers, &error))
    status = server.map().empty() ? ReplyStatus::kNotReady : ReplyStatus::kBadRequest;
  if (status == ReplyStatus::kOk) {
    // Bound the pixels of every frame before drawing any (an 8192 px strip of many layers does
    // not fit OpenCV's limits, nor memory).
    RenderQuery q;
    q.mode = mode;
    q.range_m = job.range_m;
    q.px_per_m = job.px_per_m;
    if (auto v = validateRenderSize(q, mode == "bev" ? 1 : layers.size(), server.config().requests); !v) {
      error = v.error;
      status = ReplyStatus::kBadRequest;
    }
  }
  if (status == ReplyStatus::kOk && mode == "bev" && layers.size() > 1 && !job.sel.keys.empty()) {
    error = "bev renders one layer; give one key, or use --mode strip / gif for several";
    status = ReplyStatus::kBadRequest;
  }
  if (status == ReplyStatus::kOk) {
    if (mode == "bev") layers.resize(1);
    std::vector<LayerCloud> clouds;
    for (const auto& l : layers) clouds.push_back(server.map().layerCloud(l.key, true, 0.0f));
    if (mode == "bev" || mode == "strip") {
      const cv::Mat img = mode == "bev" ? render::renderBev(clouds[0], opt, &error)
                                        : render::renderStrip(clouds, {opt}, &error);
      if (img.empty()) {
        status = ReplyStatus::kServerError;
      } else {
        data = render::encodePng(img);
        mime = "image/png";
      }
    } else {
      std::vector<cv::Mat> frames;
      for (const auto& c : clouds) {
        frames.push_back(render::renderBev(c, opt, &error));
        if (frames.back().empty()) {
          status = ReplyStatus::kServerError;
          break;
        }
      }
      if (status == ReplyStatus::kOk) {
        // The name holds no client text (a client id must never become part of a path).
        static std::atomic<uint64_t> counter{0};
        const std::string tmp =
            (fs::temp_directory_path() / ("occ4d-render-" + std::to_string(::getpid()) + "-" +
                                          std::to_string(counter.fetch_add(1)) + ".gif"))
                .string();
        if (!render::writeGif(frames, tmp, 500, &error)) {
          status = ReplyStatus::kServerError;
        } else {
          data = readFileBytes(tmp);
          mime = "image/gif";
        }
        std::error_code ec;
        fs::remove(tmp, ec);
      }
    }
    if (status == ReplyStatus::kOk && data.size() > maxStreamBytes(server.config())) {
      error = "rendered image is larger than " + std::to_string(maxStreamBytes(server.config()) >> 20) +
              " MB (config requests.max_stream_mb); lower px_per_m or range_m";
      status = ReplyStatus::kBadRequest;
      data.clear();
    }
  }
  if (status != ReplyStatus::kOk) {
    ++server.stats().bad_requests;
    spdlog::info("render request from '{}' refused: {}", job.meta.client_id, error);
  }
  occ4d_msgs_RenderReply reply{};
  reply.header = replyHeader(job.meta, status, error);
  setSeq(reply.data, data);
  reply.mime = const_cast<char*>(mime.c_str());
  server.reply(endpoint, job.meta, &reply);
}

}  // namespace

void registerRenderEndpoint(Occ4dServer& server) {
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

}  // namespace occ4d::server
