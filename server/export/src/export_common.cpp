// Format names, validation, frame changes and dispatch: the parts of export that need no PCL or
// OctoMap headers.

#include <dirent.h>
#include <fcntl.h>
#include <stdlib.h>
#include <sys/random.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>
#include <vector>

#include "file_util.hpp"
#include "occ4d/export/export.hpp"
#include "occ4d/model/classes.hpp"

namespace occ4d::exporter {

namespace detail {

std::string descriptorPath(int fd) { return "/proc/self/fd/" + std::to_string(fd); }

int openDirectoryBelow(int dirfd, const std::string& name, bool create, std::string* why) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    const int fd = ::openat(dirfd, name.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (fd >= 0) return fd;
    if (errno == ENOENT && create && attempt == 0) {
      if (::mkdirat(dirfd, name.c_str(), 0755) == 0 || errno == EEXIST) continue;
    }
    if (errno == ELOOP || errno == ENOTDIR)
      *why =
          "'" + name + "' is a symbolic link or not a directory (refused: nothing is written through links)";
    else
      *why = "cannot open directory '" + name + "': " + std::strerror(errno);
    return -1;
  }
  *why = "cannot open directory '" + name + "': " + std::strerror(errno);
  return -1;
}

namespace {
/// 16 random hex digits (getrandom): a temporary name nobody can predict.
std::string randomHex() {
  unsigned char bytes[8];
  if (::getrandom(bytes, sizeof bytes, 0) != ssize_t(sizeof bytes)) {
    const auto t = std::chrono::steady_clock::now().time_since_epoch().count();
    std::memcpy(bytes, &t, sizeof bytes);
  }
  char hex[17];
  for (size_t i = 0; i < sizeof bytes; ++i) std::snprintf(hex + 2 * i, 3, "%02x", bytes[i]);
  return hex;
}

bool removeBelowAtDepth(int dirfd, const char* name, int depth) {
  if (::unlinkat(dirfd, name, 0) == 0) return true;
  if (errno != EISDIR && errno != EPERM) return errno == ENOENT;
  if (depth > 64) return false;
  const int sub = ::openat(dirfd, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (sub < 0) return false;
  if (DIR* d = ::fdopendir(sub)) {  // owns `sub` from here
    std::vector<std::string> names;
    while (const dirent* e = ::readdir(d))
      if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) names.push_back(e->d_name);
    bool ok = true;
    for (const std::string& n : names) ok = removeBelowAtDepth(::dirfd(d), n.c_str(), depth + 1) && ok;
    ::closedir(d);
    if (!ok) return false;
  } else {
    ::close(sub);
    return false;
  }
  return ::unlinkat(dirfd, name, AT_REMOVEDIR) == 0 || errno == ENOENT;
}
}  // namespace

bool removeBelow(int dirfd, const char* name) { return removeBelowAtDepth(dirfd, name, 0); }

Status writeAtomically(const std::string& path, const std::function<Status(const std::string&)>& write) {
  namespace fs = std::filesystem;
  if (path.empty()) return Status::error("empty output path");
  const fs::path target(path);
  const std::string file = target.filename().string();
  if (file.empty() || file == "." || file == "..") return Status::error("'" + path + "' names no file");
  // PCL and OctoMap open the file by name (following links, no O_EXCL), so the temporary is
  // not made beside the target under a name others can predict (issue 30 S2: ".tmp.<pid>.<n>"
  // and a link planted there was written through). It goes into a fresh directory of its own,
  // with a random name and mode 0700, made and opened through the parent's descriptor (opened
  // once here); the writer is given the path through that directory's descriptor
  // (/proc/self/fd/N/<file>), and the rename goes from descriptor to descriptor. A directory
  // swapped for a symlink meanwhile (issue 30 S3) changes none of them. Same parent, so the
  // rename cannot cross file systems; one directory per call, so two exports of the same name
  // at once (auto-export and a DDS request) do not share it.
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const int parentfd = ::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (parentfd < 0) return Status::error("directory '" + parent.string() + "' does not exist");
  std::string name;
  int made = -1;
  for (int attempt = 0; attempt < 8 && made != 0; ++attempt) {
    name = "." + file + ".tmp-" + randomHex();
    made = ::mkdirat(parentfd, name.c_str(), 0700);
    if (made != 0 && errno != EEXIST) break;
  }
  if (made != 0) {
    const std::string why = std::strerror(errno);
    ::close(parentfd);
    return Status::error("cannot create a temporary directory beside '" + path + "': " + why);
  }
  const int dirfd = ::openat(parentfd, name.c_str(), O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
  if (dirfd < 0) {
    const std::string why = std::strerror(errno);
    ::unlinkat(parentfd, name.c_str(), AT_REMOVEDIR);
    ::close(parentfd);
    return Status::error("cannot open the temporary directory beside '" + path + "': " + why);
  }
  Status result = write(descriptorPath(dirfd) + "/" + file);
  if (result.ok() && ::renameat(dirfd, file.c_str(), parentfd, file.c_str()) != 0)
    result = Status::error("cannot rename onto '" + path + "': " + std::strerror(errno));
  removeBelow(parentfd, name.c_str());  // the private directory and what the writer left in it
  ::close(dirfd);
  ::close(parentfd);
  return result;
}

}  // namespace detail

std::optional<ExportFormat> exportFormatFromName(std::string_view name) {
  if (name == "pcd" || name == "pcd_binary") return ExportFormat::kPcdBinary;
  if (name == "pcd_ascii") return ExportFormat::kPcdAscii;
  if (name == "pcd_binary_compressed") return ExportFormat::kPcdBinaryCompressed;
  if (name == "ply" || name == "ply_binary") return ExportFormat::kPlyBinary;
  if (name == "ply_ascii") return ExportFormat::kPlyAscii;
  if (name == "bt") return ExportFormat::kBt;
  if (name == "ot") return ExportFormat::kOt;
  return std::nullopt;
}

std::string_view exportFormatName(ExportFormat f) {
  switch (f) {
    case ExportFormat::kPcdAscii:
      return "pcd_ascii";
    case ExportFormat::kPcdBinary:
      return "pcd_binary";
    case ExportFormat::kPcdBinaryCompressed:
      return "pcd_binary_compressed";
    case ExportFormat::kPlyAscii:
      return "ply_ascii";
    case ExportFormat::kPlyBinary:
      return "ply_binary";
    case ExportFormat::kBt:
      return "bt";
    case ExportFormat::kOt:
      return "ot";
  }
  return "invalid";
}

std::string_view exportFormatExtension(ExportFormat f) {
  switch (f) {
    case ExportFormat::kPcdAscii:
    case ExportFormat::kPcdBinary:
    case ExportFormat::kPcdBinaryCompressed:
      return ".pcd";
    case ExportFormat::kPlyAscii:
    case ExportFormat::kPlyBinary:
      return ".ply";
    case ExportFormat::kBt:
      return ".bt";
    case ExportFormat::kOt:
      return ".ot";
  }
  return "";
}

Status validateCloud(const LayerCloud& cloud) {
  if (!(cloud.resolution > 0) || !std::isfinite(cloud.resolution))
    return Status::error("resolution must be a finite number > 0, got " + std::to_string(cloud.resolution));
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const LayerPoint& p = cloud.points[i];
    const auto where = [&] { return "point " + std::to_string(i) + ": "; };
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      return Status::error(where() + "non-finite position");
    if (!std::isfinite(p.flow_x) || !std::isfinite(p.flow_y) || !std::isfinite(p.flow_z))
      return Status::error(where() + "non-finite flow");
    if (!std::isfinite(p.t)) return Status::error(where() + "non-finite time");
    if (!(p.probability >= 0.f && p.probability <= 1.f))
      return Status::error(where() + "probability " + std::to_string(p.probability) + " outside [0,1]");
    if (!isKnownClass(p.label))
      return Status::error(where() + "label " + std::to_string(int(p.label)) +
                           " is not a nuScenes-Occupancy class (0..16)");
  }
  return Status::success();
}

LayerCloud transformCloud(const LayerCloud& cloud, const Eigen::Isometry3d& T_target_source,
                          const std::string& target_frame) {
  LayerCloud out;
  out.resolution = cloud.resolution;
  out.frame = target_frame;
  out.points.reserve(cloud.points.size());
  const Eigen::Matrix3d R = T_target_source.linear();
  for (const LayerPoint& p : cloud.points) {
    LayerPoint q = p;
    const Eigen::Vector3d pos = T_target_source * Eigen::Vector3d(p.x, p.y, p.z);
    // Flow is a displacement, so it turns with the frame but does not move with it.
    const Eigen::Vector3d flow = R * Eigen::Vector3d(p.flow_x, p.flow_y, p.flow_z);
    q.x = float(pos.x());
    q.y = float(pos.y());
    q.z = float(pos.z());
    q.flow_x = float(flow.x());
    q.flow_y = float(flow.y());
    q.flow_z = float(flow.z());
    out.points.push_back(q);
  }
  return out;
}

Status writeLayer(const LayerCloud& cloud, const std::string& path, ExportFormat format) {
  return writeLayer(cloud, nullptr, path, format);
}

Status writeLayer(const LayerCloud& cloud, const LayerCloud* free, const std::string& path,
                  ExportFormat format) {
  switch (format) {
    case ExportFormat::kPcdAscii:
      return writePcd(cloud, path, PcdEncoding::kAscii);
    case ExportFormat::kPcdBinary:
      return writePcd(cloud, path, PcdEncoding::kBinary);
    case ExportFormat::kPcdBinaryCompressed:
      return writePcd(cloud, path, PcdEncoding::kBinaryCompressed);
    case ExportFormat::kPlyAscii:
      return writePly(cloud, path, PlyEncoding::kAscii);
    case ExportFormat::kPlyBinary:
      return writePly(cloud, path, PlyEncoding::kBinary);
    case ExportFormat::kBt:
      return free ? writeBt(cloud, *free, path) : writeBt(cloud, path);
    case ExportFormat::kOt:
      return free ? writeOt(cloud, *free, path) : writeOt(cloud, path);
  }
  return Status::error("unknown export format");
}

StatusOr<std::string> encodeLayer(const LayerCloud& cloud, const LayerCloud* free, ExportFormat format) {
  namespace fs = std::filesystem;
  switch (format) {
    case ExportFormat::kPcdAscii:
      return encodePcd(cloud, PcdEncoding::kAscii);
    case ExportFormat::kPcdBinary:
      return encodePcd(cloud, PcdEncoding::kBinary);
    case ExportFormat::kPcdBinaryCompressed:
      return encodePcd(cloud, PcdEncoding::kBinaryCompressed);
    default:
      break;
  }
  // PCL's PLY writer and OctoMap's writers write files only: the file is written in a fresh
  // private directory (mkdtemp, mode 0700: nobody can plant a link there) and read back, so the
  // bytes are exactly what an export to a file holds.
  std::string dir = (fs::temp_directory_path() / "occ4d-encode-XXXXXX").string();
  if (::mkdtemp(dir.data()) == nullptr)
    return Status::error("cannot create a temporary directory in " + fs::temp_directory_path().string() +
                         ": " + std::strerror(errno));
  const std::string path = (fs::path(dir) / ("layer" + std::string(exportFormatExtension(format)))).string();
  StatusOr<std::string> bytes = Status::error("cannot read back the encoded layer");
  if (Status st = writeLayer(cloud, free, path, format); !st.ok()) {
    bytes = st;
  } else if (std::ifstream in(path, std::ios::binary); in) {
    bytes = std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  std::error_code ec;
  fs::remove_all(dir, ec);
  return bytes;
}

std::string layerFileName(const std::string& prefix, long long layer_key, double t, ExportFormat f) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "layer_%+lld_t%.3fs", layer_key, t);
  // Encodings share an extension, so all but the default (binary) one name themselves: one
  // request for pcd_ascii,pcd_binary,pcd_binary_compressed writes three files, not one thrice.
  const char* encoding = "";
  switch (f) {
    case ExportFormat::kPcdAscii:
    case ExportFormat::kPlyAscii:
      encoding = "_ascii";
      break;
    case ExportFormat::kPcdBinaryCompressed:
      encoding = "_binary_compressed";
      break;
    default:
      break;
  }
  return prefix + buf + encoding + std::string(exportFormatExtension(f));
}

}  // namespace occ4d::exporter
