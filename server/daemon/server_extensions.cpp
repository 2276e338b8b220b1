#include "server_extensions.hpp"

#include <spdlog/spdlog.h>

#include "auto_export.hpp"
#include "dashboard_extension.hpp"
#include "forecast_runner.hpp"
#include "ros2_extension.hpp"  // server/ros2

namespace occ4d::server {

ServerExtensions::ServerExtensions(Occ4dServer& server) {
  const ServerConfig& c = server.config();
  if (c.forecaster != "none") {
    auto forecaster = forecast::makeForecaster(c.forecaster);
    if (!forecaster.ok())
      throw std::runtime_error("forecaster '" + c.forecaster + "': " + forecaster.status().message);
    auto r = std::make_unique<ForecastRunner>(server, std::move(forecaster).value());
    forecaster_ = r.get();
    extensions_.push_back(std::move(r));
  }
  if (c.auto_export_period_s > 0) extensions_.push_back(makeAutoExport(server));
  if (c.dashboard_enabled) extensions_.push_back(makeDashboardExtension(server));
  addRos2Extension(server, extensions_);
}

}  // namespace occ4d::server
