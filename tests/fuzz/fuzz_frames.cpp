// libFuzzer target: arbitrary bytes as a ForecastFrame or ObservationFrame sample (first byte
// picks which), decoded by Cyclone's CDR stream, converted to the model (transport::toModel) and
// validated with the limits the server runs with. A frame that passes is fused into a map (small
// ones) or its work bound is checked, so "validation bounds the work" is fuzzed too.

#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "cdr.hpp"
#include "occ4d/model/validation.hpp"
#include "occ4d/server/time_layered_map.hpp"
#include "occ4d/transport/convert.hpp"

using namespace occ4d;

namespace {

FrameLimits serverLimits() {
  FrameLimits l;  // what occ4d-server fills in for its default map (0.2 m)
  l.map_resolution = 0.2;
  l.max_abs_position = 32767 * 0.2;
  return l;
}

[[noreturn]] void fail(const char* what) {
  std::fprintf(stderr, "fuzz_frames: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const FrameLimits limits = serverLimits();
  static server::TimeLayeredMap map([] {
    server::MapParams p;
    p.fusion_threads = 1;
    return p;
  }());
  const bool observation = data[0] & 1;
  if (!observation) {
    fuzz::DecodedSample s(occ4d_msgs_ForecastFrame_desc, data + 1, size - 1);
    const auto* msg = s.as<occ4d_msgs_ForecastFrame>();
    if (!msg) return 0;
    const ForecastFrame f = transport::toModel(*msg);
    const Validation v = validateFrame(f, limits);
    if (v.ok() == v.message.empty()) {
    } else {
      fail("a refusal without a message, or an acceptance with one");
    }
    if (!v.ok()) return 0;
    // Accepted: its declared work must be within the bounds validation promises.
    if (f.grid.numVoxels() > limits.max_grid_cells || f.totalVoxels() > limits.max_total_voxels)
      fail("accepted a frame past the limits");
    if (f.totalVoxels() <= 20000 && f.grid.numVoxels() <= (1 << 22)) map.fuse(f);
  } else {
    fuzz::DecodedSample s(occ4d_msgs_ObservationFrame_desc, data + 1, size - 1);
    const auto* msg = s.as<occ4d_msgs_ObservationFrame>();
    if (!msg) return 0;
    std::string source;
    uint64_t seq = 0;
    const ObservedFrame o = transport::toModel(*msg, &source, &seq);
    Validation v = validateSourceId(source, limits);
    if (v.ok()) v = validateObserved(o, limits);
    if (v.ok() != v.message.empty()) fail("a refusal without a message, or an acceptance with one");
    if (v.ok() && o.grid.numVoxels() > limits.max_grid_cells) fail("accepted an observation past the limits");
  }
  return 0;
}
