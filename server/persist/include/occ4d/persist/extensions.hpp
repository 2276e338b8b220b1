#pragma once
// Persistence and failover as server parts (server/daemon/server_extensions.hpp), made and driven
// the same way as the forecaster, the dashboard or ROS 2 output.

#include <memory>

#include "server_extensions.hpp"

namespace occ4d::persist {

/// Nothing when persist.path is empty. Restores the snapshot before the server serves (prepare),
/// snapshots on its own thread while it runs, writes a last snapshot after it stopped (finish).
StatusOr<std::unique_ptr<server::ServerExtension>> makePersistenceExtension(server::Occ4dServer& server);
/// Nothing when failover.id is empty. The reply gate is installed when it is made (before the
/// server starts: a standby never answers), the heartbeats run from start to stop.
StatusOr<std::unique_ptr<server::ServerExtension>> makeFailoverExtension(server::Occ4dServer& server);

}  // namespace occ4d::persist
