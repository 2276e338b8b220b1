// /metrics and /stats.json bodies: pure functions of a stats snapshot, so they are tested without
// a socket.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>

#include "occ4d/dashboard/dashboard.hpp"

namespace occ4d::dashboard {

namespace {

// Prometheus text format: label values escape backslash, double quote and line feed.
std::string escapeLabel(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\')
      out += "\\\\";
    else if (c == '"')
      out += "\\\"";
    else if (c == '\n')
      out += "\\n";
    else
      out += c;
  }
  return out;
}

std::string number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

void family(std::ostringstream& os, const char* name, const char* type, const char* help) {
  os << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
}

}  // namespace

std::string prometheusText(const DashboardStats& s, uint64_t image_updates_total,
                           std::chrono::steady_clock::time_point now) {
  std::ostringstream os;
  family(os, "occ4d_frames_fused_total", "counter", "Forecast and observation frames fused into the map.");
  os << "occ4d_frames_fused_total " << s.frames_fused_total << '\n';
  family(os, "occ4d_rejected_frames_total", "counter", "Input frames rejected by validation, by reason.");
  for (const auto& [reason, n] : s.rejected_frames_total)
    os << "occ4d_rejected_frames_total{reason=\"" << escapeLabel(reason) << "\"} " << n << '\n';
  family(os, "occ4d_refused_requests_total", "counter",
         "Requests refused, by reason: answered bad_request, not_ready or server_error, or dropped "
         "unanswered (bad_client_id).");
  for (const auto& [reason, n] : s.refused_requests_total)
    os << "occ4d_refused_requests_total{reason=\"" << escapeLabel(reason) << "\"} " << n << '\n';
  family(os, "occ4d_failover_heartbeats_ignored_total", "counter",
         "Failover heartbeats ignored, by reason: not_member (an id not in failover.members) or "
         "wrong_priority (another priority than failover.members gives the id).");
  for (const auto& [reason, n] : s.failover_heartbeats_ignored_total)
    os << "occ4d_failover_heartbeats_ignored_total{reason=\"" << escapeLabel(reason) << "\"} " << n << '\n';
  family(os, "occ4d_queries_total", "counter",
         "Occupancy, box and flow queries answered (refused ones too).");
  os << "occ4d_queries_total " << s.queries_total << '\n';
  // Summaries: quantiles the server computed over its recent samples, plus the _sum and _count
  // Prometheus derives rates and means from.
  auto summary = [&os](const std::string& name, const std::string& labels, const LatencySummary& l) {
    const std::string sep = labels.empty() ? "" : ",";
    os << name << '{' << labels << sep << "quantile=\"0.5\"} " << number(l.p50_s) << '\n';
    os << name << '{' << labels << sep << "quantile=\"0.99\"} " << number(l.p99_s) << '\n';
    const std::string braced = labels.empty() ? "" : "{" + labels + "}";
    os << name << "_sum" << braced << ' ' << number(l.sum_s) << '\n';
    os << name << "_count" << braced << ' ' << l.count << '\n';
  };
  family(os, "occ4d_query_latency_seconds", "summary", "Query latency (receipt to reply).");
  summary("occ4d_query_latency_seconds", "",
          {s.query_latency_p50_s, s.query_latency_p99_s, s.query_latency_sum_s, s.queries_total});
  family(os, "occ4d_fusion_latency_seconds", "summary",
         "Time to fuse one forecast frame into the map (the fusion itself, not the frame's wait before it).");
  summary("occ4d_fusion_latency_seconds", "", s.fusion_latency);
  family(os, "occ4d_plan_latency_seconds", "summary",
         "Planning request latency (receipt to reply, queue wait included), by request type.");
  for (const auto& [request, l] : s.plan_latency)
    summary("occ4d_plan_latency_seconds", "request=\"" + escapeLabel(request) + "\"", l);
  family(os, "occ4d_data_age_seconds", "gauge",
         "Seconds since the server last fused a forecast frame (its monotonic clock, at scrape time; "
         "not the frames' own stamps). Absent before the first frame.");
  if (s.newest_fused_at)
    os << "occ4d_data_age_seconds "
       << number(std::max(0.0, std::chrono::duration<double>(now - *s.newest_fused_at).count())) << '\n';
  family(os, "occ4d_cancelled_requests_total", "counter",
         "Planning requests cancelled by their clients, by when the cancel reached them.");
  os << "occ4d_cancelled_requests_total{when=\"queued\"} " << s.cancelled_queued_total << '\n';
  os << "occ4d_cancelled_requests_total{when=\"running\"} " << s.cancelled_running_total << '\n';
  family(os, "occ4d_layers", "gauge", "Time layers currently in the map.");
  os << "occ4d_layers " << s.layers.size() << '\n';
  family(os, "occ4d_layer_occupied_voxels", "gauge",
         "Occupied voxels per time layer, by offset from the present layer (\"+0\" the present, \"+3\" "
         "three layers ahead, \"-1\" the one before); key is the layer's absolute key, which grows as "
         "time advances.");
  for (const LayerInfo& l : s.layers) {
    char offset[24];
    std::snprintf(offset, sizeof offset, "%+lld", static_cast<long long>(l.offset));
    os << "occ4d_layer_occupied_voxels{offset=\"" << offset << "\",key=\"" << l.key << "\"} "
       << l.occupied_voxels << '\n';
  }
  family(os, "occ4d_uptime_seconds", "gauge", "Seconds since the server started.");
  os << "occ4d_uptime_seconds " << number(s.uptime_s) << '\n';
  family(os, "occ4d_dashboard_image_updates_total", "counter", "Layer images handed to the dashboard.");
  os << "occ4d_dashboard_image_updates_total " << image_updates_total << '\n';
  return os.str();
}

std::string statsJson(const DashboardStats& s, const std::map<int64_t, std::pair<double, uint64_t>>& images) {
  nlohmann::json j;
  j["frames_fused_total"] = s.frames_fused_total;
  j["rejected_frames_total"] = s.rejected_frames_total;
  j["queries_total"] = s.queries_total;
  j["queries_per_second"] = s.queries_per_second;
  j["query_latency_p50_ms"] = s.query_latency_p50_s * 1e3;
  j["query_latency_p99_ms"] = s.query_latency_p99_s * 1e3;
  j["cancelled_queued_total"] = s.cancelled_queued_total;
  j["cancelled_running_total"] = s.cancelled_running_total;
  j["uptime_s"] = s.uptime_s;
  nlohmann::json layers = nlohmann::json::array();
  for (const LayerInfo& l : s.layers)
    layers.push_back(
        {{"key", l.key}, {"offset", l.offset}, {"t", l.t}, {"occupied_voxels", l.occupied_voxels}});
  j["layers"] = layers;
  // Images are listed separately: a layer may have stats before its first render and vice versa.
  nlohmann::json imgs = nlohmann::json::array();
  for (const auto& [key, tv] : images)
    imgs.push_back({{"key", key},
                    {"t", tv.first},
                    {"version", tv.second},
                    {"url", "/layer/" + std::to_string(key) + ".png?v=" + std::to_string(tv.second)}});
  j["images"] = imgs;
  return j.dump();
}

}  // namespace occ4d::dashboard
