#pragma once
// The 17 nuScenes-Occupancy labels and their grouping into movable (GMO) and static (GSO) objects.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace occ4d {

enum class SemanticClass : uint8_t {
  kFree = 0,
  kBarrier = 1,
  kBicycle = 2,
  kBus = 3,
  kCar = 4,
  kConstructionVehicle = 5,
  kMotorcycle = 6,
  kPedestrian = 7,
  kTrafficCone = 8,
  kTrailer = 9,
  kTruck = 10,
  kDriveableSurface = 11,
  kOtherFlat = 12,
  kSidewalk = 13,
  kTerrain = 14,
  kManmade = 15,
  kVegetation = 16,
};

inline constexpr int kNumClasses = 17;

inline constexpr bool isKnownClass(int c) { return c >= 0 && c < kNumClasses; }
/// GMO: bicycle, bus, car, construction vehicle, motorcycle, pedestrian, trailer, truck.
inline constexpr bool isMovableClass(int c) {
  return c == 2 || c == 3 || c == 4 || c == 5 || c == 6 || c == 7 || c == 9 || c == 10;
}
/// GSO: every occupied class that is not movable.
inline constexpr bool isStaticClass(int c) { return isKnownClass(c) && c != 0 && !isMovableClass(c); }

/// Snake-case name, e.g. "driveable_surface"; "invalid" outside 0..16.
std::string_view className(int c);
std::optional<int> classFromName(std::string_view name);
/// RGB colour of the nuScenes-Occupancy palette.
std::array<uint8_t, 3> classColor(int c);

}  // namespace occ4d
