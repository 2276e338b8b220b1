#pragma once
// Synthetic forecast frames shared by the suites: the fusion suite's steady-state frames, and
// the plan suite's fine frames fused while 16 clients plan.

#include <cstdint>

#include "occ4d/model/frame.hpp"

namespace occ4d::bench {

ForecastFrame benchFrame(const GridSpec& grid, uint32_t steps, double fraction, uint64_t seed, double stamp);

}  // namespace occ4d::bench
