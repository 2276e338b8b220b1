// A small GIF89a encoder: fixed palette, LZW, looping animation. Written here because OpenCV 4.6
// has no GIF writer and a fixed palette keeps the class colours exact (no per-frame quantiser).

#include <array>
#include <cstdio>
#include <fstream>
#include <initializer_list>
#include <memory>

#include "occ4d/model/classes.hpp"
#include "occ4d/render/render.hpp"

namespace occ4d::render {

namespace {

std::vector<cv::Vec3b> makePalette() {
  std::vector<cv::Vec3b> pal;
  for (int k = 0; k < kNumClasses; ++k) {
    const auto c = classColor(k);
    pal.emplace_back(c[0], c[1], c[2]);
  }
  for (int r = 0; r < 6; ++r)
    for (int g = 0; g < 6; ++g)
      for (int b = 0; b < 6; ++b) pal.emplace_back(uint8_t(r * 51), uint8_t(g * 51), uint8_t(b * 51));
  const int greys = 256 - int(pal.size());
  for (int i = 0; i < greys; ++i) {
    const auto v = uint8_t(std::lround(255.0 * (i + 1) / (greys + 1)));
    pal.emplace_back(v, v, v);
  }
  return pal;
}

// Nearest palette entry for every 5-bit-per-channel colour: 32 k entries, built once, so mapping
// a frame is one table look-up per pixel. Exact palette colours are checked first so class
// colours never shift to a neighbour that shares their 5-bit cell.
class PaletteMap {
 public:
  PaletteMap() : pal_(gifPaletteRgb()), table_(32 * 32 * 32) {
    for (int r = 0; r < 32; ++r)
      for (int g = 0; g < 32; ++g)
        for (int b = 0; b < 32; ++b)
          table_[size_t((r << 10) | (g << 5) | b)] = nearest((r << 3) | 4, (g << 3) | 4, (b << 3) | 4);
  }
  uint8_t index(uint8_t r, uint8_t g, uint8_t b) const {
    for (int k = 0; k < kNumClasses; ++k)
      if (pal_[size_t(k)] == cv::Vec3b(r, g, b)) return uint8_t(k);
    return table_[size_t(((r >> 3) << 10) | ((g >> 3) << 5) | (b >> 3))];
  }

 private:
  uint8_t nearest(int r, int g, int b) const {
    int best = 0, best_d = 1 << 30;
    for (size_t i = 0; i < pal_.size(); ++i) {
      const int dr = r - pal_[i][0], dg = g - pal_[i][1], db = b - pal_[i][2];
      const int d = dr * dr + dg * dg + db * db;
      if (d < best_d) best_d = d, best = int(i);
    }
    return uint8_t(best);
  }
  const std::vector<cv::Vec3b>& pal_;
  std::vector<uint8_t> table_;
};

// Packs variable-width codes LSB-first into 255-byte sub-blocks (GIF89a spec, appendix F).
class CodeWriter {
 public:
  explicit CodeWriter(std::vector<uint8_t>& out) : out_(out) {}
  void put(int code, int bits) {
    acc_ |= uint32_t(code) << nbits_;
    nbits_ += bits;
    while (nbits_ >= 8) {
      byte(uint8_t(acc_ & 0xff));
      acc_ >>= 8;
      nbits_ -= 8;
    }
  }
  void finish() {
    if (nbits_ > 0) byte(uint8_t(acc_ & 0xff));
    flushBlock();
    out_.push_back(0);  // block terminator
  }

 private:
  void byte(uint8_t b) {
    block_[block_len_++] = b;
    if (block_len_ == 255) flushBlock();
  }
  void flushBlock() {
    if (block_len_ == 0) return;
    out_.push_back(uint8_t(block_len_));
    out_.insert(out_.end(), block_.begin(), block_.begin() + block_len_);
    block_len_ = 0;
  }
  std::vector<uint8_t>& out_;
  uint32_t acc_ = 0;
  int nbits_ = 0;
  std::array<uint8_t, 255> block_{};
  int block_len_ = 0;
};

// LZW with 8-bit minimum code size. The code width grows when the next free code exceeds the
// current width, the rule decoders (giflib's DGifDecompressInput) apply after every code they
// read, including the last one before the end code; a full table (4096) is reset by a clear code.
void lzwEncode(const std::vector<uint8_t>& pixels, std::vector<uint8_t>& out) {
  constexpr int kMinBits = 8, kClear = 256, kEnd = 257, kMaxCode = 4096;
  out.push_back(kMinBits);
  CodeWriter w(out);
  // dict[prefix * 256 + byte] = code, 0 = absent (codes < 258 are never stored).
  std::vector<uint16_t> dict(size_t(kMaxCode) * 256, 0);
  std::vector<size_t> used;
  int bits = kMinBits + 1, next = kEnd + 1;
  w.put(kClear, bits);
  if (pixels.empty()) {
    w.put(kEnd, bits);
    w.finish();
    return;
  }
  auto advance = [&] {
    ++next;
    if (next > (1 << bits) && bits < 12) ++bits;
  };
  int prefix = pixels[0];
  for (size_t i = 1; i < pixels.size(); ++i) {
    const uint8_t c = pixels[i];
    const size_t slot = size_t(prefix) * 256 + c;
    if (dict[slot]) {
      prefix = dict[slot];
      continue;
    }
    w.put(prefix, bits);
    dict[slot] = uint16_t(next);
    used.push_back(slot);
    advance();
    if (next == kMaxCode) {
      w.put(kClear, bits);
      for (size_t s : used) dict[s] = 0;
      used.clear();
      bits = kMinBits + 1;
      next = kEnd + 1;
    }
    prefix = c;
  }
  w.put(prefix, bits);
  advance();  // the decoder counts this last code too before it reads the end code
  w.put(kEnd, bits);
  w.finish();
}

// push_back one by one: GCC 12 reports a false stringop-overflow for vector::insert of a short
// initializer list under -O2.
void bytes(std::vector<uint8_t>& out, std::initializer_list<uint8_t> list) {
  for (uint8_t b : list) out.push_back(b);
}

void le16(std::vector<uint8_t>& out, int v) {
  out.push_back(uint8_t(v & 0xff));
  out.push_back(uint8_t((v >> 8) & 0xff));
}

}  // namespace

const std::vector<cv::Vec3b>& gifPaletteRgb() {
  static const std::vector<cv::Vec3b> pal = makePalette();
  return pal;
}

Status writeGif(const std::vector<cv::Mat>& frames, const std::string& path, int delay_ms) {
  if (frames.empty()) return Status::error("no frames");
  const cv::Size size = frames[0].size();
  if (size.width <= 0 || size.height <= 0 || size.width > 65535 || size.height > 65535)
    return Status::error("frame size must be 1..65535 px");
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].size() != size)
      return Status::error("frame " + std::to_string(i) + " differs in size from frame 0");
    if (frames[i].type() != CV_8UC3)
      return Status::error("frame " + std::to_string(i) + " is not CV_8UC3 (BGR)");
  }
  if (delay_ms < 0 || delay_ms > 655350) return Status::error("delay_ms must be 0..655350");
  static const PaletteMap map;

  std::vector<uint8_t> out;
  bytes(out, {'G', 'I', 'F', '8', '9', 'a'});
  le16(out, size.width);
  le16(out, size.height);
  out.push_back(0xF7);  // global colour table, 8 bits per primary, 256 entries
  out.push_back(0);     // background colour index
  out.push_back(0);     // pixel aspect ratio: none given
  for (const cv::Vec3b& c : gifPaletteRgb()) bytes(out, {c[0], c[1], c[2]});
  // NETSCAPE2.0 application extension: loop forever.
  bytes(out, {0x21, 0xFF, 0x0B, 'N', 'E', 'T', 'S', 'C', 'A', 'P', 'E', '2', '.', '0', 0x03, 0x01, 0x00, 0x00,
              0x00});

  std::vector<uint8_t> indices(size_t(size.area()));
  for (const cv::Mat& frame : frames) {
    // Graphic control extension: disposal "do not dispose" (each frame is full size), delay.
    bytes(out, {0x21, 0xF9, 0x04, 0x04});
    le16(out, (delay_ms + 5) / 10);
    bytes(out, {0x00, 0x00});
    out.push_back(0x2C);  // image descriptor
    le16(out, 0);
    le16(out, 0);
    le16(out, size.width);
    le16(out, size.height);
    out.push_back(0x00);  // no local colour table, not interlaced
    size_t k = 0;
    for (int r = 0; r < size.height; ++r) {
      const cv::Vec3b* row = frame.ptr<cv::Vec3b>(r);
      for (int c = 0; c < size.width; ++c) indices[k++] = map.index(row[c][2], row[c][1], row[c][0]);
    }
    lzwEncode(indices, out);
  }
  out.push_back(0x3B);  // trailer

  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return Status::error("cannot open '" + path + "' for writing");
  f.write(reinterpret_cast<const char*>(out.data()), std::streamsize(out.size()));
  if (!f) return Status::error("write to '" + path + "' failed");
  return Status::success();
}

}  // namespace occ4d::render
