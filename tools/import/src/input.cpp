#include "occ4d/import/input.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/npy.hpp"

namespace occ4d::import {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kQuaternionTolerance = 1e-3;  // |q| of a stored rotation is 1 to ~7 digits

// The class list of the format: the 17 nuScenes-lidarseg classes in occ4d's order, 0 = noise
// (occ4d calls index 0 "free": a point labelled 0 is dropped, never stored).
bool classNameMatches(int i, const std::string& name) {
  if (i == 0) return name == "noise" || name == "free" || name == "ignore";
  return name == className(i);
}

/// A pose from {rotation_wxyz, translation}, or why not (`where` names it in the message).
StatusOr<Eigen::Isometry3d> readPose(const json& j, const std::string& where) {
  if (!j.is_object() || !j.contains("rotation_wxyz") || !j.contains("translation"))
    return Status::error(where + " needs rotation_wxyz (4 numbers) and translation (3 numbers)");
  const json& q = j["rotation_wxyz"];
  const json& t = j["translation"];
  if (!q.is_array() || q.size() != 4 || !t.is_array() || t.size() != 3)
    return Status::error(where + ": rotation_wxyz must be 4 numbers and translation 3");
  double v[7];
  for (size_t i = 0; i < 7; ++i) {
    const json& e = i < 4 ? q[i] : t[i - 4];
    if (!e.is_number() || !std::isfinite(e.get<double>()))
      return Status::error(where + ": " + (i < 4 ? "rotation_wxyz" : "translation") +
                           " holds a value that is not a finite number");
    v[i] = e.get<double>();
  }
  const Eigen::Quaterniond quat(v[0], v[1], v[2], v[3]);
  const double n = quat.norm();
  if (std::abs(n - 1.0) > kQuaternionTolerance)
    return Status::error(where + ": rotation_wxyz is not a unit quaternion (norm " + std::to_string(n) + ")");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = quat.normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(v[4], v[5], v[6]);
  return T;
}

StatusOr<sim::npy::Array> loadNpy(const fs::path& p) {
  std::error_code ec;
  if (!fs::exists(p, ec)) return Status::error(p.string() + ": missing");
  return sim::npy::readNpy(p.string());
}

bool isInt(const sim::npy::Array& a) {
  return a.descr.size() >= 2 && (a.descr[1] == 'i' || a.descr[1] == 'u');
}
bool isFloat(const sim::npy::Array& a) { return a.descr.size() >= 2 && a.descr[1] == 'f'; }

std::string shapeOf(const sim::npy::Array& a) {
  std::string s = "(";
  for (size_t i = 0; i < a.shape.size(); ++i) s += (i ? ", " : "") + std::to_string(a.shape[i]);
  return s + (a.shape.size() == 1 ? ",)" : ")");
}

Status readFrameArrays(const fs::path& dir, InputFrame* f) {
  using sim::npy::Array;
  Array pts, lab, box, bcls, bins;
  for (auto [name, array] :
       {std::pair{"points.npy", &pts}, std::pair{"labels.npy", &lab}, std::pair{"boxes.npy", &box},
        std::pair{"box_class.npy", &bcls}, std::pair{"box_instance.npy", &bins}}) {
    StatusOr<Array> read = loadNpy(dir / name);
    if (!read.ok()) return read.status();
    *array = *std::move(read);
  }
  auto bad = [&](const char* file, const std::string& m) {
    return Status::error((dir / file).string() + ": " + m);
  };
  // Points: float (N, >= 3); x, y, z in the LiDAR frame, further columns (intensity) ignored.
  if (!isFloat(pts) || pts.shape.size() != 2 || pts.shape[1] < 3)
    return bad("points.npy", "must be a float array of shape (N, 4) (x, y, z, intensity), is " + pts.descr +
                                 " " + shapeOf(pts));
  if (!isInt(lab) || lab.shape.size() != 1)
    return bad("labels.npy", "must be an integer array of shape (N,), is " + lab.descr + " " + shapeOf(lab));
  const size_t n = pts.shape[0], cols = pts.shape[1];
  if (lab.shape[0] != n)
    return bad("labels.npy", "has " + std::to_string(lab.shape[0]) + " labels but points.npy has " +
                                 std::to_string(n) + " points");
  f->points.resize(n);
  f->labels.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f p(float(pts.floatAt(i * cols)), float(pts.floatAt(i * cols + 1)),
                            float(pts.floatAt(i * cols + 2)));
    if (!p.allFinite())
      return bad("points.npy", "point " + std::to_string(i) + " is not finite (NaN or inf)");
    f->points[i] = p;
    const int64_t c = lab.intAt(i);
    if (!isKnownClass(int(c)) || c != int64_t(int(c)))
      return bad("labels.npy",
                 "point " + std::to_string(i) + " has class id " + std::to_string(c) + ", not one of 0..16");
    f->labels[i] = uint8_t(c);
  }
  // Boxes: float (M, 7) x, y, z_bottom, w, l, h, yaw.
  if (!(box.shape.size() == 2 && box.shape[1] == 7) && !(box.shape.size() == 1 && box.shape[0] == 0) &&
      !(box.shape.size() == 2 && box.shape[0] == 0))
    return bad("boxes.npy", "must have shape (M, 7) (x, y, z_bottom, w, l, h, yaw), is " + shapeOf(box));
  if (box.size() > 0 && !isFloat(box)) return bad("boxes.npy", "must be a float array, is " + box.descr);
  const size_t m = box.shape.empty() ? 0 : box.shape[0];
  if (!isInt(bcls) || bcls.shape.size() != 1 || bcls.shape[0] != m)
    return bad("box_class.npy", "must be an integer array of shape (" + std::to_string(m) +
                                    ",) (one class per box of boxes.npy), is " + bcls.descr + " " +
                                    shapeOf(bcls));
  if (!isInt(bins) || bins.shape.size() != 1 || bins.shape[0] != m)
    return bad("box_instance.npy", "must be an integer array of shape (" + std::to_string(m) +
                                       ",) (one instance id per box of boxes.npy), is " + bins.descr + " " +
                                       shapeOf(bins));
  std::set<int64_t> seen;
  for (size_t i = 0; i < m; ++i) {
    float v[7];
    for (size_t k = 0; k < 7; ++k) {
      v[k] = float(box.floatAt(i * 7 + k));
      if (!std::isfinite(v[k]))
        return bad("boxes.npy", "box " + std::to_string(i) + " holds a value that is not finite");
    }
    if (!(v[3] > 0 && v[4] > 0 && v[5] > 0))
      return bad("boxes.npy", "box " + std::to_string(i) + " has a size (w, l, h) that is not positive");
    const int64_t c = bcls.intAt(i);
    if (!isKnownClass(int(c)) || c == 0)
      return bad("box_class.npy",
                 "box " + std::to_string(i) + " has class id " + std::to_string(c) + ", not one of 1..16");
    const int64_t id = bins.intAt(i);
    if (id < 1 || id > INT32_MAX)
      return bad("box_instance.npy", "box " + std::to_string(i) + " has instance id " + std::to_string(id) +
                                         "; ids must be 1..2^31-1");
    if (!seen.insert(id).second)
      return bad("box_instance.npy",
                 "instance id " + std::to_string(id) + " is used by two boxes of the same frame");
    InputBox b;
    b.bottom_centre = {v[0], v[1], v[2]};
    b.w = v[3];
    b.l = v[4];
    b.h = v[5];
    b.yaw = v[6];
    b.cls = uint8_t(c);
    b.instance = int32_t(id);
    f->boxes.push_back(b);
  }
  return Status::success();
}

}  // namespace

StatusOr<InputSequence> readInput(const std::string& root,
                                  const std::function<void(size_t, size_t)>& progress) {
  auto fail = [](std::string m) { return Status::error(std::move(m)); };
  const fs::path rp(root);
  std::error_code ec;
  if (!fs::is_directory(rp, ec))
    return fail(root + ": not a directory (the import format is a directory with sequence.json)");
  const fs::path jpath = rp / "sequence.json";
  std::ifstream in(jpath);
  if (!in) return fail(jpath.string() + ": missing or unreadable");
  json j;
  try {
    j = json::parse(in);
  } catch (const std::exception& e) {
    return fail(jpath.string() + ": not valid JSON: " + e.what());
  }
  const std::string js = jpath.string();
  if (!j.is_object()) return fail(js + ": must be a JSON object");
  if (j.contains("classes")) {
    const json& c = j["classes"];
    if (!c.is_array() || c.size() != size_t(kNumClasses))
      return fail(js +
                  ": 'classes' must list the 17 nuScenes-lidarseg classes (noise, barrier, ..., vegetation)");
    for (int i = 0; i < kNumClasses; ++i)
      if (!c[size_t(i)].is_string() || !classNameMatches(i, c[size_t(i)].get<std::string>()))
        return fail(js + ": classes[" + std::to_string(i) + "] must be '" +
                    std::string(i == 0 ? "noise" : className(i)) +
                    "' (occ4d's class order); map your labels to these ids when converting");
  }
  if (!j.contains("frames") || !j["frames"].is_array() || j["frames"].empty())
    return fail(js + ": 'frames' must be a non-empty list");
  InputSequence s;
  s.root = root;
  const size_t total = j["frames"].size();
  for (size_t i = 0; i < total; ++i) {
    const json& fj = j["frames"][i];
    const std::string where = js + ": frames[" + std::to_string(i) + "]";
    if (!fj.is_object()) return fail(where + " must be an object");
    InputFrame f;
    if (!fj.contains("dir") || !fj["dir"].is_string())
      return fail(where + ": 'dir' (the frame's directory) is missing");
    f.dir = fj["dir"].get<std::string>();
    if (!fj.contains("timestamp_us") || !fj["timestamp_us"].is_number_integer())
      return fail(where + " (" + f.dir + "): 'timestamp_us' must be an integer (microseconds)");
    f.timestamp_us = fj["timestamp_us"].get<int64_t>();
    if (!s.frames.empty() && f.timestamp_us <= s.frames.back().timestamp_us)
      return fail(where + " (" + f.dir + "): timestamp_us " + std::to_string(f.timestamp_us) +
                  " is not after " + s.frames.back().dir + "'s " +
                  std::to_string(s.frames.back().timestamp_us) +
                  " (frames must be in time order, timestamps strictly increasing)");
    if (!fj.contains("T_world_ego")) return fail(where + " (" + f.dir + "): 'T_world_ego' is missing");
    if (!fj.contains("T_ego_lidar")) return fail(where + " (" + f.dir + "): 'T_ego_lidar' is missing");
    const StatusOr<Eigen::Isometry3d> T_world_ego =
        readPose(fj["T_world_ego"], where + " (" + f.dir + ") T_world_ego");
    if (!T_world_ego.ok()) return T_world_ego.status();
    const StatusOr<Eigen::Isometry3d> T_ego_lidar =
        readPose(fj["T_ego_lidar"], where + " (" + f.dir + ") T_ego_lidar");
    if (!T_ego_lidar.ok()) return T_ego_lidar.status();
    f.T_world_ego = *T_world_ego;
    f.T_ego_lidar = *T_ego_lidar;
    if (const Status st = readFrameArrays(rp / f.dir, &f); !st.ok()) return st;
    // Optional counts in the manifest must agree with the arrays.
    for (const char* key : {"points", "boxes"}) {
      if (!fj.contains(key)) continue;
      const size_t have = std::string(key) == "points" ? f.points.size() : f.boxes.size();
      if (!fj[key].is_number_unsigned() || fj[key].get<size_t>() != have)
        return fail(where + " (" + f.dir + "): '" + key + "' says " + fj[key].dump() + " but " + f.dir + "/" +
                    key + ".npy has " + std::to_string(have));
    }
    s.frames.push_back(std::move(f));
    if (progress) progress(i + 1, total);
  }
  return s;
}

}  // namespace occ4d::import
