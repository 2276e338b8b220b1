#pragma once
// Writing a file so that a reader (octovis, a DDS client fetching the export, the auto-export
// consumer) never sees half of it: write a sibling temporary, then rename over the target.

#include <functional>
#include <optional>
#include <string>

namespace occ4d::exporter::detail {

/// Calls write(tmp_path, error) and renames tmp_path to path on success; removes it on failure.
[[nodiscard]] bool writeAtomically(
    const std::string& path, std::string* error,
    const std::function<bool(const std::string& tmp_path, std::string* error)>& write);

/// resolveExportPath, optionally accepting an existing directory (for retention clean-up).
[[nodiscard]] std::optional<std::string> resolveInside(const std::string& export_dir,
                                                       const std::string& requested, bool allow_directory,
                                                       std::string* error);

inline bool fail(std::string* error, std::string message) {
  if (error) *error = std::move(message);
  return false;
}

}  // namespace occ4d::exporter::detail
