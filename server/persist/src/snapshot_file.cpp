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

/// "a FIFO", "a character device", ...: what a path that is not a regular file is.
std::string kindOf(mode_t mode) {
  if (S_ISDIR(mode)) return "a directory";
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISLNK(mode)) return "a symbolic link";
  return "not a regular file";
}

std::string notRegular(const std::string& path, mode_t mode) {
  return "'" + path + "' is " + kindOf(mode) + ", not a regular file";
}

std::string utcStamp() {
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

/// "<path>.<why>-<UTC time>", with "-<n>" when that exists already.
std::string setAsidePath(const std::string& path, const std::string& why) {
  std::string aside = path + "." + why + "-" + utcStamp();
  for (int i = 1; ::access(aside.c_str(), F_OK) == 0; ++i)
    aside = path + "." + why + "-" + utcStamp() + "-" + std::to_string(i);
  return aside;
}

}  // namespace

Status writeFileAtomically(const std::string& path, const std::string& bytes) {
  // Never rename a file over a device, a FIFO or a directory someone named as the path (as
  // root, rename() would put a regular file where /dev/zero was). A symlink at the path is
  // replaced, not followed, by the rename; what it points to decides here.
  struct stat target {};
  if (::stat(path.c_str(), &target) == 0 && !S_ISREG(target.st_mode))
    return Status::error(notRegular(path, target.st_mode) +
                         ": the snapshot is not written over it; point "
                         "persist.path at a regular file");
  const std::string tmp = path + ".tmp";
  // O_EXCL | O_NOFOLLOW: a file or a symlink planted at the temporary's name is never opened,
  // so a link to another file is not written through (issue 30 S1). Such an entry (or one
  // left by a crash) is removed, only the entry itself, and the create tried once more.
  constexpr int kFlags = O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC;
  int fd = ::open(tmp.c_str(), kFlags, 0644);
  if (fd < 0 && errno == EEXIST && ::unlink(tmp.c_str()) == 0) fd = ::open(tmp.c_str(), kFlags, 0644);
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

LoadResult loadSnapshotFile(const std::string& path, Snapshot* snapshot, uint64_t max_bytes) {
  LoadResult result;
  const std::string tmp = path + ".tmp";
  if (::unlink(tmp.c_str()) == 0)
    result.message = "removed '" + tmp + "', a snapshot write cut short by the previous run's end; ";
  auto unreadable = [&](const std::string& why) {
    result.outcome = LoadOutcome::kUnreadable;
    result.message += why + ": starting with an empty map";
    return result;
  };

  // What the path is, before opening it: a FIFO would block open() until a writer came (issue
  // 30 H1), a device like /dev/zero never ends (C4); neither is read.
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) {
      result.outcome = LoadOutcome::kNoFile;
      result.message += "no snapshot at '" + path + "' yet: starting with an empty map";
      return result;
    }
    return unreadable(osError("cannot open snapshot", path));
  }
  if (!S_ISREG(st.st_mode))
    return unreadable("snapshot " + notRegular(path, st.st_mode) +
                      "; not read (point persist.path at a "
                      "regular file)");
  // O_NONBLOCK: should the path have become a FIFO since the stat, open() does not wait.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) return unreadable(osError("cannot open snapshot", path));
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return unreadable("snapshot " + notRegular(path, st.st_mode) +
                      "; not read (point persist.path at a "
                      "regular file)");
  }
  auto tooLarge = [&](const std::string& size) {
    return "snapshot '" + path + "' is " + size +
           " bytes, above persist.max_snapshot_mb = " + std::to_string(max_bytes >> 20) + " MB";
  };
  std::string why_refused;
  std::string bytes;
  if (uint64_t(st.st_size) > max_bytes) {
    why_refused = tooLarge(std::to_string(uint64_t(st.st_size)));
  } else {
    bytes.reserve(size_t(st.st_size));
    char buf[1 << 16];
    for (;;) {
      const ssize_t n = ::read(fd, buf, sizeof(buf));
      if (n < 0) {
        if (errno == EINTR) continue;
        const int saved = errno;
        ::close(fd);
        errno = saved;
        return unreadable(osError("cannot read snapshot", path));
      }
      if (n == 0) break;
      bytes.append(buf, size_t(n));
      if (bytes.size() > max_bytes) {  // it grew while read
        why_refused = tooLarge("more than " + std::to_string(max_bytes));
        bytes.clear();
        break;
      }
    }
  }
  ::close(fd);
  if (!why_refused.empty()) {
    // Kept for inspection (it may be a real snapshot from a larger configuration), never read.
    result.outcome = LoadOutcome::kSetAside;
    result.set_aside_path = setAsidePath(path, "too-large");
    if (::rename(path.c_str(), result.set_aside_path.c_str()) == 0) {
      result.message += why_refused + "; not read, set aside as '" + result.set_aside_path +
                        "'; starting with an empty map (raise persist.max_snapshot_mb and rename it back "
                        "to restore it)";
    } else {
      result.message += why_refused + "; not read, and " +
                        osError("cannot be set aside as", result.set_aside_path) +
                        "; starting with an empty map (the next snapshot replaces it)";
      result.set_aside_path.clear();
    }
    return result;
  }

  StatusOr<Snapshot> decoded = decodeSnapshot(bytes);
  if (decoded.ok()) {
    *snapshot = *std::move(decoded);
    result.outcome = LoadOutcome::kLoaded;
    return result;
  }
  const std::string& why = decoded.status().message;
  result.outcome = LoadOutcome::kSetAside;
  result.set_aside_path = setAsidePath(path, "corrupt");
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

std::string setSnapshotAside(const std::string& path, const std::string& why, const std::string& what) {
  const std::string aside = setAsidePath(path, why);
  if (::rename(path.c_str(), aside.c_str()) == 0)
    return "snapshot '" + path + "' " + what + "; set aside as '" + aside + "'; starting with an empty map";
  return "snapshot '" + path + "' " + what + " and " + osError("cannot be set aside as", aside) +
         "; starting with an empty map (the next snapshot replaces it)";
}

}  // namespace occ4d::persist
