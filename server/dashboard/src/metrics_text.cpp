// /metrics and /stats.json bodies: pure functions of a stats snapshot, so they are tested without
// a socket.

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

std::string prometheusText(const DashboardStats& s, uint64_t image_updates_total) {
  std::ostringstream os;
  family(os, "occ4d_frames_fused_total", "counter", "Forecast and observation frames fused into the map.");
  os << "occ4d_frames_fused_total " << s.frames_fused_total << '\n';
  family(os, "occ4d_rejected_frames_total", "counter", "Input frames rejected by validation, by reason.");
  for (const auto& [reason, n] : s.rejected_frames_total)
    os << "occ4d_rejected_frames_total{reason=\"" << escapeLabel(reason) << "\"} " << n << '\n';
  family(os, "occ4d_queries_per_second", "gauge", "Queries answered per second, recent rate.");
  os << "occ4d_queries_per_second " << number(s.queries_per_second) << '\n';
  // A summary: quantiles the server computed, plus the _sum and _count Prometheus derives rates from.
  family(os, "occ4d_query_latency_seconds", "summary", "Query latency (receipt to reply).");
  os << "occ4d_query_latency_seconds{quantile=\"0.5\"} " << number(s.query_latency_p50_s) << '\n';
  os << "occ4d_query_latency_seconds{quantile=\"0.99\"} " << number(s.query_latency_p99_s) << '\n';
  os << "occ4d_query_latency_seconds_sum " << number(s.query_latency_sum_s) << '\n';
  os << "occ4d_query_latency_seconds_count " << s.queries_total << '\n';
  family(os, "occ4d_cancelled_requests_total", "counter",
         "Planning requests cancelled by their clients, by when the cancel reached them.");
  os << "occ4d_cancelled_requests_total{when=\"queued\"} " << s.cancelled_queued_total << '\n';
  os << "occ4d_cancelled_requests_total{when=\"running\"} " << s.cancelled_running_total << '\n';
  family(os, "occ4d_layers", "gauge", "Time layers currently in the map.");
  os << "occ4d_layers " << s.layers.size() << '\n';
  family(os, "occ4d_layer_occupied_voxels", "gauge", "Occupied voxels per time layer.");
  for (const LayerInfo& l : s.layers)
    os << "occ4d_layer_occupied_voxels{key=\"" << l.key << "\"} " << l.occupied_voxels << '\n';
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
    layers.push_back({{"key", l.key}, {"t", l.t}, {"occupied_voxels", l.occupied_voxels}});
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
