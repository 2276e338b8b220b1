#include "occ4d/model/classes.hpp"

namespace occ4d {
namespace {
constexpr std::array<std::string_view, kNumClasses> kNames = {
    "free",       "barrier",    "bicycle",      "bus",     "car",       "construction_vehicle",
    "motorcycle", "pedestrian", "traffic_cone", "trailer", "truck",     "driveable_surface",
    "other_flat", "sidewalk",   "terrain",      "manmade", "vegetation"};

// Palette used by the nuScenes-Occupancy / OpenOccupancy visualisations.
constexpr std::array<std::array<uint8_t, 3>, kNumClasses> kColors = {{
    {0, 0, 0},
    {255, 120, 50},
    {255, 192, 203},
    {255, 255, 0},
    {0, 150, 245},
    {0, 255, 255},
    {200, 180, 0},
    {255, 0, 0},
    {255, 240, 150},
    {135, 60, 0},
    {160, 32, 240},
    {255, 0, 255},
    {139, 137, 137},
    {75, 0, 75},
    {150, 240, 80},
    {230, 230, 250},
    {0, 175, 0},
}};
}  // namespace

std::string_view className(int c) { return isKnownClass(c) ? kNames[size_t(c)] : "invalid"; }

std::optional<int> classFromName(std::string_view name) {
  for (int c = 0; c < kNumClasses; ++c)
    if (kNames[size_t(c)] == name) return c;
  return std::nullopt;
}

std::array<uint8_t, 3> classColor(int c) {
  return isKnownClass(c) ? kColors[size_t(c)] : std::array<uint8_t, 3>{128, 128, 128};
}

}  // namespace occ4d
