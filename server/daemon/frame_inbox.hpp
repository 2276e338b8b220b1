#pragma once
// The frame readers' inbox. A DDS reader keeps its last 8 samples (all writers share one history:
// the frame topics have no key), and Cyclone overwrites an untaken sample silently: 400 frames
// from 400 sources at once left 19 fused and 381 gone, with no gap in any source's sequence
// numbers to show it (issue 30 W4). So a listener takes each sample off the reader as Cyclone
// stores it, on the delivering thread, in its serialized form (no decoding there: the ingest
// thread decodes), into this bounded queue. When the queue is full the oldest waiting frame is
// dropped and counted, its source and sequence number kept (read from the CDR header) so that the
// ingest thread does not count it a second time as a gap in that source's sequence numbers.

#include <dds/dds.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <stdexcept>
#include <string>

struct ddsi_serdata;

namespace occ4d::server {

/// Decodes a serialized sample of the topic type `Sample` (its IDL descriptor `desc`), releases
/// the serialized form, and hands the C struct to `use` (valid during the call only).
template <typename Sample, typename Use>
void decodeSample(ddsi_serdata* data, const dds_topic_descriptor_t* desc, Use&& use);

class FrameInbox {
 public:
  /// One frame, or the trace of one dropped (data null: its source and sequence number, so that
  /// the ingest thread moves that source's sequence on; the drop itself is counted in dropped()).
  struct Entry {
    ddsi_serdata* data = nullptr;
    bool identified = false;
    std::string source;
    uint64_t seq = 0;
    std::chrono::steady_clock::time_point arrived{};  ///< when the listener took it off the reader
  };

  /// At most `max_frames` frames and `max_bytes` serialized bytes wait (one frame always fits).
  FrameInbox(size_t max_frames, uint64_t max_bytes) : max_frames_(max_frames), max_bytes_(max_bytes) {}
  ~FrameInbox();
  FrameInbox(const FrameInbox&) = delete;
  FrameInbox& operator=(const FrameInbox&) = delete;

  /// Takes every sample of `reader` as it arrives and then sets the guard condition `wake`.
  /// The inbox must outlive the reader.
  void attach(dds_entity_t reader, dds_entity_t wake);
  /// Up to `max_frames` frames waiting (and the traces among them), oldest first; the caller owns
  /// the data (decodeSample releases it).
  std::deque<Entry> take(size_t max_frames);
  /// Frames dropped because the inbox was full, since the start.
  uint64_t dropped() const;

 private:
  static void onDataAvailable(dds_entity_t reader, void* arg);
  void push(ddsi_serdata* data);
  void dropOldestLocked();

  const size_t max_frames_;
  const uint64_t max_bytes_;
  /// Set by attach() before the listener is installed and read first by every callback: the
  /// release/acquire pair orders everything the constructor and attach() wrote before the DDS
  /// thread's first read (Cyclone's own synchronisation is invisible to ThreadSanitizer).
  std::atomic<dds_entity_t> wake_{0};
  mutable std::mutex mutex_;
  std::deque<Entry> entries_;
  size_t frames_ = 0;  // entries holding data
  uint64_t bytes_ = 0;
  uint64_t dropped_ = 0;
};

bool decodeInto(ddsi_serdata* data, void* sample);  // releases `data`; false if it did not decode

template <typename Sample, typename Use>
void decodeSample(ddsi_serdata* data, const dds_topic_descriptor_t* desc, Use&& use) {
  Sample sample{};
  struct Freed {
    Sample* s;
    const dds_topic_descriptor_t* d;
    ~Freed() { dds_sample_free(s, d, DDS_FREE_CONTENTS); }
  } freed{&sample, desc};
  if (!decodeInto(data, &sample)) throw std::runtime_error("a frame sample could not be decoded");
  use(sample);
}

}  // namespace occ4d::server
