#include "server_extensions.hpp"

namespace occ4d::server {

ServerExtensions::ServerExtensions(Occ4dServer& server) {
  (void)server;
  // Extensions register here as they are built (forecaster runner, planner, export, dashboard).
}

}  // namespace occ4d::server
