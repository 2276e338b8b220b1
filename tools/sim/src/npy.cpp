#include "occ4d/sim/npy.hpp"

#include <array>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace occ4d::sim::npy {

namespace {

std::string shapeString(const std::vector<size_t>& shape) {
  std::string s = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    s += std::to_string(shape[i]);
    if (shape.size() == 1 || i + 1 < shape.size()) s += ",";
    if (i + 1 < shape.size()) s += " ";
  }
  return s + ")";
}

void put16(std::string& s, uint16_t v) {
  s.push_back(char(v & 0xff));
  s.push_back(char(v >> 8));
}
void put32(std::string& s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s.push_back(char((v >> (8 * i)) & 0xff));
}
uint16_t get16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
uint32_t get32(const uint8_t* p) {
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}
uint64_t get64(const uint8_t* p) { return uint64_t(get32(p)) | (uint64_t(get32(p + 4)) << 32); }

StatusOr<std::string> readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::error("cannot open " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Value of `key` in the header dict, e.g. 'descr': '<i4' -> <i4.
std::string headerValue(const std::string& h, const std::string& key) {
  const size_t k = h.find("'" + key + "'");
  if (k == std::string::npos) return "";
  size_t p = h.find(':', k);
  if (p == std::string::npos) return "";
  ++p;
  while (p < h.size() && h[p] == ' ') ++p;
  if (p >= h.size()) return "";
  if (h[p] == '\'') {
    const size_t e = h.find('\'', p + 1);
    return e == std::string::npos ? "" : h.substr(p + 1, e - p - 1);
  }
  if (h[p] == '(') {
    const size_t e = h.find(')', p);
    return e == std::string::npos ? "" : h.substr(p, e - p + 1);
  }
  size_t e = p;
  while (e < h.size() && h[e] != ',' && h[e] != '}') ++e;
  return h.substr(p, e - p);
}

}  // namespace

uint32_t crc32(const void* data, size_t n) {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  const uint8_t* p = static_cast<const uint8_t*>(data);
  for (size_t i = 0; i < n; ++i) c = table[(c ^ p[i]) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

size_t Array::size() const {
  size_t n = 1;
  for (size_t d : shape) n *= d;
  return n;
}

size_t Array::itemSize() const { return descr.size() >= 3 ? size_t(std::stoul(descr.substr(2))) : 0; }

int64_t Array::intAt(size_t i) const {
  const size_t w = itemSize();
  const uint8_t* p = data.data() + i * w;
  const char kind = descr.size() >= 2 ? descr[1] : '?';
  if (kind == 'i') {
    switch (w) {
      case 1:
        return int8_t(p[0]);
      case 2:
        return int16_t(get16(p));
      case 4:
        return int32_t(get32(p));
      case 8:
        return int64_t(get64(p));
    }
  } else if (kind == 'u' || kind == 'b') {
    switch (w) {
      case 1:
        return p[0];
      case 2:
        return get16(p);
      case 4:
        return get32(p);
      case 8:
        return int64_t(get64(p));
    }
  } else if (kind == 'f') {
    return int64_t(floatAt(i));
  }
  throw std::runtime_error("unsupported dtype " + descr);
}

double Array::floatAt(size_t i) const {
  const size_t w = itemSize();
  const uint8_t* p = data.data() + i * w;
  if (descr.size() >= 2 && descr[1] == 'f') {
    if (w == 4) {
      const uint32_t u = get32(p);
      float f;
      std::memcpy(&f, &u, 4);
      return f;
    }
    if (w == 8) {
      const uint64_t u = get64(p);
      double d;
      std::memcpy(&d, &u, 8);
      return d;
    }
    throw std::runtime_error("unsupported dtype " + descr);
  }
  return double(intAt(i));
}

std::string toNpy(const std::string& descr, const std::vector<size_t>& shape, const void* data,
                  size_t bytes) {
  std::string header =
      "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shapeString(shape) + ", }";
  // Magic (6) + version (2) + header length (2) + header, padded with spaces to a multiple of 64
  // and ended by a newline (the NPY format's alignment rule).
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  std::string out("\x93NUMPY\x01\x00", 8);
  put16(out, uint16_t(header.size()));
  out += header;
  out.append(static_cast<const char*>(data), bytes);
  return out;
}

std::string toNpy(const std::vector<int32_t>& values, const std::vector<size_t>& shape) {
  std::string raw(values.size() * 4, '\0');
  for (size_t i = 0; i < values.size(); ++i)
    for (int b = 0; b < 4; ++b) raw[4 * i + size_t(b)] = char((uint32_t(values[i]) >> (8 * b)) & 0xff);
  return toNpy("<i4", shape, raw.data(), raw.size());
}

std::string toNpy(const std::vector<float>& values, const std::vector<size_t>& shape) {
  std::string raw(values.size() * 4, '\0');
  for (size_t i = 0; i < values.size(); ++i) {
    uint32_t u;
    std::memcpy(&u, &values[i], 4);
    for (int b = 0; b < 4; ++b) raw[4 * i + size_t(b)] = char((u >> (8 * b)) & 0xff);
  }
  return toNpy("<f4", shape, raw.data(), raw.size());
}

std::string toNpy(const std::vector<uint8_t>& values, const std::vector<size_t>& shape) {
  return toNpy("|u1", shape, values.data(), values.size());
}

StatusOr<Array> parseNpy(const std::string& bytes) {
  auto fail = [](std::string m) { return Status::error(std::move(m)); };
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0)
    return fail("not an .npy array (bad magic)");
  const uint8_t major = uint8_t(bytes[6]);
  const uint8_t* b = reinterpret_cast<const uint8_t*>(bytes.data());
  size_t hlen, start;
  if (major == 1) {
    hlen = get16(b + 8);
    start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) return fail("truncated .npy header");
    hlen = get32(b + 8);
    start = 12;
  } else {
    return fail("unsupported .npy version " + std::to_string(major));
  }
  if (start + hlen > bytes.size()) return fail("truncated .npy header");
  const std::string h = bytes.substr(start, hlen);
  Array a;
  a.descr = headerValue(h, "descr");
  if (a.descr.size() < 3 || (a.descr[0] != '<' && a.descr[0] != '|'))
    return fail("unsupported dtype '" + a.descr + "' (little-endian integers and floats only)");
  const char kind = a.descr[1];
  if (kind != 'i' && kind != 'u' && kind != 'f' && kind != 'b')
    return fail("unsupported dtype '" + a.descr + "'");
  if (headerValue(h, "fortran_order") != "False") return fail("Fortran-order arrays are not supported");
  const std::string shape = headerValue(h, "shape");
  if (shape.empty()) return fail("no shape in .npy header");
  std::string num;
  for (char c : shape) {
    if (c >= '0' && c <= '9') {
      num.push_back(c);
    } else if (!num.empty()) {
      a.shape.push_back(size_t(std::stoull(num)));
      num.clear();
    }
  }
  const size_t need = a.size() * a.itemSize();
  const size_t data_start = start + hlen;
  if (bytes.size() - data_start < need)
    return fail("array data truncated (" + std::to_string(bytes.size() - data_start) + " of " +
                std::to_string(need) + " bytes)");
  a.data.assign(b + data_start, b + data_start + need);
  return a;
}

void NpzWriter::add(const std::string& name, std::string npy_bytes) {
  members_.push_back({name + ".npy", std::move(npy_bytes)});
}

std::string NpzWriter::bytes() const {
  // ZIP with stored (method 0) members; DOS time fixed at 1980-01-01 00:00 for reproducibility.
  const uint16_t kTime = 0, kDate = (0 << 9) | (1 << 5) | 1;
  std::string out, central;
  for (const auto& [name, data] : members_) {
    if (data.size() >= 0xFFFFFFFFull) throw std::runtime_error("npz member over 4 GiB needs ZIP64");
    const uint32_t offset = uint32_t(out.size());
    const uint32_t crc = crc32(data.data(), data.size());
    put32(out, 0x04034b50);
    put16(out, 20);  // version needed
    put16(out, 0);   // flags
    put16(out, 0);   // stored
    put16(out, kTime);
    put16(out, kDate);
    put32(out, crc);
    put32(out, uint32_t(data.size()));
    put32(out, uint32_t(data.size()));
    put16(out, uint16_t(name.size()));
    put16(out, 0);
    out += name;
    out += data;

    put32(central, 0x02014b50);
    put16(central, 20);  // made by
    put16(central, 20);
    put16(central, 0);
    put16(central, 0);
    put16(central, kTime);
    put16(central, kDate);
    put32(central, crc);
    put32(central, uint32_t(data.size()));
    put32(central, uint32_t(data.size()));
    put16(central, uint16_t(name.size()));
    put16(central, 0);  // extra
    put16(central, 0);  // comment
    put16(central, 0);  // disk
    put16(central, 0);  // internal attributes
    put32(central, 0);  // external attributes
    put32(central, offset);
    central += name;
  }
  const uint32_t cd_offset = uint32_t(out.size());
  out += central;
  put32(out, 0x06054b50);
  put16(out, 0);
  put16(out, 0);
  put16(out, uint16_t(members_.size()));
  put16(out, uint16_t(members_.size()));
  put32(out, uint32_t(central.size()));
  put32(out, cd_offset);
  put16(out, 0);
  return out;
}

Status NpzWriter::write(const std::string& path) const {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  const std::string b = bytes();
  f.write(b.data(), std::streamsize(b.size()));
  if (!f) return Status::error("cannot write " + path);
  return Status::success();
}

StatusOr<std::map<std::string, Array>> readNpz(const std::string& path) {
  const StatusOr<std::string> file = readFile(path);
  if (!file.ok()) return file.status();
  const std::string& z = *file;
  auto fail = [&](const std::string& m) { return Status::error(path + ": " + m); };
  std::map<std::string, Array> out;
  const uint8_t* b = reinterpret_cast<const uint8_t*>(z.data());
  if (z.size() < 22) return fail("not a ZIP (.npz) file");
  // End of central directory: the last 0x06054b50 within the final 64 KiB.
  size_t eocd = std::string::npos;
  for (size_t i = z.size() - 22 + 1; i-- > (z.size() > 65557 ? z.size() - 65557 : 0);)
    if (get32(b + i) == 0x06054b50) {
      eocd = i;
      break;
    }
  if (eocd == std::string::npos) return fail("not a ZIP (.npz) file: no end-of-central-directory record");
  uint64_t entries = get16(b + eocd + 10);
  uint64_t cd_offset = get32(b + eocd + 16);
  if (cd_offset == 0xFFFFFFFFu || entries == 0xFFFF) {
    // ZIP64: locator just before the EOCD points at the ZIP64 EOCD record.
    if (eocd < 20 || get32(b + eocd - 20) != 0x07064b50) return fail("ZIP64 locator missing");
    const uint64_t z64 = get64(b + eocd - 20 + 8);
    if (z64 + 56 > z.size() || get32(b + z64) != 0x06064b50) return fail("bad ZIP64 end record");
    entries = get64(b + z64 + 32);
    cd_offset = get64(b + z64 + 48);
  }
  size_t p = size_t(cd_offset);
  for (uint64_t e = 0; e < entries; ++e) {
    if (p + 46 > z.size() || get32(b + p) != 0x02014b50) return fail("corrupt central directory");
    const uint16_t method = get16(b + p + 10);
    const uint32_t crc = get32(b + p + 16);
    uint64_t csize = get32(b + p + 20), usize = get32(b + p + 24);
    const uint16_t nlen = get16(b + p + 28), xlen = get16(b + p + 30), clen = get16(b + p + 32);
    uint64_t local = get32(b + p + 42);
    const std::string name = z.substr(p + 46, nlen);
    // ZIP64 extended information: present values replace the 0xFFFFFFFF fields, in this order.
    size_t x = p + 46 + nlen;
    const size_t xend = x + xlen;
    while (x + 4 <= xend) {
      const uint16_t id = get16(b + x), len = get16(b + x + 2);
      if (id == 0x0001) {
        size_t q = x + 4;
        if (usize == 0xFFFFFFFFu && q + 8 <= x + 4 + len) usize = get64(b + q), q += 8;
        if (csize == 0xFFFFFFFFu && q + 8 <= x + 4 + len) csize = get64(b + q), q += 8;
        if (local == 0xFFFFFFFFu && q + 8 <= x + 4 + len) local = get64(b + q), q += 8;
      }
      x += 4 + len;
    }
    p = xend + clen;
    if (method != 0)
      return fail("member " + name + " is compressed (method " + std::to_string(method) +
                  "); save with np.savez, not np.savez_compressed");
    if (local + 30 > z.size() || get32(b + local) != 0x04034b50)
      return fail("corrupt local header of " + name);
    const size_t data = size_t(local) + 30 + get16(b + local + 26) + get16(b + local + 28);
    if (data + csize > z.size()) return fail("member " + name + " is truncated");
    const std::string bytes = z.substr(data, size_t(csize));
    if (crc32(bytes.data(), bytes.size()) != crc) return fail("CRC mismatch in member " + name);
    StatusOr<Array> a = parseNpy(bytes);
    if (!a.ok()) return fail(name + ": " + a.status().message);
    std::string key = name;
    if (key.size() > 4 && key.compare(key.size() - 4, 4, ".npy") == 0) key.resize(key.size() - 4);
    out[key] = *std::move(a);
  }
  return out;
}

StatusOr<Array> readNpy(const std::string& path) {
  const StatusOr<std::string> bytes = readFile(path);
  if (!bytes.ok()) return bytes.status();
  StatusOr<Array> a = parseNpy(*bytes);
  if (!a.ok()) return Status::error(path + ": " + a.status().message);
  return a;
}

}  // namespace occ4d::sim::npy
