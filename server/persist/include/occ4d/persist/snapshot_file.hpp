#pragma once
// Snapshot files on disk: written atomically, read back with every fault detected.
//
// A write goes to "<path>.tmp", is fsynced, renamed over <path> and the directory fsynced, so at
// any moment (a kill -9 or a power cut included) <path> is either the previous complete snapshot
// or the new complete one. A failed write (a full disk, say) removes the temporary file and
// leaves the previous snapshot in place.

#include <cstdint>
#include <string>

#include "occ4d/model/status.hpp"
#include "occ4d/persist/snapshot.hpp"

namespace occ4d::persist {

/// Writes `bytes` to `path` atomically (see above). Why not (with the OS error) on failure.
/// The temporary is created with O_EXCL | O_NOFOLLOW (an entry planted at its name, a symlink
/// say, is removed, never written through); a path that exists and is not a regular file (a
/// device, a FIFO, a directory) is refused, not replaced.
Status writeFileAtomically(const std::string& path, const std::string& bytes);

/// The default of persist.max_snapshot_mb, in bytes.
inline constexpr uint64_t kDefaultMaxSnapshotBytes = uint64_t(1024) << 20;

enum class LoadOutcome {
  kNoFile,     ///< nothing at the path: a first start
  kLoaded,     ///< *snapshot holds the file's content
  kSetAside,   ///< the file was corrupt or truncated; it was renamed to *set_aside_path
  kUnreadable  ///< the file exists but cannot be read (permissions, I/O error); left where it is
};

struct [[nodiscard]] LoadResult {
  LoadOutcome outcome = LoadOutcome::kNoFile;
  std::string message;         ///< what happened, for the log (names the file and the fault)
  std::string set_aside_path;  ///< for kSetAside
};

/// Reads the snapshot at `path`. A corrupt or truncated file is renamed to
/// "<path>.corrupt-<UTC time>" so that it is kept for inspection but never loaded again; one
/// larger than `max_bytes` is renamed to "<path>.too-large-<UTC time>" unread. A path that is
/// not a regular file (a FIFO, /dev/zero) is neither opened for long nor read (kUnreadable).
/// A stale "<path>.tmp" (a write cut short by a crash) is removed.
LoadResult loadSnapshotFile(const std::string& path, Snapshot* snapshot,
                            uint64_t max_bytes = kDefaultMaxSnapshotBytes);

/// Renames a loaded snapshot that cannot be restored to "<path>.<why>-<UTC time>" (kept, never
/// loaded again); returns the log line: the snapshot `what` (the reason), and where it went.
std::string setSnapshotAside(const std::string& path, const std::string& why, const std::string& what);

}  // namespace occ4d::persist
