#pragma once
// A server snapshot: what a restarted occ4d-server needs to answer as it did before.
//
// The map is a deterministic function of the forecast frames fused into it, in order, and of
// the config: a layer holds only what the frames that touched it put there. So a snapshot holds
// the accepted frames whose layers are still inside retention (every frame from the oldest one
// that still touches a kept layer on, in fusion order), each source's last accepted stamp (so
// frames older than it stay refused after a restart) and the counters; a restart re-fuses the
// frames. This keeps the file independent of the map's internal layer layout, and a frame read
// back is validated again like any frame from the wire before it is fused.
//
// File layout (little-endian):
//   header  "OCC4DSNP" | u32 format version | u32 flags (0) | u64 payload bytes | u32 payload CRC-32
//           | u32 CRC-32 of the 28 bytes before it
//   payload f64 written (Unix s) | f64 map.resolution | f64 map.layer_dt | counters (u32 n, then
//           name + u64) | source stamps (u32 n, then name + f64) | frames (u32 n, then each frame:
//           u8 1 if it moved the map's present, source, sequence, stamp, dt, 4x4 pose, grid, steps
//           with free probability, observed mask and voxels)
// Version 1 (still read) had neither the map's settings nor the per-frame byte.
// Any mismatch (magic, version, sizes, either checksum, a field that runs past the end, trailing
// bytes) makes the whole file corrupt: nothing of it is used.

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "occ4d/model/frame.hpp"
#include "occ4d/model/status.hpp"

namespace occ4d::persist {

inline constexpr uint32_t kSnapshotFormatVersion = 2;

struct Snapshot {
  double written_unix_s = 0.0;
  /// The map settings the layers were built with (a map of other settings cannot be rebuilt
  /// from the frames the same); 0 in a version-1 file, which did not say.
  double map_resolution = 0.0;
  double map_layer_dt = 0.0;
  /// Named counters (frames_fused, queries_served, rejected.<reason>, ...): names, not positions,
  /// so a server with more or fewer counters still reads the ones it knows.
  std::vector<std::pair<std::string, uint64_t>> counters;
  std::map<std::string, double> source_stamps;
  /// In fusion order. Shared: the recorder and the snapshot writer hold the same frames.
  std::vector<std::shared_ptr<const ForecastFrame>> frames;
  /// Per frame: 1 if it moved the map's present (the clock source's, server::FrameClock), 0 if it
  /// followed it. Empty (a version-1 file, or no frames): every frame moved it.
  std::vector<uint8_t> moved_present;
};

/// The whole file (header and payload) for `snapshot`.
std::string encodeSnapshot(const Snapshot& snapshot);
/// Parses a whole file; why not (naming the first fault) when it is not a valid snapshot.
StatusOr<Snapshot> decodeSnapshot(const std::string& bytes);

/// CRC-32 (IEEE 802.3, as zlib's crc32) of `size` bytes, continuing from `crc`.
uint32_t crc32(const void* data, size_t size, uint32_t crc = 0);

/// Time of the last layer a frame's steps fall into (s): stamp + j_max * dt, to the layer grid.
double lastLayerTime(const ForecastFrame& frame, double layer_dt);

}  // namespace occ4d::persist
