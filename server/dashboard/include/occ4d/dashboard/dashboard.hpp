#pragma once
// A live dashboard inside the server: one HTML page with the current layers' BEV images (updated
// as frames arrive) and the server's statistics, /stats.json for scripts, and /metrics in the
// Prometheus text exposition format (version 0.0.4) for scraping.
//
// Off by default, loopback by default: the page has no authentication, so binding anything but
// 127.0.0.1 / ::1 exposes the map to the network (the options say so; the server should log it).
//
// Thread-safe: the server's ingest thread calls setStats / setLayerImage while the HTTP threads
// serve; images are shared immutable buffers, so a slow client never blocks the ingest thread.

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"

namespace occ4d::dashboard {

struct DashboardOptions {
  bool enabled = false;
  std::string bind = "127.0.0.1";
  /// 0 = let the OS pick a free port (tests); see Dashboard::port().
  int port = 8090;
  /// How often the page polls /stats.json (ms).
  int refresh_ms = 500;
  std::string title = "occ4d";
};

/// Port 0..65535, bind address not empty, refresh 50..60000 ms.
Status validateDashboardOptions(const DashboardOptions& options);
/// True for 127.0.0.0/8, ::1 and "localhost".
bool isLoopbackAddress(const std::string& bind);

struct LayerInfo {
  int64_t key = 0;  ///< layer key k = round(t / Δ)
  double t = 0;     ///< layer time (s, absolute)
  uint64_t occupied_voxels = 0;
  /// key minus the present layer's key: +3 is three layers ahead of the present, -1 the layer
  /// before it. Stable while time advances (the key of "the present" grows), so /metrics labels by it.
  int64_t offset = 0;
};

/// A latency summary the server computed: quantiles over its recent samples, sum and count over
/// all of them (a Prometheus summary).
struct LatencySummary {
  double p50_s = 0;
  double p99_s = 0;
  double sum_s = 0;
  uint64_t count = 0;
};

/// A snapshot of the server's statistics; the server fills it, the dashboard only shows it.
struct DashboardStats {
  uint64_t frames_fused_total = 0;
  /// Rejected input frames by reason ("bad_grid", "stale", ...): Prometheus label values.
  std::map<std::string, uint64_t> rejected_frames_total;
  uint64_t queries_total = 0;
  double queries_per_second = 0;  ///< the server's own recent rate
  double query_latency_p50_s = 0;
  double query_latency_p99_s = 0;
  double query_latency_sum_s = 0;  ///< total over queries_total, for the summary's _sum
  /// Planning requests answered as cancelled by their clients: dropped from the queue, or while running.
  uint64_t cancelled_queued_total = 0;
  uint64_t cancelled_running_total = 0;
  std::vector<LayerInfo> layers;
  double uptime_s = 0;
  /// Time to fuse one forecast frame into the map (the fusion itself, not its wait in the inbox).
  LatencySummary fusion_latency;
  /// Planning requests, receipt to reply, by request type ("plan", "check", "rollout").
  std::map<std::string, LatencySummary> plan_latency;
  /// Requests answered with a refusal, by reason ("bad_request", "not_ready", "server_error"),
  /// and requests dropped unanswered ("bad_client_id": no reply partition can carry an answer).
  std::map<std::string, uint64_t> refused_requests_total;
  /// Failover heartbeats ignored, by reason ("not_member", "wrong_priority").
  std::map<std::string, uint64_t> failover_heartbeats_ignored_total;
  /// When the server last fused a forecast frame (its steady clock); empty before the first.
  std::optional<std::chrono::steady_clock::time_point> newest_fused_at;
};

/// /metrics body for `stats` (plus the dashboard's own image counter); `now` is the scrape time
/// occ4d_data_age_seconds is measured at.
std::string prometheusText(const DashboardStats& stats, uint64_t image_updates_total,
                           std::chrono::steady_clock::time_point now = std::chrono::steady_clock::now());
/// /stats.json body; `image_versions` maps layer key -> image version (for the page's polling).
std::string statsJson(const DashboardStats& stats,
                      const std::map<int64_t, std::pair<double, uint64_t>>& images);
/// The page served at "/".
std::string dashboardHtml(const DashboardOptions& options);

class Dashboard {
 public:
  explicit Dashboard(DashboardOptions options);
  ~Dashboard();
  Dashboard(const Dashboard&) = delete;
  Dashboard& operator=(const Dashboard&) = delete;

  /// Binds and starts serving on a background thread. With enabled = false it does nothing and
  /// succeeds. Fails with a message if the options are invalid or the bind fails (port in use,
  /// address not local).
  Status start();
  /// Stops serving and joins the thread; safe to call twice or without start().
  void stop();
  bool running() const;
  /// The bound port (the OS's choice when options.port was 0); -1 before start().
  int port() const;

  void setStats(const DashboardStats& stats);
  /// Replaces the image of layer `key` (PNG bytes, e.g. occ4d::render::encodePng(renderBev(...))).
  void setLayerImage(int64_t key, double t, std::vector<unsigned char> png);
  /// Drops a layer the map evicted.
  void removeLayer(int64_t key);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace occ4d::dashboard
