#include "auto_export.hpp"

#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <thread>

#include "export_shared.hpp"
#include "occ4d/export/export.hpp"

namespace occ4d::server {

namespace {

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

  Status start() override {
    next_ = std::chrono::steady_clock::now() + period_;
    spdlog::info("auto-export every {} s to {}/auto/", server_.config().auto_export_period_s,
                 server_.config().export_dir);
    return Status::success();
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
    if (const auto root = exportRoot(server_.config().export_dir); !root.ok()) {
      spdlog::warn("auto-export: {}", root.status().message);
      return;
    }
    std::vector<std::string> written;
    const std::string prefix = "auto/" + utcStamp() + "/";
    if (const Status st = exporter::exportLayers(server_.config().export_dir, prefix, layers,
                                                 {exporter::ExportFormat::kPcdBinary}, &written);
        !st.ok()) {
      spdlog::warn("auto-export to {}: {}", prefix, st.message);
      return;
    }
    const StatusOr<int> removed = exporter::pruneOldExports(server_.config().export_dir, "auto", 10);
    if (!removed.ok()) spdlog::warn("auto-export retention: {}", removed.status().message);
    spdlog::debug("auto-export: {} files under {}{}", written.size(), server_.config().export_dir,
                  "/" + prefix);
  }

  Occ4dServer& server_;
  std::chrono::steady_clock::duration period_;
  std::chrono::steady_clock::time_point next_;
  std::atomic<bool> busy_{false};
  std::thread worker_;
};

}  // namespace

StatusOr<std::unique_ptr<ServerExtension>> makeAutoExport(Occ4dServer& server) {
  if (server.config().auto_export_period_s <= 0) return std::unique_ptr<ServerExtension>();
  return std::unique_ptr<ServerExtension>(std::make_unique<AutoExport>(server));
}

}  // namespace occ4d::server
