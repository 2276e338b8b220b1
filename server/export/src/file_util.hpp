#pragma once
// Writing a file so that a reader (octovis, a DDS client fetching the export, the auto-export
// consumer) never sees half of it: write a sibling temporary, then rename over the target.

#include <functional>
#include <string>

#include "occ4d/model/status.hpp"

namespace occ4d::exporter::detail {

/// Calls write(tmp_path) and renames tmp_path to path on success; removes it on failure.
/// tmp_path lies in a fresh mode-0700 directory with a random name beside `path` (mkdtemp),
/// so no one else can predict it or plant a link there; the directory is removed afterwards.
Status writeAtomically(const std::string& path,
                       const std::function<Status(const std::string& tmp_path)>& write);

/// resolveExportPath, optionally accepting an existing directory (for retention clean-up).
StatusOr<std::string> resolveInside(const std::string& export_dir, const std::string& requested,
                                    bool allow_directory);

}  // namespace occ4d::exporter::detail
