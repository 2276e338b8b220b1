#pragma once
// CDR bytes <-> IDL samples with Cyclone DDS's own stream functions, exactly what the server's
// readers run on every received message: normalize (checks every length and bound against the
// bytes present, byte-swaps) and then read into a freshly allocated sample.

#include <dds/dds.h>
#include <dds/ddsi/ddsi_cdrstream.h>

#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

namespace occ4d::fuzz {

constexpr uint32_t kXcdr1 = 1;  // occ4d's types are final: plain (XCDR1) encoding

/// A sample of `desc`'s type decoded from little-endian CDR `data`, or empty when the bytes are
/// not a valid encoding (what Cyclone would drop before any occ4d code sees it).
class DecodedSample {
 public:
  DecodedSample(const dds_topic_descriptor_t& desc, const uint8_t* data, size_t size) : desc_(desc) {
    if (size == 0 || size > UINT32_MAX) return;  // no bytes: nothing Cyclone would deliver
    bytes_.assign(data, data + size);
    uint32_t off = 0;
    if (!dds_stream_normalize_data(reinterpret_cast<char*>(bytes_.data()), &off, uint32_t(size), false,
                                   kXcdr1, desc.m_ops))
      return;
    sample_ = std::calloc(1, desc.m_size);
    dds_istream_t is;
    dds_istream_init(&is, uint32_t(size), bytes_.data(), kXcdr1);
    dds_stream_read(&is, static_cast<char*>(sample_), desc.m_ops);
  }
  ~DecodedSample() {
    if (sample_) {
      dds_stream_free_sample(sample_, desc_.m_ops);
      std::free(sample_);
    }
  }
  DecodedSample(const DecodedSample&) = delete;
  DecodedSample& operator=(const DecodedSample&) = delete;

  template <class T>
  const T* as() const {
    return static_cast<const T*>(sample_);
  }

 private:
  const dds_topic_descriptor_t& desc_;
  std::vector<uint8_t> bytes_;
  void* sample_ = nullptr;
};

/// Little-endian CDR of `sample` (a seed for the fuzzers).
inline std::vector<uint8_t> encode(const dds_topic_descriptor_t& desc, const void* sample) {
  dds_ostream_t os;
  dds_ostream_init(&os, 0, kXcdr1);
  dds_stream_write(&os, static_cast<const char*>(sample), desc.m_ops);
  std::vector<uint8_t> out(os.m_buffer, os.m_buffer + os.m_index);
  dds_ostream_fini(&os);
  return out;
}

}  // namespace occ4d::fuzz
