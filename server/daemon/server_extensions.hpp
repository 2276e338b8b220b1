#pragma once
// Parts of the daemon beyond fusion and queries (forecaster, planner, export, dashboard), each
// added to the server before it starts and ticked by the main loop.

#include <memory>
#include <vector>

#include "server.hpp"

namespace occ4d::server {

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
};

}  // namespace occ4d::server
