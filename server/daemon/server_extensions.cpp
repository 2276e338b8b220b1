#include "server_extensions.hpp"

#include <spdlog/spdlog.h>

#include "endpoints.hpp"
#include "export_extension.hpp"
#include "forecast_runner.hpp"
#include "ros2_extension.hpp"  // server/ros2

namespace occ4d::server {

ServerExtensions::ServerExtensions(Occ4dServer& server) {
  const ServerConfig& c = server.config();
  ForecastRunner* runner = nullptr;
  if (c.forecaster != "none") {
    std::string error;
    auto forecaster = forecast::makeForecaster(c.forecaster, &error);
    if (!forecaster) throw std::runtime_error("forecaster '" + c.forecaster + "': " + error);
    auto r = std::make_unique<ForecastRunner>(server, std::move(forecaster));
    runner = r.get();
    extensions_.push_back(std::move(r));
  }
  registerPlanEndpoints(server, runner);
  addExportExtensions(server, extensions_);
  addRos2Extension(server, extensions_);
}

}  // namespace occ4d::server
