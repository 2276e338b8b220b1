#include "dashboard_extension.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <map>
#include <set>
#include <string>

#include "occ4d/dashboard/dashboard.hpp"
#include "occ4d/model/fusion.hpp"
#include "occ4d/render/render.hpp"

namespace occ4d::server {

namespace {

dashboard::LatencySummary summary(const LatencyWindow& w) {
  return {w.percentile(0.5) / 1000.0, w.percentile(0.99) / 1000.0, w.sum() / 1000.0, w.count()};
}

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

  Status start() override {
    const ServerConfig& c = server_.config();
    if (!dashboard::isLoopbackAddress(c.dashboard_bind))
      spdlog::warn(
          "dashboard bound to {} (not loopback): the page has no authentication and shows the map to "
          "anyone who can reach port {}",
          c.dashboard_bind, c.dashboard_port);
    if (const Status st = dashboard_.start(); !st.ok())
      return Status::error("cannot serve on " + c.dashboard_bind + ":" + std::to_string(c.dashboard_port) +
                           ": " + st.message);
    spdlog::info("dashboard on http://{}:{}/ (metrics at /metrics)", c.dashboard_bind, dashboard_.port());
    last_tick_ = std::chrono::steady_clock::now();
    last_queries_ = server_.stats().queries_served.load();
    return Status::success();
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
    s.fusion_latency = summary(st.fuse_ms);
    s.plan_latency["plan"] = summary(st.plan_request_ms);
    s.plan_latency["check"] = summary(st.check_request_ms);
    s.plan_latency["rollout"] = summary(st.rollout_request_ms);
    for (const ReplyStatus r :
         {ReplyStatus::kBadRequest, ReplyStatus::kNotReady, ReplyStatus::kServerError}) {
      std::string name(replyStatusName(r));
      std::replace(name.begin(), name.end(), ' ', '_');  // "bad request" -> "bad_request"
      s.refused_requests_total[name] = st.replies[size_t(r)].load();
    }
    s.refused_requests_total["bad_client_id"] = st.bad_client_ids.load();
    s.refused_requests_total["no_reader"] = st.no_reader.load();
    for (size_t r = 0; r < size_t(IgnoredHeartbeat::kCount); ++r)
      s.failover_heartbeats_ignored_total[ignoredHeartbeatName(IgnoredHeartbeat(r))] =
          st.heartbeats_ignored[r].load();
    if (const int64_t ns = st.newest_fused_ns.load(); ns >= 0)
      s.newest_fused_at = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(ns));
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
      dashboard::LayerInfo info{l.key, l.t, occupied_[l.key], l.key - newest};
      // Every layer counted is drawn (issue 28): the present and future ones again whenever the
      // map changed, past ones once more after they became past (fusion writes from a frame's
      // stamp on, so a past layer is settled; its last image may predate the frame that made it past).
      if (!server_.map().empty()) {
        shown.insert(l.key);
        const bool past = l.key < newest;
        if (!images_.count(l.key) || (map_changed && !(past && settled_.count(l.key)))) {
          const LayerCloud cloud = server_.map().layerCloud(l.key, true, 0.0f);
          occupied_[l.key] = cloud.points.size();
          if (past) settled_.insert(l.key);
          const StatusOr<cv::Mat> img = render::renderBev(cloud, render_options_);
          if (!img.ok()) {
            spdlog::warn("dashboard: layer {} not rendered: {}", l.key, img.status().message);
          } else {
            dashboard_.setLayerImage(l.key, l.t, render::encodePng(*img));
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
      settled_.erase(*it);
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
  std::set<int64_t> settled_;  ///< past layers rendered since they became past
  std::map<int64_t, uint64_t> occupied_;
};

}  // namespace

StatusOr<std::unique_ptr<ServerExtension>> makeDashboardExtension(Occ4dServer& server) {
  if (!server.config().dashboard_enabled) return std::unique_ptr<ServerExtension>();
  return std::unique_ptr<ServerExtension>(std::make_unique<DashboardExtension>(server));
}

}  // namespace occ4d::server
