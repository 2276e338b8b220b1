#pragma once
// NumPy .npy (format 1.0) and .npz (a ZIP of .npy members) reading and writing, enough for the
// simulator's sequence files: little-endian integer / float arrays in C order.
// The writer stores ZIP members uncompressed (as np.savez does); the reader takes stored members,
// with or without ZIP64 fields (np.savez writes them), and says clearly what it cannot read
// (e.g. np.savez_compressed's deflate).

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"

namespace occ4d::sim::npy {

struct Array {
  std::string descr;  ///< numpy dtype string, e.g. "<i4", "<f4"
  std::vector<size_t> shape;
  std::vector<uint8_t> data;  ///< raw, C order

  size_t size() const;  ///< number of elements
  size_t itemSize() const;
  /// Element i converted to int64 / double (any integer or float dtype); throws on others.
  int64_t intAt(size_t i) const;
  double floatAt(size_t i) const;
};

/// Serialises an array as .npy bytes.
std::string toNpy(const std::string& descr, const std::vector<size_t>& shape, const void* data, size_t bytes);
std::string toNpy(const std::vector<int32_t>& values, const std::vector<size_t>& shape);
std::string toNpy(const std::vector<float>& values, const std::vector<size_t>& shape);
std::string toNpy(const std::vector<uint8_t>& values, const std::vector<size_t>& shape);

/// Parses .npy bytes; why not on anything it cannot read.
StatusOr<Array> parseNpy(const std::string& bytes);

/// Builds an .npz: members are written in the order added, with a fixed timestamp, so the same
/// arrays give the same bytes.
class NpzWriter {
 public:
  void add(const std::string& name, std::string npy_bytes);  ///< name without ".npy"
  std::string bytes() const;
  Status write(const std::string& path) const;

 private:
  std::vector<std::pair<std::string, std::string>> members_;
};

/// The arrays of an .npz, by member name without ".npy".
StatusOr<std::map<std::string, Array>> readNpz(const std::string& path);
StatusOr<Array> readNpy(const std::string& path);

uint32_t crc32(const void* data, size_t n);

}  // namespace occ4d::sim::npy
