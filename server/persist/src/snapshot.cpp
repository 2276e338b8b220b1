#include "occ4d/persist/snapshot.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>

#include "occ4d/model/fusion.hpp"

namespace occ4d::persist {

namespace {

constexpr char kMagic[8] = {'O', 'C', 'C', '4', 'D', 'S', 'N', 'P'};
constexpr size_t kHeaderBytes = 8 + 4 + 4 + 8 + 4 + 4;
// A string or list longer than this is taken as corruption rather than allocated.
constexpr uint64_t kMaxStringBytes = 1 << 20;

static_assert(sizeof(float) == 4 && sizeof(double) == 8, "snapshot format assumes IEEE 754 sizes");

class Writer {
 public:
  explicit Writer(std::string* out) : out_(out) {}
  template <typename T>
  void put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    out_->append(b, sizeof(T));
  }
  void putString(const std::string& s) {
    put<uint32_t>(uint32_t(s.size()));
    out_->append(s);
  }
  void putBytes(const void* p, size_t n) { out_->append(static_cast<const char*>(p), n); }

 private:
  std::string* out_;
};

/// Bounds-checked reading: every get fails (and stays failed) past the end.
class Reader {
 public:
  Reader(const char* p, size_t n) : p_(p), end_(p + n) {}
  template <typename T>
  bool get(T* v) {
    if (size_t(end_ - p_) < sizeof(T)) return fail("ends inside a field");
    std::memcpy(v, p_, sizeof(T));
    p_ += sizeof(T);
    return true;
  }
  bool getString(std::string* s) {
    uint32_t n = 0;
    if (!get(&n)) return false;
    if (n > kMaxStringBytes || size_t(end_ - p_) < n) return fail("a string runs past the end");
    s->assign(p_, n);
    p_ += n;
    return true;
  }
  bool getBytes(void* dst, size_t n) {
    if (size_t(end_ - p_) < n) return fail("a block runs past the end");
    std::memcpy(dst, p_, n);
    p_ += n;
    return true;
  }
  /// A count of items of at least `min_item_bytes` each that must fit in what is left.
  bool getCount(uint32_t* n, size_t min_item_bytes) {
    if (!get(n)) return false;
    if (uint64_t(*n) * min_item_bytes > uint64_t(end_ - p_)) return fail("a count exceeds the bytes left");
    return true;
  }
  bool atEnd() const { return p_ == end_; }
  bool fail(const char* why) {
    if (error_.empty()) error_ = why;
    p_ = end_;
    return false;
  }
  const std::string& error() const { return error_; }

 private:
  const char* p_;
  const char* end_;
  std::string error_;
};

constexpr size_t kVoxelBytes = 4 + 1 + 4 + 12;

void putFrame(Writer& w, const ForecastFrame& f) {
  w.putString(f.source_id);
  w.put<uint64_t>(f.sequence);
  w.put<double>(f.stamp);
  w.put<double>(f.dt);
  const Eigen::Matrix4d m = f.T_world_ego.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) w.put<double>(m(r, c));
  for (int i = 0; i < 3; ++i) w.put<float>(f.grid.origin[i]);
  for (int i = 0; i < 3; ++i) w.put<float>(f.grid.voxel_size[i]);
  for (int i = 0; i < 3; ++i) w.put<int32_t>(f.grid.dims[i]);
  w.put<uint32_t>(uint32_t(f.steps.size()));
  for (const ForecastStep& s : f.steps) {
    w.put<uint32_t>(s.j);
    w.put<float>(s.occupancy.free_probability);
    w.put<uint32_t>(uint32_t(s.occupancy.observed_mask.size()));
    w.putBytes(s.occupancy.observed_mask.data(), s.occupancy.observed_mask.size());
    w.put<uint32_t>(uint32_t(s.occupancy.voxels.size()));
    for (const VoxelReport& v : s.occupancy.voxels) {
      w.put<uint32_t>(v.index);
      w.put<uint8_t>(v.cls);
      w.put<float>(v.probability);
      w.put<float>(v.flow.x());
      w.put<float>(v.flow.y());
      w.put<float>(v.flow.z());
    }
  }
}

bool getFrame(Reader& r, ForecastFrame* f) {
  if (!r.getString(&f->source_id) || !r.get(&f->sequence) || !r.get(&f->stamp) || !r.get(&f->dt))
    return false;
  Eigen::Matrix4d m;
  for (int row = 0; row < 4; ++row)
    for (int c = 0; c < 4; ++c)
      if (!r.get(&m(row, c))) return false;
  f->T_world_ego.matrix() = m;
  for (int i = 0; i < 3; ++i)
    if (!r.get(&f->grid.origin[i])) return false;
  for (int i = 0; i < 3; ++i)
    if (!r.get(&f->grid.voxel_size[i])) return false;
  for (int i = 0; i < 3; ++i)
    if (!r.get(&f->grid.dims[i])) return false;
  uint32_t n_steps = 0;
  if (!r.getCount(&n_steps, 16)) return false;
  f->steps.resize(n_steps);
  for (ForecastStep& s : f->steps) {
    uint32_t mask_bytes = 0, n_voxels = 0;
    if (!r.get(&s.j) || !r.get(&s.occupancy.free_probability) || !r.getCount(&mask_bytes, 1)) return false;
    s.occupancy.observed_mask.resize(mask_bytes);
    if (!r.getBytes(s.occupancy.observed_mask.data(), mask_bytes)) return false;
    if (!r.getCount(&n_voxels, kVoxelBytes)) return false;
    s.occupancy.voxels.resize(n_voxels);
    for (VoxelReport& v : s.occupancy.voxels) {
      float fx = 0, fy = 0, fz = 0;
      if (!r.get(&v.index) || !r.get(&v.cls) || !r.get(&v.probability) || !r.get(&fx) || !r.get(&fy) ||
          !r.get(&fz))
        return false;
      v.flow = {fx, fy, fz};
    }
  }
  return true;
}

}  // namespace

double lastLayerTime(const ForecastFrame& frame, double layer_dt) {
  uint32_t j_max = 0;
  for (const ForecastStep& s : frame.steps) j_max = std::max(j_max, s.j);
  return double(layerKey(frame.stamp + double(j_max) * frame.dt, layer_dt)) * layer_dt;
}

std::string encodeSnapshot(const Snapshot& snapshot) {
  size_t payload_guess = 256;
  for (const auto& f : snapshot.frames) payload_guess += 256 + f->totalVoxels() * kVoxelBytes;
  std::string out;
  out.reserve(kHeaderBytes + payload_guess);
  out.resize(kHeaderBytes);  // filled once the payload's size and checksum are known
  Writer w(&out);
  w.put<double>(snapshot.written_unix_s);
  w.put<double>(snapshot.map_resolution);
  w.put<double>(snapshot.map_layer_dt);
  w.put<uint32_t>(uint32_t(snapshot.counters.size()));
  for (const auto& [name, value] : snapshot.counters) {
    w.putString(name);
    w.put<uint64_t>(value);
  }
  w.put<uint32_t>(uint32_t(snapshot.source_stamps.size()));
  for (const auto& [source, stamp] : snapshot.source_stamps) {
    w.putString(source);
    w.put<double>(stamp);
  }
  w.put<uint32_t>(uint32_t(snapshot.frames.size()));
  for (size_t i = 0; i < snapshot.frames.size(); ++i) {
    w.put<uint8_t>(i < snapshot.moved_present.size() ? snapshot.moved_present[i] : uint8_t(1));
    putFrame(w, *snapshot.frames[i]);
  }

  const uint64_t payload_bytes = out.size() - kHeaderBytes;
  const uint32_t payload_crc = crc32(out.data() + kHeaderBytes, payload_bytes);
  std::string header;
  Writer h(&header);
  h.putBytes(kMagic, sizeof(kMagic));
  h.put<uint32_t>(kSnapshotFormatVersion);
  h.put<uint32_t>(0);
  h.put<uint64_t>(payload_bytes);
  h.put<uint32_t>(payload_crc);
  h.put<uint32_t>(crc32(header.data(), header.size()));
  std::memcpy(out.data(), header.data(), kHeaderBytes);
  return out;
}

StatusOr<Snapshot> decodeSnapshot(const std::string& bytes) {
  auto fault = [](std::string why) { return Status::error(std::move(why)); };
  if (bytes.size() < kHeaderBytes)
    return fault("truncated: " + std::to_string(bytes.size()) + " bytes, shorter than the " +
                 std::to_string(kHeaderBytes) + "-byte header");
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0)
    return fault("not an occ4d snapshot (bad magic)");
  Reader h(bytes.data() + sizeof(kMagic), kHeaderBytes - sizeof(kMagic));
  uint32_t version = 0, flags = 0, payload_crc = 0, header_crc = 0;
  uint64_t payload_bytes = 0;
  h.get(&version);
  h.get(&flags);
  h.get(&payload_bytes);
  h.get(&payload_crc);
  h.get(&header_crc);
  if (crc32(bytes.data(), kHeaderBytes - 4) != header_crc) return fault("header checksum mismatch");
  if (version != kSnapshotFormatVersion && version != 1)
    return fault("format version " + std::to_string(version) + ", this server reads versions 1 to " +
                 std::to_string(kSnapshotFormatVersion));
  if (bytes.size() - kHeaderBytes != payload_bytes)
    return fault((bytes.size() - kHeaderBytes < payload_bytes ? "truncated: " : "trailing bytes: ") +
                 std::to_string(bytes.size() - kHeaderBytes) + " payload bytes, the header says " +
                 std::to_string(payload_bytes));
  if (crc32(bytes.data() + kHeaderBytes, payload_bytes) != payload_crc)
    return fault("payload checksum mismatch");

  Reader r(bytes.data() + kHeaderBytes, payload_bytes);
  Snapshot s;
  uint32_t n = 0;
  if (!r.get(&s.written_unix_s)) return fault("payload: " + r.error());
  if (version >= 2 && !(r.get(&s.map_resolution) && r.get(&s.map_layer_dt)))
    return fault("map settings: " + r.error());
  if (!r.getCount(&n, 12)) return fault("payload: " + r.error());
  for (uint32_t i = 0; i < n; ++i) {
    std::pair<std::string, uint64_t> c;
    if (!r.getString(&c.first) || !r.get(&c.second)) return fault("counters: " + r.error());
    s.counters.push_back(std::move(c));
  }
  if (!r.getCount(&n, 12)) return fault("source stamps: " + r.error());
  for (uint32_t i = 0; i < n; ++i) {
    std::string source;
    double stamp = 0;
    if (!r.getString(&source) || !r.get(&stamp)) return fault("source stamps: " + r.error());
    s.source_stamps[source] = stamp;
  }
  if (!r.getCount(&n, 100)) return fault("frames: " + r.error());
  for (uint32_t i = 0; i < n; ++i) {
    auto f = std::make_shared<ForecastFrame>();
    uint8_t moved = 1;
    if (version >= 2 && !r.get(&moved)) return fault("frame " + std::to_string(i) + ": " + r.error());
    if (moved > 1)
      return fault("frame " + std::to_string(i) + ": its present byte is " + std::to_string(moved));
    if (version >= 2) s.moved_present.push_back(moved);
    if (!getFrame(r, f.get())) return fault("frame " + std::to_string(i) + ": " + r.error());
    s.frames.push_back(std::move(f));
  }
  if (!r.atEnd()) return fault("bytes left after the last frame");
  return s;
}

}  // namespace occ4d::persist
