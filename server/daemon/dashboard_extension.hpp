#pragma once
// The HTTP dashboard (config dashboard.enabled): statistics, Prometheus /metrics and a BEV image
// of each current and future layer, refreshed from the main loop's ticks (server/dashboard
// serves them).

#include <memory>

#include "server.hpp"
#include "server_extensions.hpp"

namespace occ4d::server {

/// Nothing unless dashboard.enabled. Its start fails (and stops the daemon) when it cannot listen.
StatusOr<std::unique_ptr<ServerExtension>> makeDashboardExtension(Occ4dServer& server);

}  // namespace occ4d::server
