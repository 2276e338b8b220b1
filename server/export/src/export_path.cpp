// resolveExportPath: a DDS client names the file it wants; the server must never write outside
// its export directory, whatever the name says (absolute paths, "..", symlinks planted inside).

#include <filesystem>
#include <system_error>

#include "file_util.hpp"
#include "occ4d/export/export.hpp"

namespace occ4d::exporter {

namespace {
namespace fs = std::filesystem;

// True if `p` equals `root` or lies below it; both must be absolute and normalised.
bool isWithin(const fs::path& p, const fs::path& root) {
  auto r = root.begin();
  auto q = p.begin();
  for (; r != root.end(); ++r, ++q) {
    if (r->empty()) continue;  // trailing separator of the root
    if (q == p.end() || *q != *r) return false;
  }
  return true;
}
}  // namespace

namespace detail {

StatusOr<std::string> resolveInside(const std::string& export_dir, const std::string& requested,
                                    bool allow_directory) {
  if (export_dir.empty()) return Status::error("no export directory configured");
  if (requested.empty()) return Status::error("empty file name");
  if (requested.find('\0') != std::string::npos) return Status::error("file name contains a NUL byte");
  const fs::path rel(requested);
  if (rel.is_absolute() || rel.has_root_name() || rel.has_root_directory())
    return Status::error("'" + requested + "' is absolute; give a name relative to the export directory");
  for (const fs::path& part : rel) {
    // Refused outright instead of normalised away: "a/../b" is legal but almost always a probe.
    if (part == "..") return Status::error("'" + requested + "' contains '..'");
  }
  if (rel.filename().empty() || rel.filename() == ".")
    return Status::error("'" + requested + "' names a directory, not a file");

  std::error_code ec;
  const fs::path root = fs::canonical(export_dir, ec);
  if (ec || !fs::is_directory(root))
    return Status::error("export directory '" + export_dir + "' does not exist or is not a directory");
  const fs::path target = (root / rel).lexically_normal();
  // weakly_canonical resolves every symlink in the part that exists, so a link inside the export
  // directory pointing elsewhere (or the file itself being such a link) shows up here.
  const fs::path resolved = fs::weakly_canonical(target, ec);
  if (ec) return Status::error("cannot resolve '" + requested + "': " + ec.message());
  if (!isWithin(resolved, root) || resolved == root)
    return Status::error("'" + requested + "' resolves outside the export directory");
  if (!allow_directory && fs::is_directory(resolved, ec))
    return Status::error("'" + requested + "' is an existing directory");
  return resolved.string();
}

}  // namespace detail

StatusOr<std::string> resolveExportPath(const std::string& export_dir, const std::string& requested) {
  return detail::resolveInside(export_dir, requested, false);
}

}  // namespace occ4d::exporter
