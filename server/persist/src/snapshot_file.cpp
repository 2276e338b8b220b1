#include "occ4d/persist/snapshot_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>

namespace occ4d::persist {

namespace {

std::string osError(const std::string& what, const std::string& path) {
  return what + " '" + path + "': " + std::strerror(errno);
}

std::string directoryOf(const std::string& path) {
  const auto slash = path.rfind('/');
  if (slash == std::string::npos) return ".";
  if (slash == 0) return "/";
  return path.substr(0, slash);
}

bool writeAll(int fd, const char* p, size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    p += w;
    n -= size_t(w);
  }
  return true;
}

std::string utcStamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

}  // namespace

Status writeFileAtomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return Status::error(osError("cannot create", tmp));
  auto abandon = [&](const std::string& why) {
    const int saved = errno;
    ::close(fd);
    ::unlink(tmp.c_str());  // a half-written file must not fill the disk or be taken for a snapshot
    errno = saved;
    return Status::error(osError(why, tmp));
  };
  if (!writeAll(fd, bytes.data(), bytes.size())) return abandon("cannot write");
  if (::fsync(fd) != 0) return abandon("cannot fsync");
  if (::close(fd) != 0) {
    Status closed = Status::error(osError("cannot close", tmp));
    ::unlink(tmp.c_str());
    return closed;
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    Status renamed = Status::error(osError("cannot rename to '" + path + "'", tmp));
    ::unlink(tmp.c_str());
    return renamed;
  }
  // The rename is durable only once the directory entry is on disk.
  const std::string dir = directoryOf(path);
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const bool ok = ::fsync(dfd) == 0;
    ::close(dfd);
    if (!ok) return Status::error(osError("cannot fsync directory", dir));
  }
  return Status::success();
}

LoadResult loadSnapshotFile(const std::string& path, Snapshot* snapshot) {
  LoadResult result;
  const std::string tmp = path + ".tmp";
  if (::unlink(tmp.c_str()) == 0)
    result.message = "removed '" + tmp + "', a snapshot write cut short by the previous run's end; ";

  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT) {
      result.outcome = LoadOutcome::kNoFile;
      result.message += "no snapshot at '" + path + "' yet: starting with an empty map";
    } else {
      result.outcome = LoadOutcome::kUnreadable;
      result.message += osError("cannot open snapshot", path) + ": starting with an empty map";
    }
    return result;
  }
  std::string bytes;
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof(buf));
    if (n < 0) {
      if (errno == EINTR) continue;
      result.outcome = LoadOutcome::kUnreadable;
      result.message += osError("cannot read snapshot", path) + ": starting with an empty map";
      ::close(fd);
      return result;
    }
    if (n == 0) break;
    bytes.append(buf, size_t(n));
  }
  ::close(fd);

  StatusOr<Snapshot> decoded = decodeSnapshot(bytes);
  if (decoded.ok()) {
    *snapshot = *std::move(decoded);
    result.outcome = LoadOutcome::kLoaded;
    return result;
  }
  const std::string& why = decoded.status().message;
  result.outcome = LoadOutcome::kSetAside;
  result.set_aside_path = path + ".corrupt-" + utcStamp();
  for (int i = 1; ::access(result.set_aside_path.c_str(), F_OK) == 0; ++i)
    result.set_aside_path = path + ".corrupt-" + utcStamp() + "-" + std::to_string(i);
  if (::rename(path.c_str(), result.set_aside_path.c_str()) == 0) {
    result.message += "snapshot '" + path + "' is corrupt (" + why + "); set aside as '" +
                      result.set_aside_path + "'; starting with an empty map";
  } else {
    result.message += "snapshot '" + path + "' is corrupt (" + why + ") and " +
                      osError("cannot be set aside as", result.set_aside_path) +
                      "; starting with an empty map (the next snapshot replaces it)";
    result.set_aside_path.clear();
  }
  return result;
}

}  // namespace occ4d::persist
