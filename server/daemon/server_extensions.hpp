#pragma once
// The optional parts of the daemon -- the server's own forecaster, persistence, failover,
// auto-export, the dashboard, ROS 2 output -- all plug in one way: a factory reads the server's
// config and makes the part (nothing when the config leaves it off, or why it cannot run), and
// ServerExtensions drives every part through one lifecycle. main.cpp lists the factories; a part
// that fails stops the daemon with its reason. The endpoints are registered by
// registerEndpoints (endpoints.hpp).

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"
#include "server.hpp"

namespace occ4d::server {

class ServerExtension {
 public:
  virtual ~ServerExtension() = default;
  /// Before the server starts serving (persistence restores its snapshot into the map here).
  virtual void prepare() {}
  /// After the server started. An error stops the daemon with it (failover's heartbeat topic).
  virtual Status start() { return Status::success(); }
  virtual void tick() {}  ///< called about 5 times a second from the main thread
  /// Before the server stops, last part first.
  virtual void stop() {}
  /// After the server stopped, when nothing is fused any more (persistence's last snapshot).
  virtual void finish() {}
};

/// Makes one part for this server's config: nullptr when the config leaves it off, or why it
/// cannot run.
using ExtensionFactory = std::function<StatusOr<std::unique_ptr<ServerExtension>>(Occ4dServer&)>;
struct NamedExtensionFactory {
  std::string name;  ///< in the error when the part cannot be made or started
  ExtensionFactory make;
};

class ServerExtensions {
 public:
  /// Makes every part in order; the first failure, prefixed with its part's name.
  static StatusOr<std::unique_ptr<ServerExtensions>> create(
      Occ4dServer& server, const std::vector<NamedExtensionFactory>& factories);
  ~ServerExtensions();

  /// The part of type T, or null (the endpoints' rollout needs the forecaster).
  template <typename T>
  T* find() const {
    for (const Part& p : parts_)
      if (auto* t = dynamic_cast<T*>(p.part.get())) return t;
    return nullptr;
  }
  void prepare();
  /// Starts the parts in order; on an error the ones started are stopped again.
  Status start();
  void tick();
  void stop();
  void finish();

 private:
  struct Part {
    std::string name;
    std::unique_ptr<ServerExtension> part;
  };
  ServerExtensions() = default;
  std::vector<Part> parts_;
  size_t started_ = 0;
};

/// The server's own forecaster for observations (config forecaster; a learned_model file is
/// read here, when the server is built). Auto-export and the dashboard: auto_export.hpp,
/// dashboard_extension.hpp; ROS 2: server/ros2; persistence and failover: server/persist.
StatusOr<std::unique_ptr<ServerExtension>> makeForecastExtension(Occ4dServer& server);

}  // namespace occ4d::server
