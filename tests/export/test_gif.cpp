// The GIF writer against a plain reference decoder written from the GIF89a spec (appendix F),
// so a bug in the encoder's code-width or table-reset logic shows up as wrong pixels.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "occ4d/model/classes.hpp"
#include "occ4d/render/render.hpp"

namespace occ4d::render {
namespace {

struct DecodedGif {
  int width = 0, height = 0;
  std::vector<cv::Vec3b> palette;            // RGB
  std::vector<std::vector<uint8_t>> frames;  // palette indices
  std::vector<int> delays_cs;
  bool loops = false;
};

std::vector<uint8_t> lzwDecode(const std::vector<uint8_t>& data, int min_bits, size_t expected) {
  const int clear = 1 << min_bits, end = clear + 1;
  std::vector<std::vector<uint8_t>> dict;
  auto reset = [&] {
    dict.clear();
    for (int i = 0; i < clear + 2; ++i) dict.push_back({uint8_t(i)});
  };
  reset();
  int bits = min_bits + 1, prev = -1;
  size_t pos = 0;  // bit position
  std::vector<uint8_t> out;
  while (true) {
    if (pos + size_t(bits) > data.size() * 8) throw std::runtime_error("LZW data ended without end code");
    int code = 0;
    for (int b = 0; b < bits; ++b, ++pos) code |= ((data[pos / 8] >> (pos % 8)) & 1) << b;
    if (code == clear) {
      reset();
      bits = min_bits + 1;
      prev = -1;
      continue;
    }
    if (code == end) break;
    std::vector<uint8_t> entry;
    if (prev < 0) {
      entry = dict.at(size_t(code));
    } else {
      if (code < int(dict.size())) {
        entry = dict[size_t(code)];
      } else if (code == int(dict.size())) {  // the KwKwK case
        entry = dict[size_t(prev)];
        entry.push_back(entry[0]);
      } else {
        throw std::runtime_error("LZW code " + std::to_string(code) + " beyond table");
      }
      if (dict.size() < 4096) {
        auto added = dict[size_t(prev)];
        added.push_back(entry[0]);
        dict.push_back(added);
      }
      if (int(dict.size()) == (1 << bits) && bits < 12) ++bits;
    }
    out.insert(out.end(), entry.begin(), entry.end());
    prev = code;
  }
  if (out.size() != expected) throw std::runtime_error("decoded " + std::to_string(out.size()) + " pixels");
  return out;
}

DecodedGif decode(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::vector<uint8_t> b((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  size_t p = 0;
  auto u8 = [&] { return b.at(p++); };
  auto u16 = [&] {
    const int lo = u8();
    return lo | (u8() << 8);
  };
  auto blocks = [&] {
    std::vector<uint8_t> out;
    for (int n = u8(); n; n = u8())
      for (int i = 0; i < n; ++i) out.push_back(u8());
    return out;
  };
  DecodedGif g;
  if (std::string(b.begin(), b.begin() + 6) != "GIF89a") throw std::runtime_error("not GIF89a");
  p = 6;
  g.width = u16();
  g.height = u16();
  const int packed = u8();
  u8(), u8();
  if (packed & 0x80)
    for (int i = 0; i < (2 << (packed & 7)); ++i) {
      const uint8_t r = u8(), gg = u8(), bb = u8();
      g.palette.emplace_back(r, gg, bb);
    }
  while (true) {
    const int tag = u8();
    if (tag == 0x3B) break;
    if (tag == 0x21) {
      const int label = u8();
      const auto body = blocks();
      if (label == 0xF9) g.delays_cs.push_back(body.at(1) | (body.at(2) << 8));
      if (label == 0xFF && std::string(body.begin(), body.begin() + 11) == "NETSCAPE2.0") g.loops = true;
    } else if (tag == 0x2C) {
      u16(), u16();
      const int w = u16(), h = u16();
      if (u8() & 0x80) throw std::runtime_error("unexpected local colour table");
      const int min_bits = u8();
      g.frames.push_back(lzwDecode(blocks(), min_bits, size_t(w) * size_t(h)));
    } else {
      throw std::runtime_error("bad block tag " + std::to_string(tag));
    }
  }
  return g;
}

std::string tempGif(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("occ4d_test_" + name + std::to_string(::getpid()) + ".gif"))
      .string();
}

TEST(Gif, ClassColoursComeBackExactly) {
  std::vector<cv::Mat> frames;
  for (int k = 0; k < 3; ++k) {
    cv::Mat f(60, 85, CV_8UC3);
    for (int r = 0; r < f.rows; ++r)
      for (int c = 0; c < f.cols; ++c) {
        const auto col = classColor((r / 4 + c / 5 + k) % kNumClasses);
        f.at<cv::Vec3b>(r, c) = {col[2], col[1], col[0]};
      }
    frames.push_back(f);
  }
  const std::string path = tempGif("classes");
  std::string err;
  err = writeGif(frames, path, 250).message;
  ASSERT_TRUE(err.empty()) << err;
  const DecodedGif g = decode(path);
  EXPECT_EQ(g.width, 85);
  EXPECT_EQ(g.height, 60);
  EXPECT_TRUE(g.loops);
  ASSERT_EQ(g.frames.size(), 3u);
  EXPECT_EQ(g.delays_cs, std::vector<int>({25, 25, 25}));
  for (size_t k = 0; k < 3; ++k)
    for (int r = 0; r < 60; ++r)
      for (int c = 0; c < 85; ++c) {
        const cv::Vec3b bgr = frames[k].at<cv::Vec3b>(r, c);
        const cv::Vec3b rgb = g.palette.at(g.frames[k][size_t(r * 85 + c)]);
        ASSERT_EQ(rgb, cv::Vec3b(bgr[2], bgr[1], bgr[0])) << "frame " << k << " at " << r << "," << c;
      }
  std::filesystem::remove(path);
}

TEST(Gif, NoiseExercisesTableResetsAndStaysClose) {
  // 300 × 200 random colours: thousands of distinct codes, so the 4096-entry table fills and is
  // cleared many times, and codes reach 12 bits.
  std::mt19937 rng(3);
  cv::Mat noise(200, 300, CV_8UC3);
  for (int r = 0; r < noise.rows; ++r)
    for (int c = 0; c < noise.cols; ++c)
      noise.at<cv::Vec3b>(r, c) = {uint8_t(rng() & 0xff), uint8_t(rng() & 0xff), uint8_t(rng() & 0xff)};
  const cv::Mat flat(200, 300, CV_8UC3, cv::Scalar(28, 28, 28));  // long runs: long strings
  const std::string path = tempGif("noise");
  std::string err;
  err = writeGif({noise, flat}, path, 100).message;
  ASSERT_TRUE(err.empty()) << err;
  const DecodedGif g = decode(path);
  ASSERT_EQ(g.frames.size(), 2u);
  // The documented mapping, brute force: exact class colours stay, anything else gets the
  // palette entry nearest to the centre of its 5-bit-per-channel cell.
  auto expected = [&](cv::Vec3b rgb) {
    for (int k = 0; k < kNumClasses; ++k)
      if (g.palette[size_t(k)] == rgb) return g.palette[size_t(k)];
    const int r = (rgb[0] & ~7) | 4, gg = (rgb[1] & ~7) | 4, b = (rgb[2] & ~7) | 4;
    int best = 0, best_d = 1 << 30;
    for (size_t i = 0; i < g.palette.size(); ++i) {
      const auto& p = g.palette[i];
      const int d = (r - p[0]) * (r - p[0]) + (gg - p[1]) * (gg - p[1]) + (b - p[2]) * (b - p[2]);
      if (d < best_d) best_d = d, best = int(i);
    }
    return g.palette[size_t(best)];
  };
  for (int i = 0; i < noise.rows * noise.cols; ++i) {
    const cv::Vec3b bgr = noise.at<cv::Vec3b>(i / 300, i % 300);
    const cv::Vec3b rgb(bgr[2], bgr[1], bgr[0]);
    const cv::Vec3b got = g.palette.at(g.frames[0][size_t(i)]);
    ASSERT_EQ(got, expected(rgb)) << "pixel " << i;
    // And it is a fair match: within a 6-level cube step plus the 5-bit rounding per channel.
    for (int ch = 0; ch < 3; ++ch) ASSERT_LE(std::abs(int(got[ch]) - int(rgb[ch])), 51) << i;
  }
  const cv::Vec3b flat_rgb = g.palette.at(g.frames[1][0]);
  for (uint8_t v : g.frames[1]) ASSERT_EQ(v, g.frames[1][0]);
  EXPECT_LE(std::abs(int(flat_rgb[0]) - 28), 12);
  std::filesystem::remove(path);
}

TEST(Gif, BadInputIsRefused) {
  std::string err;
  const std::string path = tempGif("bad");
  err = writeGif({}, path, 100).message;
  EXPECT_FALSE(err.empty());
  err = writeGif({cv::Mat(10, 10, CV_8UC3), cv::Mat(10, 11, CV_8UC3)}, path, 100).message;
  EXPECT_FALSE(err.empty());
  EXPECT_NE(err.find("size"), std::string::npos) << err;
  err = writeGif({cv::Mat(10, 10, CV_8UC1)}, path, 100).message;
  EXPECT_FALSE(err.empty());
  EXPECT_FALSE(std::filesystem::exists(path));
}

TEST(Gif, PaletteHoldsTheClassColoursFirst) {
  const auto& pal = gifPaletteRgb();
  ASSERT_EQ(pal.size(), 256u);
  for (int k = 0; k < kNumClasses; ++k) {
    const auto c = classColor(k);
    EXPECT_EQ(pal[size_t(k)], cv::Vec3b(c[0], c[1], c[2]));
  }
}

}  // namespace
}  // namespace occ4d::render
