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

std::optional<std::string> resolveInside(const std::string& export_dir, const std::string& requested,
                                         bool allow_directory, std::string* error) {
  if (export_dir.empty()) return fail(error, "no export directory configured"), std::nullopt;
  if (requested.empty()) return fail(error, "empty file name"), std::nullopt;
  if (requested.find('\0') != std::string::npos)
    return fail(error, "file name contains a NUL byte"), std::nullopt;
  const fs::path rel(requested);
  if (rel.is_absolute() || rel.has_root_name() || rel.has_root_directory())
    return fail(error, "'" + requested + "' is absolute; give a name relative to the export directory"),
           std::nullopt;
  for (const fs::path& part : rel) {
    // Refused outright instead of normalised away: "a/../b" is legal but almost always a probe.
    if (part == "..") return fail(error, "'" + requested + "' contains '..'"), std::nullopt;
  }
  if (rel.filename().empty() || rel.filename() == ".")
    return fail(error, "'" + requested + "' names a directory, not a file"), std::nullopt;

  std::error_code ec;
  const fs::path root = fs::canonical(export_dir, ec);
  if (ec || !fs::is_directory(root))
    return fail(error, "export directory '" + export_dir + "' does not exist or is not a directory"),
           std::nullopt;
  const fs::path target = (root / rel).lexically_normal();
  // weakly_canonical resolves every symlink in the part that exists, so a link inside the export
  // directory pointing elsewhere (or the file itself being such a link) shows up here.
  const fs::path resolved = fs::weakly_canonical(target, ec);
  if (ec) return fail(error, "cannot resolve '" + requested + "': " + ec.message()), std::nullopt;
  if (!isWithin(resolved, root) || resolved == root)
    return fail(error, "'" + requested + "' resolves outside the export directory"), std::nullopt;
  if (!allow_directory && fs::is_directory(resolved, ec))
    return fail(error, "'" + requested + "' is an existing directory"), std::nullopt;
  return resolved.string();
}

}  // namespace detail

std::optional<std::string> resolveExportPath(const std::string& export_dir, const std::string& requested,
                                             std::string* error) {
  return detail::resolveInside(export_dir, requested, false, error);
}

}  // namespace occ4d::exporter
