// Multi-layer export under the export directory, and the auto-export options' validation.

#include <dirent.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "file_util.hpp"
#include "occ4d/export/export.hpp"

namespace occ4d::exporter {

Status exportLayers(const std::string& export_dir, const std::string& relative_prefix,
                    const std::vector<KeyedLayer>& layers, const std::vector<ExportFormat>& formats,
                    std::vector<std::string>* written) {
  namespace fs = std::filesystem;
  if (written) written->clear();
  if (formats.empty()) return Status::error("no export format given");
  // The export directory is opened once, refusing a symlink in its place, and every directory
  // below it is opened through its parent's descriptor with O_NOFOLLOW: a directory swapped for
  // a link while the export runs (issue 30 S3) is refused, never written through. Files are
  // written through those descriptors (writeAtomically).
  if (export_dir.empty()) return Status::error("no export directory configured");
  const int rootfd = ::open(export_dir.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (rootfd < 0)
    return Status::error("export directory '" + export_dir + "' " +
                         (errno == ELOOP || errno == ENOTDIR
                              ? std::string("is a symbolic link or not a directory")
                              : "cannot be opened: " + std::string(std::strerror(errno))));
  struct Closer {
    std::vector<int> fds;
    ~Closer() {
      for (int fd : fds) ::close(fd);
    }
  } open_fds{{rootfd}};
  // What the descriptor names now: the reported paths are those of the directory written into.
  std::error_code ec;
  const fs::path root = fs::read_symlink(detail::descriptorPath(rootfd), ec);
  if (ec) return Status::error("cannot name the export directory '" + export_dir + "': " + ec.message());
  // "pcd" and "pcd_binary" are one format: write (and report) its file once.
  std::vector<ExportFormat> unique;
  for (ExportFormat f : formats)
    if (std::find(unique.begin(), unique.end(), f) == unique.end()) unique.push_back(f);
  for (const KeyedLayer& layer : layers) {
    for (ExportFormat f : unique) {
      const std::string name = layerFileName(relative_prefix, layer.key, layer.t, f);
      // The name's own checks (absolute, "..", NUL, a link inside pointing out) with their reasons.
      if (auto checked = resolveExportPath(export_dir, name); !checked.ok()) return checked.status();
      const fs::path rel = fs::path(name).lexically_normal();
      int dirfd = rootfd;
      for (const fs::path& part : rel.parent_path()) {
        if (part.empty() || part == ".") continue;
        std::string why;
        dirfd = detail::openDirectoryBelow(dirfd, part.string(), true, &why);
        if (dirfd < 0) return Status::error("cannot export '" + name + "': " + why);
        open_fds.fds.push_back(dirfd);
      }
      const std::string path = detail::descriptorPath(dirfd) + "/" + rel.filename().string();
      if (const Status st = writeLayer(layer.cloud, layer.with_free_space ? &layer.free : nullptr, path, f);
          !st.ok())
        return Status::error("layer " + std::to_string(layer.key) + " as " +
                             std::string(exportFormatName(f)) + ": " + st.message);
      if (written) written->push_back((root / rel).string());
    }
  }
  return Status::success();
}

Status validateAutoExportOptions(const AutoExportOptions& o) {
  if (!(o.period_s >= 1.0 && o.period_s <= 86400.0))
    return Status::error("auto_export.period_s must be in [1, 86400], got " + std::to_string(o.period_s));
  if (o.formats.empty()) return Status::error("auto_export.formats is empty");
  for (const std::string& f : o.formats)
    if (!exportFormatFromName(f))
      return Status::error(
          "auto_export.formats: unknown format '" + f +
          "' (pcd, pcd_ascii, pcd_binary, pcd_binary_compressed, ply, ply_ascii, ply_binary, bt, ot)");
  if (o.frame != "world" && o.frame != "ego")
    return Status::error("auto_export.frame must be 'world' or 'ego', got '" + o.frame + "'");
  if (o.keep_last < 0) return Status::error("auto_export.keep_last must be >= 0");
  const std::filesystem::path sub(o.subdir);
  if (sub.is_absolute()) return Status::error("auto_export.subdir must be relative to the export directory");
  for (const auto& part : sub)
    if (part == "..") return Status::error("auto_export.subdir must not contain '..'");
  return Status::success();
}

StatusOr<int> pruneOldExports(const std::string& export_dir, const std::string& subdir, int keep_last) {
  namespace fs = std::filesystem;
  if (keep_last < 0) return Status::error("keep_last must be >= 0");
  if (keep_last == 0) return 0;
  const auto dir = detail::resolveInside(export_dir, subdir, true);
  if (!dir.ok()) return dir.status();
  // Listed and removed through descriptors opened with O_NOFOLLOW from the export directory
  // down (as exportLayers writes): a directory swapped for a link meanwhile is refused, never
  // listed or emptied through the link.
  const int rootfd = ::open(export_dir.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (rootfd < 0)
    return Status::error("export directory '" + export_dir + "' cannot be opened without following a link");
  std::vector<int> fds{rootfd};
  struct Closer {
    std::vector<int>& fds;
    ~Closer() {
      for (int fd : fds) ::close(fd);
    }
  } closer{fds};
  int dirfd = rootfd;
  for (const fs::path& part : fs::path(subdir).lexically_normal()) {
    if (part.empty() || part == ".") continue;
    std::string why;
    const int next = ::openat(dirfd, part.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (next < 0) {
      if (errno == ENOENT) return 0;  // nothing exported yet
      return Status::error("cannot open '" + subdir +
                           "' below the export directory without following a link: " + std::strerror(errno));
    }
    fds.push_back(next);
    dirfd = next;
  }
  std::vector<std::string> entries;
  const int listfd = ::dup(dirfd);
  DIR* d = listfd >= 0 ? ::fdopendir(listfd) : nullptr;
  if (!d) {
    if (listfd >= 0) ::close(listfd);
    return Status::error("cannot list '" + *dir + "': " + std::strerror(errno));
  }
  while (const dirent* e = ::readdir(d))
    if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) entries.push_back(e->d_name);
  ::closedir(d);
  std::sort(entries.begin(), entries.end());
  int removed = 0;
  for (size_t i = 0; i + size_t(keep_last) < entries.size(); ++i) {
    // A planted link is removed, not its target.
    if (!detail::removeBelow(dirfd, entries[i].c_str()))
      return Status::error("cannot remove '" + (fs::path(*dir) / entries[i]).string() +
                           "': " + std::strerror(errno));
    ++removed;
  }
  return removed;
}

}  // namespace occ4d::exporter
