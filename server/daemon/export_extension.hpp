#pragma once
// Export, render and dashboard parts of the daemon:
//  - the export endpoint (layers written under config().export_dir as PCD/PLY/.bt/.ot, or PCD
//    bytes streamed back) and the render endpoint (BEV PNG, strip PNG, GIF), both on the
//    planning pool;
//  - AutoExport (config().auto_export_period_s > 0): every period all layers as binary PCD under
//    export_dir/auto/<UTC stamp>/, keeping the newest 10 runs;
//  - the HTTP dashboard (config().dashboard_enabled): statistics, /metrics, one BEV per layer.

#include <memory>
#include <vector>

#include "server.hpp"
#include "server_extensions.hpp"

namespace occ4d::server {

void addExportExtensions(Occ4dServer& server, std::vector<std::unique_ptr<ServerExtension>>& extensions);

}  // namespace occ4d::server
