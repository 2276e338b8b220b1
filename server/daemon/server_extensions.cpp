#include "server_extensions.hpp"

#include <spdlog/spdlog.h>

#include <fstream>
#include <sstream>

#include "auto_export.hpp"
#include "dashboard_extension.hpp"
#include "forecast_runner.hpp"
#include "occ4d/forecast/learned.hpp"

namespace occ4d::server {

StatusOr<std::unique_ptr<ServerExtensions>> ServerExtensions::create(
    Occ4dServer& server, const std::vector<NamedExtensionFactory>& factories) {
  std::unique_ptr<ServerExtensions> all(new ServerExtensions());
  for (const NamedExtensionFactory& f : factories) {
    StatusOr<std::unique_ptr<ServerExtension>> part = f.make(server);
    if (!part.ok()) return Status::error(f.name + ": " + part.status().message);
    if (*part) all->parts_.push_back({f.name, std::move(part).value()});
  }
  return all;
}

ServerExtensions::~ServerExtensions() { stop(); }

void ServerExtensions::prepare() {
  for (Part& p : parts_) p.part->prepare();
}

Status ServerExtensions::start() {
  for (; started_ < parts_.size(); ++started_) {
    if (const Status st = parts_[started_].part->start(); !st.ok()) {
      const std::string why = parts_[started_].name + ": " + st.message;
      stop();
      return Status::error(why);
    }
  }
  return Status::success();
}

void ServerExtensions::tick() {
  for (size_t i = 0; i < started_; ++i) parts_[i].part->tick();
}

void ServerExtensions::stop() {
  for (; started_ > 0; --started_) parts_[started_ - 1].part->stop();
}

void ServerExtensions::finish() {
  for (auto it = parts_.rbegin(); it != parts_.rend(); ++it) it->part->finish();
}

namespace {

// The forecaster the config names. A learned_model file is read and its network built here, for
// this server only (model/ reads no files; nothing is registered process-wide).
StatusOr<std::unique_ptr<forecast::Forecaster>> configuredForecaster(const ServerConfig& c) {
  const bool learned = c.forecaster == "learned" || c.forecaster == "learned-net";
  if (!learned || c.learned_model.empty()) return forecast::makeForecaster(c.forecaster);
  std::ifstream in(c.learned_model, std::ios::binary);
  if (!in)
    return Status::error("learned_model '" + c.learned_model +
                         "' cannot be read (missing file or no permission)");
  std::ostringstream bytes;
  bytes << in.rdbuf();
  auto made = forecast::makeLearnedForecaster(
      bytes.str(), c.forecaster == "learned" ? forecast::LearnedParams{} : forecast::learnedNetParams());
  if (!made.ok()) return Status::error("learned_model '" + c.learned_model + "': " + made.status().message);
  return made;
}

}  // namespace

StatusOr<std::unique_ptr<ServerExtension>> makeForecastExtension(Occ4dServer& server) {
  const ServerConfig& c = server.config();
  if (c.forecaster == "none") return std::unique_ptr<ServerExtension>();
  auto forecaster = configuredForecaster(c);
  if (!forecaster.ok()) return Status::error("'" + c.forecaster + "': " + forecaster.status().message);
  return std::unique_ptr<ServerExtension>(
      std::make_unique<ForecastRunner>(server, std::move(forecaster).value()));
}

}  // namespace occ4d::server
