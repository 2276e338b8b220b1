#include "occ4d/sim/sequence_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "occ4d/model/classes.hpp"
#include "occ4d/sim/npy.hpp"

namespace occ4d::sim {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

namespace {

std::string frameFile(const char* prefix, int i) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%s_%02d.npz", prefix, i);
  return buf;
}

ordered_json poseJson(const Eigen::Isometry3d& T) {
  ordered_json a = ordered_json::array();
  const Eigen::Matrix4d M = T.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) a.push_back(M(r, c));
  return a;
}

bool poseFromJson(const ordered_json& j, Eigen::Isometry3d* T) {
  if (!j.is_array() || j.size() != 16) return false;
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) {
      if (!j[size_t(r * 4 + c)].is_number()) return false;
      M(r, c) = j[size_t(r * 4 + c)].get<double>();
    }
  T->matrix() = M;
  return true;
}

ordered_json vec(const Eigen::Vector3f& v) { return {v.x(), v.y(), v.z()}; }
ordered_json vec(const Eigen::Vector3i& v) { return {v.x(), v.y(), v.z()}; }
ordered_json vec(const Eigen::Vector2d& v) { return {v.x(), v.y()}; }

size_t observedMaskBytes(const GridSpec& g) { return size_t((g.numVoxels() + 7) / 8); }

void pushCell(std::vector<int32_t>& rows, const GridSpec& g, uint32_t idx) {
  const Eigen::Vector3i c = g.cellOfIndex(idx);
  rows.push_back(c.x());
  rows.push_back(c.y());
  rows.push_back(c.z());
}

ordered_json observationJson(const ObservationParams& o) {
  ordered_json j = {{"enabled", o.enabled},
                    {"occlusion", o.occlusion},
                    {"sensor", sensorName(o.sensor)},
                    {"max_range", o.max_range},
                    {"azimuth_resolution_deg", o.azimuth_resolution},
                    {"elevation_resolution_deg", o.elevation_resolution},
                    {"elevation_min_deg", o.elevation_min},
                    {"elevation_max_deg", o.elevation_max},
                    {"dropout", o.dropout},
                    {"far_dropout", o.far_dropout},
                    {"false_positive_rate", o.false_positive_rate},
                    {"flow_noise", o.flow_noise}};
  if (castsRays(o.sensor)) {
    // Only ray-cast sets say so: the other sets' manifests stay as they were.
    const LidarPreset preset = lidarPreset(o.sensor);
    j["range_noise"] = o.range_noise;
    j["beams"] = preset.elevations_deg.size();
    j["azimuth_step_deg"] = preset.azimuth_step_deg;
    j["sensor_max_range"] = preset.max_range;
  }
  return j;
}

}  // namespace

Status writeSequence(const SequenceData& seq, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return Status::error("cannot create " + dir + ": " + ec.message());
  const GridSpec& g = seq.grid;
  ordered_json m;
  m["format"] = "occ4d-sim-sequence/1";
  m["name"] = seq.name;
  m["seed"] = seq.seed;
  m["index"] = seq.index;
  m["layout"] = seq.layout;
  m["grid"] = {{"origin", vec(g.origin)}, {"voxel_size", vec(g.voxel_size)}, {"dims", vec(g.dims)}};
  m["index_order"] = "index = (x * ny + y) * nz + z (numpy C order over x, y, z)";
  m["frame_of_reference"] = "ego (LiDAR) frame at the present, x forward, y left, z up";
  m["dt"] = seq.dt;
  m["history"] = seq.history;
  m["future"] = seq.future;
  m["present_index"] = seq.history;
  m["T_world_present"] = poseJson(seq.T_world_present);
  ordered_json frames = ordered_json::array();
  const Eigen::Isometry3d T_present_world = seq.T_world_present.inverse();
  for (const FrameData& f : seq.frames) {
    const int i = f.t + seq.history;
    ordered_json fj;
    fj["index"] = i;
    fj["t"] = f.t;
    fj["stamp"] = f.stamp;
    if (f.timestamp_us) fj["timestamp_us"] = *f.timestamp_us;
    fj["file"] = frameFile("frame", i);
    fj["T_world_ego"] = poseJson(f.T_world_ego);
    fj["T_present_ego"] = poseJson(T_present_world * f.T_world_ego);
    fj["voxels"] = f.semantics.size();
    fj["movable_voxels"] = f.movable.size();
    for (const ObservedData& o : seq.observed)
      if (o.t == f.t) fj["observed"] = frameFile("observed", i);
    frames.push_back(fj);

    std::vector<int32_t> sem, seg, ins;
    std::vector<float> flow;
    sem.reserve(f.semantics.size() * 4);
    for (const SemanticVoxel& v : f.semantics) {
      pushCell(sem, g, v.index);
      sem.push_back(v.label);
    }
    for (const MovableLabel& v : f.movable) {
      pushCell(seg, g, v.index);
      seg.push_back(v.cls);
      pushCell(ins, g, v.index);
      ins.push_back(int32_t(v.instance));
      const Eigen::Vector3i c = g.cellOfIndex(v.index);
      flow.insert(flow.end(), {float(c.x()), float(c.y()), float(c.z()), v.flow.x(), v.flow.y(), v.flow.z()});
    }
    npy::NpzWriter z;
    z.add("semantics", npy::toNpy(sem, {f.semantics.size(), 4}));
    z.add("segmentation", npy::toNpy(seg, {f.movable.size(), 4}));
    if (f.has_instances) z.add("instance", npy::toNpy(ins, {f.movable.size(), 4}));
    z.add("flow", npy::toNpy(flow, {f.movable.size(), 6}));
    if (!f.movable_probability.empty())
      z.add("movable_probability", npy::toNpy(f.movable_probability, {f.movable_probability.size()}));
    if (Status st = z.write((fs::path(dir) / frameFile("frame", i)).string()); !st.ok()) return st;
  }
  for (const ObservedData& o : seq.observed) {
    std::vector<int32_t> sem;
    std::vector<float> prob, flow;
    size_t k = 0;
    for (const ObservedVoxel& v : o.voxels) {
      pushCell(sem, g, v.index);
      sem.push_back(v.cls);
      prob.push_back(v.probability);
      if (isMovableClass(v.cls)) {
        const Eigen::Vector3i c = g.cellOfIndex(v.index);
        flow.insert(flow.end(),
                    {float(c.x()), float(c.y()), float(c.z()), v.flow.x(), v.flow.y(), v.flow.z()});
        ++k;
      }
    }
    npy::NpzWriter z;
    z.add("semantics", npy::toNpy(sem, {o.voxels.size(), 4}));
    z.add("probability", npy::toNpy(prob, {o.voxels.size()}));
    z.add("flow", npy::toNpy(flow, {k, 6}));
    if (!o.observed_mask.empty()) {
      if (o.observed_mask.size() != observedMaskBytes(g))
        return Status::error("observed mask of t = " + std::to_string(o.t) + " has " +
                             std::to_string(o.observed_mask.size()) + " bytes, the grid needs " +
                             std::to_string(observedMaskBytes(g)));
      z.add("observed_mask", npy::toNpy(o.observed_mask, {o.observed_mask.size()}));
    }
    if (Status st = z.write((fs::path(dir) / frameFile("observed", o.t + seq.history)).string()); !st.ok())
      return st;
  }
  m["frames"] = frames;
  ordered_json actions = ordered_json::array();
  for (size_t j = 0; j < seq.actions.size(); ++j) {
    const EgoAction& a = seq.actions[j];
    actions.push_back({{"step", j + 1},
                       {"velocity", vec(a.velocity)},
                       {"curvature", a.curvature},
                       {"delta", vec(a.delta)}});
  }
  m["actions"] = actions;
  m["actions_note"] =
      "per future step j: velocity (m/s) and delta (m) in the ego frame of step j-1, curvature 1/m (+ left)";
  ordered_json traj = ordered_json::array();
  for (const auto& p : seq.ego_trajectory) traj.push_back(vec(p));
  m["ego_trajectory"] = traj;
  m["ego_yaw"] = seq.ego_yaw;
  m["command"] = std::string(commandName(seq.command));
  if (seq.planned_trajectory) {
    ordered_json pt = ordered_json::array();
    for (const auto& p : *seq.planned_trajectory) pt.push_back(vec(p));
    m["planned_trajectory"] = pt;
  }
  m["observation_model"] = observationJson(seq.observation);
  std::ofstream out(fs::path(dir) / "manifest.json", std::ios::trunc);
  out << m.dump(1) << "\n";
  if (!out) return Status::error("cannot write " + (fs::path(dir) / "manifest.json").string());
  return Status::success();
}

namespace {

/// The grid index of the cell in columns 0..2 of `row`, or why not.
StatusOr<uint32_t> cellIndexOfRow(const npy::Array& a, size_t row, size_t cols, const GridSpec& g) {
  const Eigen::Vector3i c(int(a.intAt(row * cols)), int(a.intAt(row * cols + 1)),
                          int(a.intAt(row * cols + 2)));
  if (!g.containsCell(c)) {
    std::ostringstream m;
    m << "row " << row << ": cell (" << c.x() << ", " << c.y() << ", " << c.z() << ") is outside the grid";
    return Status::error(m.str());
  }
  return g.linearIndex(c);
}

/// Rows of z[key], which must have shape (N, cols) ((N,) for cols 0; an empty array any shape);
/// an absent array has 0 rows unless it is required.
StatusOr<size_t> rowsOf(const std::map<std::string, npy::Array>& z, const std::string& key, size_t cols,
                        bool required = true) {
  const auto it = z.find(key);
  if (it == z.end()) {
    if (required) return Status::error("array '" + key + "' is missing");
    return size_t(0);
  }
  const npy::Array& a = it->second;
  const bool ok = cols == 0 ? a.shape.size() == 1 : (a.shape.size() == 2 && a.shape[1] == cols);
  if (!ok && !(a.size() == 0))
    return Status::error("array '" + key + "' must have shape (N," + std::to_string(cols) + ")");
  return a.shape.empty() ? size_t(0) : a.shape[0];
}

/// The first of several StatusOr's failures, in order; success if none failed.
Status firstFailure(std::initializer_list<const StatusOr<size_t>*> results) {
  for (const StatusOr<size_t>* r : results)
    if (!r->ok()) return r->status();
  return Status::success();
}

template <typename V>
Status sortUnique(std::vector<V>& v) {
  std::stable_sort(v.begin(), v.end(), [](const V& a, const V& b) { return a.index < b.index; });
  for (size_t i = 1; i < v.size(); ++i)
    if (v[i].index == v[i - 1].index)
      return Status::error("the same voxel is listed twice (linear index " + std::to_string(v[i].index) +
                           ")");
  return Status::success();
}

Status readFrameFile(const std::string& path, const GridSpec& g, bool require_instances, FrameData* f) {
  StatusOr<std::map<std::string, npy::Array>> arrays = npy::readNpz(path);
  if (!arrays.ok()) return arrays.status();
  std::map<std::string, npy::Array>& z = *arrays;
  auto fail = [&](const std::string& m) { return Status::error(path + ": " + m); };
  const StatusOr<size_t> sem_rows = rowsOf(z, "semantics", 4), seg_rows = rowsOf(z, "segmentation", 4),
                         ins_rows = rowsOf(z, "instance", 4, require_instances),
                         flow_rows = rowsOf(z, "flow", 6, false),
                         prob_rows = rowsOf(z, "movable_probability", 0, false);
  if (const Status st = firstFailure({&sem_rows, &seg_rows, &ins_rows, &flow_rows, &prob_rows}); !st.ok())
    return fail(st.message);
  const size_t n_sem = *sem_rows, n_seg = *seg_rows, n_ins = *ins_rows, n_flow = *flow_rows,
               n_prob = *prob_rows;
  const npy::Array& sem = z["semantics"];
  for (size_t r = 0; r < n_sem; ++r) {
    const StatusOr<uint32_t> cell = cellIndexOfRow(sem, r, 4, g);
    if (!cell.ok()) return fail("semantics " + cell.status().message);
    const uint32_t idx = *cell;
    const int64_t label = sem.intAt(r * 4 + 3);
    if (label == 0) continue;  // free listed explicitly: nothing to add
    if (!isKnownClass(int(label)))
      return fail("semantics row " + std::to_string(r) + ": class " + std::to_string(label) +
                  " is outside 0..16");
    f->semantics.push_back({idx, uint8_t(label)});
  }
  if (const Status st = sortUnique(f->semantics); !st.ok()) return fail("semantics: " + st.message);
  const npy::Array& seg = z["segmentation"];
  for (size_t r = 0; r < n_seg; ++r) {
    const StatusOr<uint32_t> cell = cellIndexOfRow(seg, r, 4, g);
    if (!cell.ok()) return fail("segmentation " + cell.status().message);
    const uint32_t idx = *cell;
    const int64_t label = seg.intAt(r * 4 + 3);
    if (label == 0) continue;
    if (!isKnownClass(int(label)))
      return fail("segmentation row " + std::to_string(r) + ": class " + std::to_string(label) +
                  " is outside 0..16");
    MovableLabel m;
    m.index = idx;
    m.cls = uint8_t(label);
    f->movable.push_back(m);
    if (n_prob) {
      if (n_prob != n_seg) return fail("movable_probability must have one value per segmentation row");
      const float p = float(z["movable_probability"].floatAt(r));
      if (!(p >= 0.0f && p <= 1.0f))
        return fail("movable_probability row " + std::to_string(r) + " is outside [0, 1]");
      f->movable_probability.push_back(p);
    }
  }
  // Keep probabilities aligned through the sort.
  std::vector<size_t> order(f->movable.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return f->movable[a].index < f->movable[b].index; });
  std::vector<MovableLabel> mv;
  std::vector<float> pr;
  for (size_t i : order) {
    mv.push_back(f->movable[i]);
    if (!f->movable_probability.empty()) pr.push_back(f->movable_probability[i]);
  }
  f->movable = std::move(mv);
  f->movable_probability = std::move(pr);
  for (size_t i = 1; i < f->movable.size(); ++i)
    if (f->movable[i].index == f->movable[i - 1].index) return fail("segmentation lists a voxel twice");
  auto findMovable = [&](uint32_t idx) -> MovableLabel* {
    auto it = std::lower_bound(f->movable.begin(), f->movable.end(), idx,
                               [](const MovableLabel& m, uint32_t i) { return m.index < i; });
    return (it != f->movable.end() && it->index == idx) ? &*it : nullptr;
  };
  f->has_instances = z.count("instance") > 0;
  if (z.count("instance")) {
    const npy::Array& ins = z["instance"];
    for (size_t r = 0; r < n_ins; ++r) {
      const StatusOr<uint32_t> cell = cellIndexOfRow(ins, r, 4, g);
      if (!cell.ok()) return fail("instance " + cell.status().message);
      const uint32_t idx = *cell;
      const int64_t id = ins.intAt(r * 4 + 3);
      if (id < 0) return fail("instance row " + std::to_string(r) + ": negative id");
      if (MovableLabel* m = findMovable(idx))
        m->instance = uint32_t(id);
      else if (id > 0)
        return fail("instance row " + std::to_string(r) + " names a voxel missing from segmentation");
    }
  }
  if (z.count("flow")) {
    const npy::Array& fl = z["flow"];
    for (size_t r = 0; r < n_flow; ++r) {
      const Eigen::Vector3i c(int(std::lround(fl.floatAt(r * 6))), int(std::lround(fl.floatAt(r * 6 + 1))),
                              int(std::lround(fl.floatAt(r * 6 + 2))));
      if (!g.containsCell(c)) return fail("flow row " + std::to_string(r) + " is outside the grid");
      const Eigen::Vector3f v(float(fl.floatAt(r * 6 + 3)), float(fl.floatAt(r * 6 + 4)),
                              float(fl.floatAt(r * 6 + 5)));
      if (!v.allFinite()) return fail("flow row " + std::to_string(r) + " is not finite");
      if (MovableLabel* m = findMovable(g.linearIndex(c))) m->flow = v;
    }
  }
  return Status::success();
}

Status readObservedFile(const std::string& path, const GridSpec& g, ObservedData* o) {
  StatusOr<std::map<std::string, npy::Array>> arrays = npy::readNpz(path);
  if (!arrays.ok()) return arrays.status();
  std::map<std::string, npy::Array>& z = *arrays;
  auto fail = [&](const std::string& m) { return Status::error(path + ": " + m); };
  const StatusOr<size_t> sem_rows = rowsOf(z, "semantics", 4), prob_rows = rowsOf(z, "probability", 0),
                         flow_rows = rowsOf(z, "flow", 6, false),
                         mask_rows = rowsOf(z, "observed_mask", 0, false);
  if (const Status st = firstFailure({&sem_rows, &prob_rows, &flow_rows, &mask_rows}); !st.ok())
    return fail(st.message);
  const size_t n = *sem_rows, np_ = *prob_rows, nf = *flow_rows;
  if (z.count("observed_mask")) {
    // The packed visibility mask (importer sets); absent = the whole grid is covered.
    const npy::Array& mask = z["observed_mask"];
    if (mask.descr != "|u1" && mask.descr != "<u1")
      return fail("array 'observed_mask' must be uint8 (bit-packed mask), not " + mask.descr);
    if (mask.size() != observedMaskBytes(g))
      return fail("array 'observed_mask' has " + std::to_string(mask.size()) + " bytes; the grid's " +
                  std::to_string(g.numVoxels()) + " cells need " + std::to_string(observedMaskBytes(g)));
    o->observed_mask = mask.data;
  }
  if (np_ != n) return fail("probability needs one value per semantics row");
  for (size_t r = 0; r < n; ++r) {
    const StatusOr<uint32_t> cell = cellIndexOfRow(z["semantics"], r, 4, g);
    if (!cell.ok()) return fail("semantics " + cell.status().message);
    const uint32_t idx = *cell;
    const int64_t label = z["semantics"].intAt(r * 4 + 3);
    if (!isKnownClass(int(label)) || label == 0)
      return fail("semantics row " + std::to_string(r) + ": class outside 1..16");
    o->voxels.push_back({idx, uint8_t(label), float(z["probability"].floatAt(r)), Eigen::Vector3f::Zero()});
  }
  if (const Status st = sortUnique(o->voxels); !st.ok()) return fail(st.message);
  for (size_t r = 0; r < nf; ++r) {
    const npy::Array& fl = z["flow"];
    const Eigen::Vector3i c(int(std::lround(fl.floatAt(r * 6))), int(std::lround(fl.floatAt(r * 6 + 1))),
                            int(std::lround(fl.floatAt(r * 6 + 2))));
    if (!g.containsCell(c)) return fail("flow row " + std::to_string(r) + " is outside the grid");
    const uint32_t idx = g.linearIndex(c);
    auto it = std::lower_bound(o->voxels.begin(), o->voxels.end(), idx,
                               [](const ObservedVoxel& v, uint32_t i) { return v.index < i; });
    if (it != o->voxels.end() && it->index == idx)
      it->flow = {float(fl.floatAt(r * 6 + 3)), float(fl.floatAt(r * 6 + 4)), float(fl.floatAt(r * 6 + 5))};
  }
  return Status::success();
}

template <typename T>
StatusOr<T> numberAt(const ordered_json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_number())
    return Status::error(std::string("manifest: '") + key + "' must be a number");
  return j[key].get<T>();
}

bool readVec3(const ordered_json& j, Eigen::Vector3f* v) {
  if (!j.is_array() || j.size() != 3) return false;
  for (int i = 0; i < 3; ++i) {
    if (!j[size_t(i)].is_number()) return false;
    (*v)[i] = j[size_t(i)].get<float>();
  }
  return true;
}

bool readTrajectory(const ordered_json& j, std::vector<Eigen::Vector2d>* out) {
  if (!j.is_array()) return false;
  for (const auto& p : j) {
    if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number()) return false;
    out->push_back({p[0].get<double>(), p[1].get<double>()});
  }
  return true;
}

}  // namespace

StatusOr<SequenceData> readSequence(const std::string& dir, const ReadOptions& options) {
  auto fail = [](std::string m) { return Status::error(std::move(m)); };
  const fs::path mpath = fs::path(dir) / "manifest.json";
  std::ifstream in(mpath);
  if (!in) return fail("cannot open " + mpath.string());
  ordered_json m;
  try {
    m = ordered_json::parse(in);
  } catch (const std::exception& e) {
    return fail(mpath.string() + ": not valid JSON: " + e.what());
  }
  SequenceData s;
  s.name = m.value("name", fs::path(dir).filename().string());
  s.layout = m.value("layout", "");
  if (m.contains("seed") && m["seed"].is_number_unsigned()) s.seed = m["seed"].get<uint64_t>();
  if (m.contains("index") && m["index"].is_number_unsigned()) s.index = m["index"].get<uint64_t>();
  if (!m.contains("grid") || !m["grid"].is_object()) return fail(mpath.string() + ": 'grid' is missing");
  Eigen::Vector3f dims_f;
  if (!readVec3(m["grid"]["origin"], &s.grid.origin) ||
      !readVec3(m["grid"]["voxel_size"], &s.grid.voxel_size) || !readVec3(m["grid"]["dims"], &dims_f))
    return fail(mpath.string() + ": grid needs origin, voxel_size and dims as 3 numbers each");
  s.grid.dims = dims_f.cast<int>();
  if (const Status st = s.grid.isValid(); !st.ok()) return fail(mpath.string() + ": " + st.message);
  const StatusOr<double> dt = numberAt<double>(m, "dt");
  const StatusOr<int> history = numberAt<int>(m, "history"), future = numberAt<int>(m, "future");
  for (const Status& st : {dt.status(), history.status(), future.status()})
    if (!st.ok()) return fail(mpath.string() + ": " + st.message);
  s.dt = *dt;
  s.history = *history;
  s.future = *future;
  if (!(s.dt > 0) || s.history < 0 || s.future < 1)
    return fail(mpath.string() + ": need dt > 0, history >= 0, future >= 1");
  if (m.contains("T_world_present") && !poseFromJson(m["T_world_present"], &s.T_world_present))
    return fail(mpath.string() + ": T_world_present must be 16 numbers (row-major 4x4)");
  if (!m.contains("frames") || !m["frames"].is_array()) return fail(mpath.string() + ": 'frames' is missing");
  for (const auto& fj : m["frames"]) {
    FrameData f;
    if (!fj.contains("t") || !fj["t"].is_number_integer() || !fj.contains("file") || !fj["file"].is_string())
      return fail(mpath.string() + ": every frame needs an integer 't' and a 'file'");
    f.t = fj["t"].get<int>();
    f.stamp = f.t * s.dt;
    if (fj.contains("stamp")) {
      if (!fj["stamp"].is_number() || !std::isfinite(fj["stamp"].get<double>()))
        return fail(mpath.string() + ": frame t = " + std::to_string(f.t) +
                    ": 'stamp' must be a finite number (s)");
      f.stamp = fj["stamp"].get<double>();
    }
    if (fj.contains("timestamp_us")) {
      if (!fj["timestamp_us"].is_number_integer())
        return fail(mpath.string() + ": frame t = " + std::to_string(f.t) +
                    ": 'timestamp_us' must be an integer");
      f.timestamp_us = fj["timestamp_us"].get<int64_t>();
    }
    if (fj.contains("T_world_ego")) poseFromJson(fj["T_world_ego"], &f.T_world_ego);
    if (Status st = readFrameFile((fs::path(dir) / fj["file"].get<std::string>()).string(), s.grid,
                                  options.require_instances, &f);
        !st.ok())
      return st;
    if (options.load_observed && fj.contains("observed") && fj["observed"].is_string()) {
      ObservedData o;
      o.t = f.t;
      if (Status st =
              readObservedFile((fs::path(dir) / fj["observed"].get<std::string>()).string(), s.grid, &o);
          !st.ok())
        return st;
      s.observed.push_back(std::move(o));
    }
    s.frames.push_back(std::move(f));
  }
  std::stable_sort(s.frames.begin(), s.frames.end(),
                   [](const FrameData& a, const FrameData& b) { return a.t < b.t; });
  for (size_t i = 1; i < s.frames.size(); ++i)
    if (!(s.frames[i].stamp > s.frames[i - 1].stamp))
      return fail(mpath.string() + ": frame stamps must increase with t (t = " +
                  std::to_string(s.frames[i].t) + " has stamp " + std::to_string(s.frames[i].stamp) +
                  " s, not after t = " + std::to_string(s.frames[i - 1].t) + ")");
  if (m.contains("ego_trajectory") && !readTrajectory(m["ego_trajectory"], &s.ego_trajectory))
    return fail(mpath.string() + ": ego_trajectory must be a list of [x, y]");
  if (m.contains("planned_trajectory")) {
    std::vector<Eigen::Vector2d> p;
    if (!readTrajectory(m["planned_trajectory"], &p))
      return fail(mpath.string() + ": planned_trajectory must be a list of [x, y]");
    s.planned_trajectory = p;
  }
  if (m.contains("ego_yaw") && m["ego_yaw"].is_array())
    for (const auto& y : m["ego_yaw"])
      if (y.is_number()) s.ego_yaw.push_back(y.get<double>());
  if (m.contains("actions") && m["actions"].is_array())
    for (const auto& a : m["actions"]) {
      EgoAction e;
      if (a.contains("velocity") && a["velocity"].is_array() && a["velocity"].size() == 2)
        e.velocity = {a["velocity"][0].get<double>(), a["velocity"][1].get<double>()};
      if (a.contains("delta") && a["delta"].is_array() && a["delta"].size() == 2)
        e.delta = {a["delta"][0].get<double>(), a["delta"][1].get<double>()};
      e.curvature = a.value("curvature", 0.0);
      s.actions.push_back(e);
    }
  if (m.contains("command") && m["command"].is_string()) {
    const auto c = commandFromName(m["command"].get<std::string>());
    if (!c) return fail(mpath.string() + ": command must be left, forward or right");
    s.command = *c;
  }
  return s;
}

StatusOr<std::vector<std::string>> listSequences(const std::string& root) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return Status::error(root + " is not a directory");
  for (const auto& e : fs::directory_iterator(root, ec))
    if (e.is_directory() && fs::exists(e.path() / "manifest.json"))
      out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  if (out.empty()) return Status::error(root + " holds no sequence (no sub-directory with a manifest.json)");
  return out;
}

}  // namespace occ4d::sim
