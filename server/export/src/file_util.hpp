#pragma once
// Writing a file so that a reader (octovis, a DDS client fetching the export, the auto-export
// consumer) never sees half of it: write a sibling temporary, then rename over the target.

#include <functional>
#include <string>

#include "occ4d/model/status.hpp"

namespace occ4d::exporter::detail {

/// Calls write(tmp_path) and renames tmp_path to path on success; removes it on failure.
/// tmp_path lies in a fresh mode-0700 directory with a random name beside `path`, made and
/// opened through the descriptor of path's parent (opened once) and named to the writer through
/// its own descriptor, so no one can predict it, plant a link there, or redirect it by swapping
/// a directory for a link; the directory is removed afterwards.
Status writeAtomically(const std::string& path,
                       const std::function<Status(const std::string& tmp_path)>& write);

/// "/proc/self/fd/<fd>": a path that names the directory `fd` was opened on, whatever is at its
/// old path now.
std::string descriptorPath(int fd);

/// openat(dirfd, name, O_DIRECTORY | O_NOFOLLOW), made first (0755) if missing and `create`;
/// -1 and `why` when it is a symlink, not a directory, or cannot be opened.
int openDirectoryBelow(int dirfd, const std::string& name, bool create, std::string* why);

/// Removes entry `name` of directory `dirfd`: a file, a symlink (the link itself, never what it
/// points to) or a directory with everything in it, descending through O_NOFOLLOW descriptors.
/// False with errno set on failure; a missing entry counts as removed.
bool removeBelow(int dirfd, const char* name);

/// resolveExportPath, optionally accepting an existing directory (for retention clean-up).
StatusOr<std::string> resolveInside(const std::string& export_dir, const std::string& requested,
                                    bool allow_directory);

}  // namespace occ4d::exporter::detail
