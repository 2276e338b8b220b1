// PCD and PLY through PCL, with every LayerPoint field.

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <set>
#include <sstream>

#include "file_util.hpp"
#include "occ4d/export/export.hpp"
#include "pcl_point.hpp"

namespace occ4d::exporter {

namespace {
using detail::PclLayerPoint;

// Fills a PCLPointCloud2 straight from the LayerPoints: one pass, no intermediate
// pcl::PointCloud (that copy would double the time of a 1 M point export).
pcl::PCLPointCloud2 toPcl(const LayerCloud& cloud) {
  pcl::PCLPointCloud2 msg;
  pcl::toPCLPointCloud2(pcl::PointCloud<PclLayerPoint>(), msg);  // field table from the type
  msg.width = uint32_t(cloud.points.size());
  msg.height = 1;
  msg.is_dense = true;
  msg.row_step = msg.point_step * msg.width;
  msg.data.resize(size_t(msg.row_step));
  uint8_t* out = msg.data.data();
  for (const LayerPoint& p : cloud.points) {
    const PclLayerPoint q{p.x, p.y, p.z, uint32_t(p.label), p.probability, p.flow_x, p.flow_y, p.flow_z, p.t};
    std::memcpy(out, &q, sizeof q);  // memcpy, not a cast: the buffer is bytes
    out += sizeof q;
  }
  return msg;
}

// The smallest positive gap between distinct coordinate values: the voxel edge for voxel centres.
double estimateResolution(const std::vector<LayerPoint>& pts) {
  double best = 0;
  for (int axis = 0; axis < 3; ++axis) {
    std::vector<float> v;
    v.reserve(pts.size());
    for (const auto& p : pts) v.push_back(axis == 0 ? p.x : axis == 1 ? p.y : p.z);
    std::sort(v.begin(), v.end());
    for (size_t i = 1; i < v.size(); ++i) {
      const double d = double(v[i]) - double(v[i - 1]);
      if (d > 1e-4 && (best == 0 || d < best)) best = d;
    }
  }
  // Centres are floats, so the gap is the edge up to rounding; 1 mm steps are plenty.
  return best > 0 ? std::round(best * 1000.0) / 1000.0 : 0.0;
}

// CloudCompare's PLY reader in batch mode (-SILENT) turns only properties named scalar_<name>
// into scalar fields (and shows them as <name>); others are dropped. So PLY files carry
// x y z scalar_label scalar_probability ... scalar_t, and readers accept both spellings.
constexpr const char* kPlyScalarPrefix = "scalar_";

pcl::PCLPointCloud2 withPlyScalarNames(pcl::PCLPointCloud2 msg) {
  for (pcl::PCLPointField& f : msg.fields)
    if (f.name != "x" && f.name != "y" && f.name != "z") f.name = kPlyScalarPrefix + f.name;
  return msg;
}

StatusOr<LayerCloud> fromPcl(pcl::PCLPointCloud2 msg, const std::string& path) {
  const std::string prefix(kPlyScalarPrefix);
  for (pcl::PCLPointField& f : msg.fields)
    if (f.name.rfind(prefix, 0) == 0) f.name.erase(0, prefix.size());
  for (const char* name : detail::kPclFieldNames) {
    const auto it = std::find_if(msg.fields.begin(), msg.fields.end(),
                                 [&](const pcl::PCLPointField& f) { return f.name == name; });
    if (it == msg.fields.end()) return Status::error("'" + path + "' has no field '" + name + "'");
  }
  pcl::PointCloud<PclLayerPoint> pc;
  pcl::fromPCLPointCloud2(msg, pc);
  LayerCloud cloud;
  cloud.frame = "";
  cloud.points.reserve(pc.size());
  for (size_t i = 0; i < pc.size(); ++i) {
    const PclLayerPoint& q = pc[i];
    if (q.label > 16)
      return Status::error("'" + path + "' point " + std::to_string(i) + " has label " +
                           std::to_string(q.label) + " outside 0..16");
    cloud.points.push_back(
        LayerPoint{q.x, q.y, q.z, uint8_t(q.label), q.probability, q.flow_x, q.flow_y, q.flow_z, q.t});
  }
  cloud.resolution = estimateResolution(cloud.points);
  return cloud;
}

}  // namespace

Status writePcd(const LayerCloud& cloud, const std::string& path, PcdEncoding encoding) {
  if (Status st = validateCloud(cloud); !st.ok()) return st;
  const pcl::PCLPointCloud2 msg = toPcl(cloud);
  return detail::writeAtomically(path, [&](const std::string& tmp) {
    pcl::PCDWriter writer;
    const Eigen::Vector4f origin = Eigen::Vector4f::Zero();
    const Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
    int rc = -1;
    switch (encoding) {
      // 9 significant digits: enough for every float to read back bit-identical.
      case PcdEncoding::kAscii:
        rc = writer.writeASCII(tmp, msg, origin, orientation, 9);
        break;
      case PcdEncoding::kBinary:
        rc = writer.writeBinary(tmp, msg, origin, orientation);
        break;
      case PcdEncoding::kBinaryCompressed:
        rc = writer.writeBinaryCompressed(tmp, msg, origin, orientation);
        break;
    }
    if (rc == 0) return Status::success();
    return Status::error("PCL could not write PCD '" + path + "' (rc " + std::to_string(rc) + ")");
  });
}

StatusOr<std::string> encodePcd(const LayerCloud& cloud, PcdEncoding encoding) {
  if (Status st = validateCloud(cloud); !st.ok()) return st;
  const pcl::PCLPointCloud2 msg = toPcl(cloud);
  const Eigen::Vector4f origin = Eigen::Vector4f::Zero();
  const Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
  pcl::PCDWriter writer;
  std::ostringstream os;
  switch (encoding) {
    case PcdEncoding::kAscii: {
      // generateHeader* stop before the DATA line; PCL's file writers add it themselves.
      os << writer.generateHeaderASCII(msg, origin, orientation) << "DATA ascii\n";
      os.precision(9);
      for (const LayerPoint& p : cloud.points)
        os << p.x << ' ' << p.y << ' ' << p.z << ' ' << unsigned(p.label) << ' ' << p.probability << ' '
           << p.flow_x << ' ' << p.flow_y << ' ' << p.flow_z << ' ' << p.t << '\n';
      break;
    }
    case PcdEncoding::kBinary:
      os << writer.generateHeaderBinary(msg, origin, orientation) << "DATA binary\n";
      os.write(reinterpret_cast<const char*>(msg.data.data()), std::streamsize(msg.data.size()));
      break;
    case PcdEncoding::kBinaryCompressed:
      if (writer.writeBinaryCompressed(os, msg, origin, orientation) != 0)
        return Status::error("PCL could not compress the cloud");
      break;
  }
  return os.str();
}

Status writePly(const LayerCloud& cloud, const std::string& path, PlyEncoding encoding) {
  if (Status st = validateCloud(cloud); !st.ok()) return st;
  const pcl::PCLPointCloud2 msg = withPlyScalarNames(toPcl(cloud));
  return detail::writeAtomically(path, [&](const std::string& tmp) {
    pcl::PLYWriter writer;
    // use_camera=false: PCL's camera element is PCL-only; CloudCompare and others expect plain
    // vertex elements.
    const Eigen::Vector4f origin = Eigen::Vector4f::Zero();
    const Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
    // PCL 1.13's ascii PLY writer prints floats with 6 significant digits whatever `precision`
    // says; binary PLY is exact. docs/EXPORT.md tells users to prefer binary.
    const int rc = encoding == PlyEncoding::kBinary
                       ? writer.writeBinary(tmp, msg, origin, orientation, false)
                       : writer.writeASCII(tmp, msg, origin, orientation, 9, false);
    if (rc == 0) return Status::success();
    return Status::error("PCL could not write PLY '" + path + "' (rc " + std::to_string(rc) + ")");
  });
}

StatusOr<LayerCloud> readPcd(const std::string& path) {
  pcl::PCLPointCloud2 msg;
  pcl::PCDReader reader;
  if (reader.read(path, msg) != 0) return Status::error("PCL could not read PCD '" + path + "'");
  return fromPcl(msg, path);
}

StatusOr<LayerCloud> readPly(const std::string& path) {
  pcl::PCLPointCloud2 msg;
  if (pcl::io::loadPLYFile(path, msg) != 0) return Status::error("PCL could not read PLY '" + path + "'");
  return fromPcl(msg, path);
}

}  // namespace occ4d::exporter
