#include "frame_inbox.hpp"

#include <dds/ddsi/ddsi_serdata.h>

#include <algorithm>
#include <cstring>

namespace occ4d::server {

namespace {

/// Dropped-frame traces kept beyond this are counted without their source (a flood of tiny
/// frames must not grow the queue of traces).
constexpr size_t kMaxTraces = 4096;

uint64_t readUnsigned(const unsigned char* p, size_t bytes, bool little_endian) {
  uint64_t v = 0;
  for (size_t i = 0; i < bytes; ++i) v |= uint64_t(p[little_endian ? i : bytes - 1 - i]) << (8 * i);
  return v;
}

/// The source id and sequence number of a ForecastFrame or ObservationFrame sample (both begin
/// with `string source_id; uint64 seq;`), from its CDR: a 4-byte encapsulation header, then the
/// string (u32 length with the NUL, bytes), then seq aligned to 8 (XCDR1) or 4 (XCDR2) from the
/// start of the data. False when it cannot be read (a source id longer than the limit, say).
bool readSourceAndSequence(const ddsi_serdata* data, std::string* source, uint64_t* seq) {
  unsigned char b[4 + 4 + 257 + 8 + 8];
  const size_t size = ddsi_serdata_size(data);
  if (size < 16) return false;
  const size_t n = std::min(sizeof b, size);
  ddsi_serdata_to_ser(data, 0, n, b);
  const bool little_endian = (b[1] & 1) != 0;
  const bool xcdr2 = b[1] >= 6;
  const uint64_t length = readUnsigned(b + 4, 4, little_endian);
  if (length == 0 || 8 + length > n) return false;
  const size_t align = xcdr2 ? 4 : 8;
  const size_t at = 4 + (4 + size_t(length) + align - 1) / align * align;
  if (at + 8 > n) return false;
  source->assign(reinterpret_cast<const char*>(b + 8), size_t(length) - 1);
  *seq = readUnsigned(b + at, 8, little_endian);
  return true;
}

}  // namespace

FrameInbox::~FrameInbox() {
  for (Entry& e : entries_)
    if (e.data) ddsi_serdata_unref(e.data);
}

void FrameInbox::attach(dds_entity_t reader, dds_entity_t wake) {
  wake_.store(wake, std::memory_order_release);
  dds_listener_t* listener = dds_create_listener(this);
  dds_lset_data_available(listener, &FrameInbox::onDataAvailable);
  dds_set_listener(reader, listener);
  dds_delete_listener(listener);
}

void FrameInbox::onDataAvailable(dds_entity_t reader, void* arg) {
  auto* inbox = static_cast<FrameInbox*>(arg);
  const dds_entity_t wake = inbox->wake_.load(std::memory_order_acquire);
  constexpr uint32_t kBatch = 16;
  ddsi_serdata* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  for (;;) {
    const int n = dds_takecdr(reader, samples, kBatch, infos, DDS_ANY_STATE);
    if (n <= 0) break;
    for (int i = 0; i < n; ++i) {
      if (infos[i].valid_data)
        inbox->push(samples[i]);
      else
        ddsi_serdata_unref(samples[i]);
    }
  }
  dds_set_guardcondition(wake, true);
}

void FrameInbox::push(ddsi_serdata* data) {
  const uint64_t size = ddsi_serdata_size(data);
  std::lock_guard lock(mutex_);
  while (frames_ > 0 && (frames_ + 1 > max_frames_ || bytes_ + size > max_bytes_)) dropOldestLocked();
  Entry e;
  e.data = data;
  e.arrived = std::chrono::steady_clock::now();
  entries_.push_back(std::move(e));
  ++frames_;
  bytes_ += size;
}

void FrameInbox::dropOldestLocked() {
  const auto oldest = std::find_if(entries_.begin(), entries_.end(), [](const Entry& e) { return e.data; });
  Entry& e = *oldest;
  bytes_ -= ddsi_serdata_size(e.data);
  --frames_;
  ++dropped_;
  const bool traced =
      entries_.size() - frames_ <= kMaxTraces && readSourceAndSequence(e.data, &e.source, &e.seq);
  ddsi_serdata_unref(e.data);
  e.data = nullptr;
  e.identified = traced;
  if (!traced) entries_.erase(oldest);  // counted all the same
}

std::deque<FrameInbox::Entry> FrameInbox::take(size_t max_frames) {
  std::lock_guard lock(mutex_);
  std::deque<Entry> out;
  size_t frames = 0;
  while (!entries_.empty() && (frames < max_frames || !entries_.front().data)) {
    Entry& e = entries_.front();
    if (e.data) {
      ++frames;
      --frames_;
      bytes_ -= ddsi_serdata_size(e.data);
    }
    out.push_back(std::move(e));
    entries_.pop_front();
  }
  return out;
}

bool decodeInto(ddsi_serdata* data, void* sample) {
  const bool ok = ddsi_serdata_to_sample(data, sample, nullptr, nullptr);
  ddsi_serdata_unref(data);
  return ok;
}

uint64_t FrameInbox::dropped() const {
  std::lock_guard lock(mutex_);
  return dropped_;
}

}  // namespace occ4d::server
