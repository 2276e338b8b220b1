// occ4d-bench export: writing a 1 M point layer. The target (issue 6) is binary PCD in <= 0.5 s;
// baselines in the same run: PCL's ascii writer (what a naive export would use) and a plain
// fwrite of the same bytes (the floor any writer has to pay for the disk).

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <random>

#include "bench_registry.hpp"
#include "occ4d/export/export.hpp"

namespace occ4d::bench {
namespace {
using exporter::LayerCloud;

constexpr int64_t kPoints = 1'000'000;

// 250 × 250 × 16 voxel centres at 0.2 m with random classes, probabilities and flows: the size of
// a dense forecast layer over ±25 m.
const LayerCloud& millionPoints() {
  static const LayerCloud cloud = [] {
    LayerCloud c;
    c.resolution = 0.2;
    c.points.reserve(size_t(kPoints));
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> p(0.f, 1.f), f(-1.f, 1.f);
    std::uniform_int_distribution<int> label(1, 16);
    for (int ix = 0; ix < 250; ++ix)
      for (int iy = 0; iy < 250; ++iy)
        for (int iz = 0; iz < 16; ++iz)
          c.points.push_back({float((ix - 125 + 0.5) * 0.2), float((iy - 125 + 0.5) * 0.2),
                              float((iz - 8 + 0.5) * 0.2), uint8_t(label(rng)), p(rng), f(rng), f(rng),
                              0.1f * f(rng), 1.5f});
    return c;
  }();
  return cloud;
}

std::string tempPath(const char* ext) {
  return (std::filesystem::temp_directory_path() / ("occ4d_bench_export_" + std::to_string(::getpid()) + ext))
      .string();
}

void writeCase(benchmark::State& state, exporter::ExportFormat format) {
  const LayerCloud& cloud = millionPoints();
  const std::string path = tempPath(std::string(exporter::exportFormatExtension(format)).c_str());
  for (auto _ : state) {
    if (const Status st = exporter::writeLayer(cloud, path, format); !st.ok()) {
      state.SkipWithError(st.message.c_str());
      break;
    }
  }
  state.counters["points_per_s"] =
      benchmark::Counter(double(kPoints) * double(state.iterations()), benchmark::Counter::kIsRate);
  std::error_code ec;
  state.counters["file_MB"] = double(std::filesystem::file_size(path, ec)) / 1e6;
  std::filesystem::remove(path, ec);
}

void BM_PcdBinary(benchmark::State& s) { writeCase(s, exporter::ExportFormat::kPcdBinary); }
void BM_PcdBinaryCompressed(benchmark::State& s) {
  writeCase(s, exporter::ExportFormat::kPcdBinaryCompressed);
}
void BM_PcdAscii(benchmark::State& s) { writeCase(s, exporter::ExportFormat::kPcdAscii); }
void BM_PlyBinary(benchmark::State& s) { writeCase(s, exporter::ExportFormat::kPlyBinary); }
void BM_Bt(benchmark::State& s) { writeCase(s, exporter::ExportFormat::kBt); }
void BM_Ot(benchmark::State& s) { writeCase(s, exporter::ExportFormat::kOt); }

// The floor: the same bytes binary PCD holds (encodePcd builds them outside the timed loop),
// written with one fwrite and closed.
void BM_Fwrite(benchmark::State& state) {
  const auto bytes = exporter::encodePcd(millionPoints(), exporter::PcdEncoding::kBinary);
  if (!bytes.ok()) {
    state.SkipWithError(bytes.status().message.c_str());
    return;
  }
  const std::string path = tempPath(".raw");
  for (auto _ : state) {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f || std::fwrite(bytes->data(), 1, bytes->size(), f) != bytes->size()) {
      state.SkipWithError("fwrite failed");
      if (f) std::fclose(f);
      break;
    }
    std::fclose(f);
  }
  state.counters["file_MB"] = double(bytes->size()) / 1e6;
  std::remove(path.c_str());
}

BENCHMARK(BM_PcdBinary)
    ->Name("export/pcd_binary_1M")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK(BM_Fwrite)
    ->Name("export/fwrite_same_bytes_1M")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);
BENCHMARK(BM_PcdBinaryCompressed)
    ->Name("export/pcd_binary_compressed_1M")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(3);
BENCHMARK(BM_PlyBinary)
    ->Name("export/ply_binary_1M")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(3);
BENCHMARK(BM_PcdAscii)
    ->Name("export/pcd_ascii_1M")
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);
BENCHMARK(BM_Bt)->Name("export/bt_1M")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_Ot)->Name("export/ot_1M")->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);

void summary(const std::vector<RunResult>& runs, bool json) {
  const RunResult* bin = findRun(runs, "export/pcd_binary_1M/min_time:2.000/real_time");
  const RunResult* raw = findRun(runs, "export/fwrite_same_bytes_1M/min_time:2.000/real_time");
  const RunResult* ascii = findRun(runs, "export/pcd_ascii_1M/iterations:1/real_time");
  if (!bin) {
    std::cout << (json ? "{\"error\": \"pcd_binary_1M did not run\"}\n"
                       : "export: pcd_binary_1M did not run\n");
    return;
  }
  const double target_ms = 500.0;
  const bool pass = bin->real_time_ms <= target_ms;
  if (json) {
    std::cout << "{\"suite\": \"export\", \"pcd_binary_1M_ms\": " << bin->real_time_ms
              << ", \"target_ms\": " << target_ms << ", \"pass\": " << (pass ? "true" : "false");
    if (raw)
      std::cout << ", \"fwrite_same_bytes_ms\": " << raw->real_time_ms
                << ", \"vs_fwrite\": " << bin->real_time_ms / raw->real_time_ms;
    if (ascii)
      std::cout << ", \"pcd_ascii_1M_ms\": " << ascii->real_time_ms
                << ", \"speedup_vs_ascii\": " << ascii->real_time_ms / bin->real_time_ms;
    std::cout << "}\n";
    return;
  }
  std::printf("\nexport summary (1 M points, 9 fields, %.1f MB binary):\n", 36.0 * kPoints / 1e6);
  std::printf("  binary PCD        %8.1f ms   target <= %.0f ms: %s\n", bin->real_time_ms, target_ms,
              pass ? "PASS" : "FAIL");
  if (raw)
    std::printf("  fwrite same bytes %8.1f ms   binary PCD costs %.2fx the bare write\n", raw->real_time_ms,
                bin->real_time_ms / raw->real_time_ms);
  if (ascii)
    std::printf("  PCL ascii PCD     %8.1f ms   binary is %.1fx faster\n", ascii->real_time_ms,
                ascii->real_time_ms / bin->real_time_ms);
}

const SuiteRegistrar kRegistrar{Suite{
    "export", "writing a 1 M point layer: binary PCD (target <= 0.5 s) vs ascii and fwrite; PLY, .bt, .ot",
    summary, nullptr, nullptr, nullptr}};

}  // namespace
}  // namespace occ4d::bench
