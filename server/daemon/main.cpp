// occ4d-server: fuses forecast frames into OctoMap time layers and answers occupancy, flow and
// planning requests over Cyclone DDS. Stops cleanly on SIGINT / SIGTERM.

#include <malloc.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <iostream>

#include "auto_export.hpp"
#include "dashboard_extension.hpp"
#include "endpoints.hpp"
#include "forecast_runner.hpp"
#include "occ4d/persist/extensions.hpp"
#include "ros2_extension.hpp"
#include "server.hpp"
#include "server_extensions.hpp"

namespace {

// The optional parts, in start order (stopped in reverse): persistence restores the map before
// anything serves; failover comes last, so that it leaves its group before the others stop.
const std::vector<occ4d::server::NamedExtensionFactory>& serverParts() {
  using namespace occ4d::server;
  static const std::vector<NamedExtensionFactory> parts = {
      {"persistence", occ4d::persist::makePersistenceExtension},
      {"forecaster", makeForecastExtension},
      {"auto-export", makeAutoExport},
      {"dashboard", makeDashboardExtension},
      {"ros2", makeRos2Extension},
      {"failover", occ4d::persist::makeFailoverExtension},
  };
  return parts;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace occ4d::server;
  CLI::App app{
      "occ4d-server: 4D occupancy forecasts in OctoMap time layers, queried over Cyclone DDS.\n"
      "Every config key can be set in YAML (--config) and overridden with --set key=value."};
  std::string config_path, log_level;
  std::vector<std::string> overrides;
  int domain = -1;
  bool print_config = false, config_reference = false;
  app.add_option("-c,--config", config_path, "YAML config file")->check(CLI::ExistingFile);
  app.add_option("-d,--domain", domain, "DDS domain id (overrides domain_id)")->check(CLI::Range(0, 232));
  app.add_option("-s,--set", overrides, "override a config key, e.g. --set map.resolution=0.5 (repeatable)");
  app.add_option("-l,--log-level", log_level, "trace, debug, info, warn or error (overrides log_level)");
  app.add_flag("--print-config", print_config, "print the effective config as YAML and exit");
  app.add_flag("--config-reference", config_reference,
               "print every config key with its default (Markdown) and exit");
  app.set_version_flag("--version", "occ4d-server " OCC4D_VERSION);
  CLI11_PARSE(app, argc, argv);

  if (config_reference) {
    std::cout << configReferenceMarkdown();
    return 0;
  }
  ServerConfig config;
  if (!config_path.empty()) {
    if (const occ4d::Status st = loadConfigFile(config_path, &config); !st.ok()) {
      std::cerr << "occ4d-server: " << st.message << "\n";
      return 2;
    }
  }
  for (const auto& o : overrides)
    if (const occ4d::Status st = applyOverride(o, &config); !st.ok()) {
      std::cerr << "occ4d-server: --set " << o << ": " << st.message << "\n";
      return 2;
    }
  if (domain >= 0) config.domain_id = domain;
  if (!log_level.empty()) config.log_level = log_level;
  if (const occ4d::Status st = config.isValid(); !st.ok()) {
    std::cerr << "occ4d-server: invalid config: " << st.message << "\n";
    return 2;
  }
  if (print_config) {
    std::cout << dumpConfig(config);
    return 0;
  }
  spdlog::set_level(spdlog::level::from_str(config.log_level));
  spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%^%l%$] %v");

  // Signals are taken synchronously by the main thread; every other thread inherits the mask.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  Occ4dServer server(config);
  auto made = ServerExtensions::create(server, serverParts());
  if (!made.ok()) {
    std::cerr << "occ4d-server: " << made.status().message << "\n";
    return 2;
  }
  ServerExtensions& extensions = **made;
  registerEndpoints(server, extensions.find<ForecastRunner>());
  extensions.prepare();
  occ4d::Status started = server.start();
  if (started.ok()) started = extensions.start();
  if (!started.ok()) {
    spdlog::error("cannot start: {}", started.message);
    return 1;
  }
  std::cout << "occ4d-server ready on domain " << config.domain_id << std::endl;

  const double period = config.status_log_period_s;
  auto last_log = std::chrono::steady_clock::now();
  auto last_trim = last_log;
  for (;;) {
    timespec timeout{0, 200 * 1000 * 1000};
    const int sig = sigtimedwait(&stop_signals, nullptr, &timeout);
    if (sig == SIGINT || sig == SIGTERM) {
      spdlog::info("received {}, shutting down", sig == SIGINT ? "SIGINT" : "SIGTERM");
      break;
    }
    extensions.tick();
    const auto now = std::chrono::steady_clock::now();
    // Fusion and queries free large buffers on several threads; glibc keeps the freed pages of
    // each thread's arena, so RSS crept up (+12.6 % in a 30-minute soak). The free pages are
    // handed back every few seconds (how long that takes is logged at debug level).
    if (now - last_trim >= std::chrono::seconds(5)) {
      last_trim = now;
      malloc_trim(0);
      spdlog::debug(
          "malloc_trim took {:.2f} ms",
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - now).count());
    }
    if (period > 0 && std::chrono::duration<double>(now - last_log).count() >= period) {
      last_log = now;
      auto& st = server.stats();
      spdlog::info(
          "status: {} frames fused, {} rejected, {} observations, {} queries (p50 {:.3f} ms, p99 {:.3f} ms), "
          "newest stamp {:.2f}, {} layers",
          st.frames_fused.load(), st.totalRejected(), st.observations_received.load(),
          st.queries_served.load(), st.query_ms.percentile(0.5), st.query_ms.percentile(0.99),
          server.map().newestStamp(), server.map().layers().size());
    }
  }
  extensions.stop();
  server.stop();
  extensions.finish();  // after ingest stopped: persistence's last snapshot has every fused frame
  return 0;
}
