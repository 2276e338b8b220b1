#pragma once
// Synthetic forecast frames shared by the suites: the fusion suite's steady-state frames, and
// the plan suite's fine frames fused while 16 clients plan; and fusing one into a server.

#include <cstdint>

#include "occ4d/client/client.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/model/frame.hpp"

namespace occ4d::bench {

ForecastFrame benchFrame(const GridSpec& grid, uint32_t steps, double fraction, uint64_t seed, double stamp);

/// Publishes `frame` and waits (up to 60 s) until the server has fused `fused` frames in all: the
/// server's own fuse time of it (status fuse_ms_last), or -1 on a timeout. `publish_ms`, if
/// given, gets how long the publish call itself took (conversion, serialization, the write).
double fuseIntoServer(client::FramePublisher& pub, client::Client& c, const ForecastFrame& frame,
                      uint64_t fused, double* publish_ms = nullptr);

}  // namespace occ4d::bench
