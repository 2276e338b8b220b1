#pragma once
// Auto-export (config auto_export_period_s > 0): every period all layers as binary PCD under
// export_dir/auto/<UTC stamp>/, keeping the newest 10 runs; written on its own thread.

#include <memory>

#include "server.hpp"
#include "server_extensions.hpp"

namespace occ4d::server {

/// Nothing when auto_export_period_s is 0.
StatusOr<std::unique_ptr<ServerExtension>> makeAutoExport(Occ4dServer& server);

}  // namespace occ4d::server
