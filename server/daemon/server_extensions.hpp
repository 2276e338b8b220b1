#pragma once
// Parts of the daemon that run beside the request endpoints (the server's own forecaster,
// auto-export, the dashboard, the ROS 2 publisher), each added to the server before it starts and
// ticked by the main loop. The endpoints are registered by registerEndpoints (endpoints.hpp).

#include <memory>
#include <vector>

#include "server.hpp"

namespace occ4d::server {

class ForecastRunner;

class ServerExtension {
 public:
  virtual ~ServerExtension() = default;
  virtual void start() {}
  virtual void tick() {}  ///< called about 5 times a second from the main thread
  virtual void stop() {}
};

class ServerExtensions {
 public:
  explicit ServerExtensions(Occ4dServer& server);
  /// The server's own forecaster (config forecaster), null for "none": rollout needs it.
  ForecastRunner* forecaster() const { return forecaster_; }
  void start() {
    for (auto& e : extensions_) e->start();
  }
  void tick() {
    for (auto& e : extensions_) e->tick();
  }
  void stop() {
    for (auto it = extensions_.rbegin(); it != extensions_.rend(); ++it) (*it)->stop();
  }

 private:
  std::vector<std::unique_ptr<ServerExtension>> extensions_;
  ForecastRunner* forecaster_ = nullptr;
};

}  // namespace occ4d::server
