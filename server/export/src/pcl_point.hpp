#pragma once
// The PCL point type behind PCD/PLY export. Private to occ4d_export: including PCL costs seconds
// of compile time per file, so only the .cpp files that talk to PCL see it.

#include <pcl/point_types.h>
#include <pcl/register_point_struct.h>

#include <cstdint>

namespace occ4d::exporter::detail {

// Nine 4-byte fields and no PCL_ADD_POINT4D: the PCD record is exactly these 36 bytes, with no
// padding fields ("_") that other tools would have to skip.
struct PclLayerPoint {
  float x, y, z;
  std::uint32_t label;
  float probability;
  float flow_x, flow_y, flow_z;
  float t;
};
static_assert(sizeof(PclLayerPoint) == 36, "PCD record must have no padding");

/// The field names every exported PCD/PLY carries, in file order.
inline constexpr const char* kPclFieldNames[] = {"x",      "y",      "z",      "label", "probability",
                                                 "flow_x", "flow_y", "flow_z", "t"};

}  // namespace occ4d::exporter::detail

POINT_CLOUD_REGISTER_POINT_STRUCT(
    occ4d::exporter::detail::PclLayerPoint,
    (float, x, x)(float, y, y)(float, z, z)(std::uint32_t, label, label)(float, probability, probability)(
        float, flow_x, flow_x)(float, flow_y, flow_y)(float, flow_z, flow_z)(float, t, t))
