// Python bindings of occ4d::client (pybind11): `occ4d.Client` for queries and planning, and
// `occ4d.FramePublisher` for world models publishing forecasts. Arrays go in and out as NumPy
// arrays, copied once in C++ (no per-point Python work); the GIL is released while a call waits
// for the server. Client errors become occ4d.Error subclasses carrying the server's reason.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include "occ4d/client/client.hpp"
#include "occ4d/client/export.hpp"
#include "occ4d/client/publisher.hpp"

namespace py = pybind11;
using namespace occ4d;

namespace {

using F64Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using F32Array = py::array_t<float, py::array::c_style | py::array::forcecast>;
using I64Array = py::array_t<int64_t, py::array::c_style | py::array::forcecast>;

// Python exception classes, created at import (see PYBIND11_MODULE).
PyObject* g_error = nullptr;
PyObject* g_timeout = nullptr;
PyObject* g_no_server = nullptr;
PyObject* g_bad_request = nullptr;
PyObject* g_server_error = nullptr;
PyObject* g_cancelled = nullptr;
PyObject* g_not_ready = nullptr;
// occ4d.CheckResult: what check returns, a list of the trajectories' dicts (as before) with the
// attributes planner and learned_scores. Created at import (see PYBIND11_MODULE).
PyObject* g_check_result = nullptr;

client::Options makeOptions(int domain, double timeout_s, double connect_timeout_s,
                            const std::string& client_id) {
  if (!(timeout_s > 0))
    throw py::value_error("timeout must be > 0 seconds, got " + std::to_string(timeout_s));
  client::Options o;
  o.domain_id = domain;
  o.timeout = std::chrono::milliseconds(std::llround(timeout_s * 1000));
  o.connect_timeout = std::chrono::milliseconds(std::llround(connect_timeout_s * 1000));
  o.client_id = client_id;
  return o;
}

// (N, 3) float64 -> points; a single (3,) point is accepted too.
std::vector<Eigen::Vector3d> pointsOf(const F64Array& a, const char* what) {
  if (!(a.ndim() == 2 && a.shape(1) == 3) && !(a.ndim() == 1 && a.shape(0) == 3))
    throw py::value_error(std::string(what) + " must be an (N, 3) array of x, y, z, got shape " +
                          std::string(py::str(py::make_tuple(a.request().shape))));
  const size_t n = a.ndim() == 1 ? 1 : size_t(a.shape(0));
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(n);
  const double* d = a.data();
  for (size_t i = 0; i < n; ++i, d += 3) pts.emplace_back(d[0], d[1], d[2]);
  return pts;
}

Eigen::Vector3d vec3(const F64Array& a, const char* what) {
  if (a.size() != 3) throw py::value_error(std::string(what) + " must have 3 values");
  return {a.data()[0], a.data()[1], a.data()[2]};
}

template <class T>
py::array_t<T> empty(std::vector<py::ssize_t> shape) {
  return py::array_t<T>(shape);
}

py::array_t<double> matrix4(const Eigen::Isometry3d& T) {
  py::array_t<double> m({4, 4});
  auto r = m.mutable_unchecked<2>();
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) r(i, j) = T.matrix()(i, j);
  return m;
}

Eigen::Isometry3d isometryOf(const F64Array& a) {
  if (!(a.ndim() == 2 && a.shape(0) == 4 && a.shape(1) == 4))
    throw py::value_error("T_world_ego must be a 4x4 matrix");
  Eigen::Matrix4d m;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) m(i, j) = a.at(i, j);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = m.topLeftCorner<3, 3>();
  T.translation() = m.topRightCorner<3, 1>();
  return T;
}

client::PlanCommand commandOf(const std::string& c) {
  if (c == "left") return client::PlanCommand::kLeft;
  if (c == "forward") return client::PlanCommand::kForward;
  if (c == "right") return client::PlanCommand::kRight;
  if (c == "none" || c.empty()) return client::PlanCommand::kNone;
  throw py::value_error("command must be 'left', 'forward', 'right' or 'none', got '" + c + "'");
}

client::EgoInput egoOf(double speed, double curvature, double length, double width) {
  client::EgoInput e;
  e.speed = speed;
  e.curvature = curvature;
  e.length = length;
  e.width = width;
  return e;
}

// Waypoints as an (K, 7) array: t, x, y, heading, speed, collision (0/1), clearance.
py::array_t<double> waypointArray(const std::vector<client::PlanWaypoint>& w) {
  py::array_t<double> a({py::ssize_t(w.size()), py::ssize_t(7)});
  auto r = a.mutable_unchecked<2>();
  for (size_t i = 0; i < w.size(); ++i) {
    const auto& p = w[i];
    const double row[7] = {p.t, p.x, p.y, p.heading, p.speed, p.collision ? 1.0 : 0.0, p.clearance};
    for (int j = 0; j < 7; ++j) r(py::ssize_t(i), j) = row[j];
  }
  return a;
}

py::dict costDict(const client::CostTerms& c) {
  py::dict d;
  d["safety"] = c.safety, d["headway"] = c.headway, d["road"] = c.road, d["volume"] = c.volume;
  d["comfort"] = c.comfort, d["progress"] = c.progress, d["total"] = c.total;
  return d;
}

py::dict trajectoryDict(const client::EvaluatedTrajectory& t) {
  py::dict d;
  d["waypoints"] = waypointArray(t.waypoints);
  d["cost"] = costDict(t.cost);
  d["first_collision_t"] = t.first_collision_t ? py::cast(*t.first_collision_t) : py::none();
  d["candidate_index"] = t.candidate_index;
  return d;
}

// Everything below waits on DDS: let other Python threads run meanwhile.
template <class F>
auto withoutGil(F&& f) {
  py::gil_scoped_release release;
  return f();
}

class PyClient {
 public:
  PyClient(int domain, double timeout_s, double connect_timeout_s, const std::string& client_id)
      : options_(makeOptions(domain, timeout_s, connect_timeout_s, client_id)),
        client_(withoutGil([&] { return std::make_unique<client::Client>(options_); })) {}

  py::dict status() {
    const client::Status s = withoutGil([&] { return client_->status(); });
    py::dict d;
    d["version"] = s.version;
    d["uptime_s"] = s.uptime_s;
    d["newest_stamp"] = s.newest_stamp;
    d["T_world_ego"] = matrix4(s.newest_T_world_ego);
    d["layer_dt"] = s.layer_dt;
    d["resolution"] = s.resolution;
    d["frames_fused"] = s.frames_fused;
    d["frames_rejected"] = s.frames_rejected;
    d["observations_received"] = s.observations_received;
    d["queries_served"] = s.queries_served;
    d["fuse_ms_last"] = s.fuse_ms_last;
    d["fuse_ms_mean"] = s.fuse_ms_mean;
    d["rejected"] = s.rejected;
    py::list layers;
    for (const auto& l : s.layers) {
      py::dict ld;
      ld["key"] = l.key, ld["t"] = l.t, ld["voxels"] = l.voxels, ld["coverages"] = l.coverages;
      layers.append(ld);
    }
    d["layers"] = layers;
    return d;
  }

  py::dict occupancy(const F64Array& points, double t, bool relative, bool ego) {
    const auto pts = pointsOf(points, "points");
    const auto answers = withoutGil([&] { return client_->occupancy(pts, {t, relative, ego}); });
    const auto n = py::ssize_t(answers.size());
    auto state = empty<uint8_t>({n});
    auto prob = empty<float>({n});
    auto cls = empty<uint8_t>({n});
    uint8_t* s = state.mutable_data();
    float* p = prob.mutable_data();
    uint8_t* c = cls.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) {
      s[i] = uint8_t(answers[size_t(i)].state);
      p[i] = answers[size_t(i)].probability;
      c[i] = answers[size_t(i)].cls;
    }
    py::dict d;
    d["state"] = state, d["probability"] = prob, d["cls"] = cls;
    return d;
  }

  py::dict box(const F64Array& lo, const F64Array& hi, double t, bool relative, bool ego,
               uint32_t max_voxels) {
    const Eigen::Vector3d a = vec3(lo, "min_corner"), b = vec3(hi, "max_corner");
    const client::BoxAnswer ans = withoutGil([&] {
      return client_->box(a, b, {t, relative, ego}, max_voxels);
    });
    const auto n = py::ssize_t(ans.voxels.size());
    auto centers = empty<double>({n, 3});
    auto prob = empty<float>({n});
    auto cls = empty<uint8_t>({n});
    double* c = centers.mutable_data();
    for (py::ssize_t i = 0; i < n; ++i) {
      const auto& v = ans.voxels[size_t(i)];
      c[3 * i] = v.center.x(), c[3 * i + 1] = v.center.y(), c[3 * i + 2] = v.center.z();
      prob.mutable_data()[i] = v.probability;
      cls.mutable_data()[i] = v.cls;
    }
    py::dict d;
    d["centers"] = centers, d["probability"] = prob, d["cls"] = cls;
    d["t_abs"] = ans.t_abs, d["voxel_size"] = ans.voxel_size, d["truncated"] = ans.truncated;
    return d;
  }

  py::dict flow(const F64Array& points, double t, bool relative, bool ego, double follow_dt) {
    const auto pts = pointsOf(points, "points");
    const auto answers = withoutGil([&] { return client_->flow(pts, {t, relative, ego}, follow_dt); });
    const auto n = py::ssize_t(answers.size());
    auto state = empty<uint8_t>({n});
    auto cls = empty<uint8_t>({n});
    auto prob = empty<float>({n});
    auto flow = empty<double>({n, 3});
    auto vel = empty<double>({n, 3});
    auto valid = empty<bool>({n});
    auto future = empty<double>({n, 3});
    for (py::ssize_t i = 0; i < n; ++i) {
      const auto& a = answers[size_t(i)];
      state.mutable_data()[i] = uint8_t(a.state);
      cls.mutable_data()[i] = a.cls;
      prob.mutable_data()[i] = a.probability;
      valid.mutable_data()[i] = a.future_valid;
      for (int k = 0; k < 3; ++k) {
        flow.mutable_data()[3 * i + k] = a.flow[k];
        vel.mutable_data()[3 * i + k] = a.velocity[k];
        future.mutable_data()[3 * i + k] = a.future_position[k];
      }
    }
    py::dict d;
    d["state"] = state, d["cls"] = cls, d["probability"] = prob, d["flow"] = flow, d["velocity"] = vel;
    d["future_valid"] = valid, d["future_position"] = future;
    return d;
  }

  py::dict plan(const std::string& command, uint32_t horizon, uint32_t top_k, double speed, double curvature,
                double length, double width, const std::optional<std::map<std::string, double>>& weights) {
    client::PlanRequest r;
    r.ego = egoOf(speed, curvature, length, width);
    r.command = commandOf(command);
    r.horizon_steps = horizon;
    r.top_k = top_k;
    if (weights) {
      client::CostWeights w;
      for (const auto& [k, v] : *weights)
        if (!client::setCostWeight(w, k, v))
          throw py::value_error("unknown cost weight '" + k + "' (" + client::costWeightNameList() + ")");
      r.weights = w;
    }
    const client::PlanAnswer a = withoutGil([&] { return client_->plan(r); });
    py::dict d;
    d["t0"] = a.t0;
    d["T_world_ego"] = matrix4(a.T_world_ego);
    d["best"] = trajectoryDict(a.best);
    py::list alts;
    for (const auto& t : a.alternatives) alts.append(trajectoryDict(t));
    d["alternatives"] = alts;
    d["candidates_sampled"] = a.candidates_sampled;
    d["candidates_evaluated"] = a.candidates_evaluated;
    d["plan_ms"] = a.plan_ms;
    d["planner"] = a.planner;
    return d;
  }

  // trajectories: (T, K, 3) [t, x, y] or (T, K, 5) [t, x, y, heading, speed], newest ego frame.
  py::object check(const F64Array& trajectories, double speed, double curvature, double length,
                   double width) {
    if (trajectories.ndim() != 3 || (trajectories.shape(2) != 3 && trajectories.shape(2) != 5))
      throw py::value_error(
          "trajectories must be a (T, K, 3) array of t, x, y or (T, K, 5) with heading, speed");
    const auto T = size_t(trajectories.shape(0)), K = size_t(trajectories.shape(1)),
               C = size_t(trajectories.shape(2));
    std::vector<std::vector<client::PlanWaypoint>> trajs(T, std::vector<client::PlanWaypoint>(K));
    const double* p = trajectories.data();
    for (size_t i = 0; i < T; ++i)
      for (size_t k = 0; k < K; ++k, p += C) {
        auto& w = trajs[i][k];
        w.t = p[0], w.x = p[1], w.y = p[2];
        if (C == 5) w.heading = p[3], w.speed = p[4];
      }
    const auto ego = egoOf(speed, curvature, length, width);
    const client::CheckAnswer out = withoutGil([&] { return client_->check(trajs, ego); });
    py::list l;
    for (const auto& t : out.results) l.append(trajectoryDict(t));
    py::object result = py::reinterpret_borrow<py::object>(g_check_result)(l);
    result.attr("planner") = out.planner;
    auto scores = empty<double>({py::ssize_t(out.learned_scores.size())});
    std::copy(out.learned_scores.begin(), out.learned_scores.end(), scores.mutable_data());
    result.attr("learned_scores") = scores;
    return result;
  }

  py::dict rollout(uint32_t steps, const std::string& command, uint32_t horizon, double speed,
                   double curvature, double length, double width) {
    const auto ego = egoOf(speed, curvature, length, width);
    const auto cmd = commandOf(command);
    const client::RolloutAnswer a = withoutGil([&] { return client_->rollout(ego, cmd, steps, horizon); });
    py::list st;
    for (const auto& s : a.steps) {
      py::dict d;
      d["t"] = s.t, d["x"] = s.x, d["y"] = s.y, d["yaw"] = s.yaw;
      d["plan"] = trajectoryDict(s.plan);
      d["forecast_voxels"] = s.forecast_voxels;
      st.append(d);
    }
    py::dict d;
    d["steps"] = st;
    d["executed"] = waypointArray(a.executed);
    d["planner"] = a.planner;
    return d;
  }

  std::vector<std::string> exportLayers(const std::optional<std::vector<int64_t>>& layers, bool relative,
                                        bool ego, const std::vector<std::string>& formats,
                                        const std::string& prefix, double timeout_s) {
    client::ExportOptions o;
    if (layers) o.keys = *layers;
    o.relative = relative;
    o.ego_frame = ego;
    o.formats = formats;
    o.prefix = prefix;
    return withoutGil([&] {
      client::ExportClient ec(options_, std::chrono::milliseconds(std::llround(timeout_s * 1000)));
      return ec.exportLayers(o);
    });
  }

  const std::string& id() const { return client_->id(); }

  // The C++ client's own round trip for the overhead bench (python/bench_query.py): n single-point
  // occupancy calls timed in C++ on this client, no Python between them. Seconds per call.
  py::array_t<double> timeCppOccupancy(const F64Array& point, int n) {
    const std::vector<Eigen::Vector3d> pts{vec3(point, "point")};
    std::vector<double> dt(size_t(std::max(n, 0)));
    withoutGil([&] {
      for (double& d : dt) {
        const auto t0 = std::chrono::steady_clock::now();
        client_->occupancy(pts, {0.0, true, false});
        d = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      }
      return 0;
    });
    py::array_t<double> out(py::ssize_t(dt.size()));
    std::copy(dt.begin(), dt.end(), out.mutable_data());
    return out;
  }

 private:
  client::Options options_;
  std::unique_ptr<client::Client> client_;
};

// Sparse step arrays of the sequence format -> one OccupancyGrid.
OccupancyGrid gridOf(const GridSpec& grid, const py::handle& step, size_t j) {
  const auto where = [&] { return "step " + std::to_string(j) + ": "; };
  py::dict d = py::reinterpret_borrow<py::dict>(step);
  if (!d.contains("semantics"))
    throw py::value_error(where() + "needs 'semantics' ((N, 4) int [x, y, z, label])");
  const I64Array sem = d["semantics"].cast<I64Array>();
  if (sem.ndim() != 2 || sem.shape(1) != 4)
    throw py::value_error(where() + "'semantics' must have shape (N, 4) [x, y, z, label]");
  const auto n = size_t(sem.shape(0));
  OccupancyGrid g;
  g.voxels.resize(n);
  const int64_t* s = sem.data();
  std::unordered_map<uint32_t, size_t> row_of;
  const bool has_flow = d.contains("flow") && !d["flow"].is_none();
  if (has_flow) row_of.reserve(n);
  for (size_t i = 0; i < n; ++i, s += 4) {
    const Eigen::Vector3i c{static_cast<int>(s[0]), static_cast<int>(s[1]), static_cast<int>(s[2])};
    // Out-of-grid cells and bad labels are the server's to refuse (with its reason), but a
    // negative or huge cell cannot be put into a linear index at all.
    if (!grid.containsCell(c))
      throw py::value_error(where() + "semantics row " + std::to_string(i) + " cell (" +
                            std::to_string(c.x()) + ", " + std::to_string(c.y()) + ", " +
                            std::to_string(c.z()) + ") is outside the grid");
    VoxelReport& v = g.voxels[i];
    v.index = grid.linearIndex(c);
    v.cls = uint8_t(std::clamp<int64_t>(s[3], 0, 255));
    if (has_flow) row_of.emplace(v.index, i);
  }
  if (d.contains("probability") && !d["probability"].is_none()) {
    const F32Array p = d["probability"].cast<F32Array>();
    if (size_t(p.size()) != n)
      throw py::value_error(where() + "'probability' needs one value per semantics row");
    for (size_t i = 0; i < n; ++i) g.voxels[i].probability = p.data()[i];
  }
  if (has_flow) {
    const F32Array f = d["flow"].cast<F32Array>();
    if (f.ndim() != 2 || f.shape(1) != 6)
      throw py::value_error(where() + "'flow' must have shape (K, 6) [x, y, z, fx, fy, fz]");
    const float* r = f.data();
    for (py::ssize_t k = 0; k < f.shape(0); ++k, r += 6) {
      const Eigen::Vector3i c{static_cast<int>(r[0]), static_cast<int>(r[1]), static_cast<int>(r[2])};
      const auto it = grid.containsCell(c) ? row_of.find(grid.linearIndex(c)) : row_of.end();
      if (it == row_of.end())
        throw py::value_error(where() + "flow row " + std::to_string(k) +
                              " is for a cell not in 'semantics'");
      g.voxels[it->second].flow = Eigen::Vector3f(r[3], r[4], r[5]);
    }
  }
  if (d.contains("free_probability")) g.free_probability = d["free_probability"].cast<float>();
  return g;
}

GridSpec gridSpecOf(const py::dict& grid) {
  GridSpec g;
  const auto get3f = [&](const char* k, Eigen::Vector3f* v) {
    if (!grid.contains(k)) throw py::value_error(std::string("grid needs '") + k + "'");
    const auto a = grid[k].cast<std::vector<double>>();
    if (a.size() != 3) throw py::value_error(std::string("grid '") + k + "' needs 3 values");
    *v = Eigen::Vector3f(float(a[0]), float(a[1]), float(a[2]));
  };
  get3f("origin", &g.origin);
  get3f("voxel_size", &g.voxel_size);
  if (!grid.contains("dims")) throw py::value_error("grid needs 'dims'");
  const auto dims = grid["dims"].cast<std::vector<int>>();
  if (dims.size() != 3) throw py::value_error("grid 'dims' needs 3 values");
  g.dims = Eigen::Vector3i(dims[0], dims[1], dims[2]);
  if (const Status st = g.isValid(); !st.ok()) throw py::value_error("grid: " + st.message);
  return g;
}

class PyFramePublisher {
 public:
  PyFramePublisher(int domain, double timeout_s, const std::string& source_id)
      : source_id_(source_id), pub_(withoutGil([&] {
          return std::make_unique<client::FramePublisher>(makeOptions(domain, timeout_s, 0.0, ""));
        })) {}

  bool waitForServer(double timeout_s) {
    return withoutGil(
        [&] { return pub_->waitForServer(std::chrono::milliseconds(std::llround(timeout_s * 1000))); });
  }

  // One forecast: steps[j] holds the arrays of time stamp + j * dt.
  uint64_t publishForecast(double stamp, const F64Array& T_world_ego, const py::dict& grid,
                           const py::list& steps, double dt, std::optional<uint64_t> sequence) {
    ForecastFrame f;
    f.source_id = source_id_;
    f.sequence = sequence ? *sequence : next_sequence_;
    next_sequence_ = f.sequence + 1;
    f.stamp = stamp;
    f.dt = dt;
    f.T_world_ego = isometryOf(T_world_ego);
    f.grid = gridSpecOf(grid);
    for (size_t j = 0; j < steps.size(); ++j) {
      ForecastStep s;
      s.j = uint32_t(j);
      s.occupancy = gridOf(f.grid, steps[j], j);
      f.steps.push_back(std::move(s));
    }
    withoutGil([&] {
      pub_->publish(f);
      return 0;
    });
    return f.sequence;
  }

  // One observed timestep (for the server's own forecaster; plan rollouts need them).
  uint64_t publishObservation(double stamp, const F64Array& T_world_ego, const py::dict& grid,
                              const py::dict& arrays, std::optional<uint64_t> sequence) {
    ObservedFrame f;
    f.stamp = stamp;
    f.T_world_ego = isometryOf(T_world_ego);
    f.grid = gridSpecOf(grid);
    f.occupancy = gridOf(f.grid, arrays, 0);
    const uint64_t seq = sequence ? *sequence : next_observation_;
    next_observation_ = seq + 1;
    withoutGil([&] {
      pub_->publish(f, source_id_, seq);
      return 0;
    });
    return seq;
  }

 private:
  std::string source_id_;
  uint64_t next_sequence_ = 0, next_observation_ = 0;
  std::unique_ptr<client::FramePublisher> pub_;
};

}  // namespace

PYBIND11_MODULE(occ4d, m) {
  m.doc() = "occ4d: 4D occupancy server client (queries, planning, export) and forecast publisher";

  static py::exception<client::Error> base(m, "Error");
  g_error = base.ptr();
  static py::exception<client::Error> timeout(m, "TimeoutError", g_error);
  static py::exception<client::Error> no_server(m, "NoServerError", g_error);
  static py::exception<client::Error> bad_request(m, "BadRequestError", g_error);
  static py::exception<client::Error> server_error(m, "ServerError", g_error);
  static py::exception<client::Error> cancelled(m, "CancelledError", g_error);
  static py::exception<client::Error> not_ready(m, "NotReadyError", g_error);
  g_timeout = timeout.ptr(), g_no_server = no_server.ptr(), g_bad_request = bad_request.ptr();
  g_server_error = server_error.ptr(), g_cancelled = cancelled.ptr(), g_not_ready = not_ready.ptr();

  {
    py::dict attrs;
    attrs["__module__"] = "occ4d";
    attrs["__doc__"] =
        "What Client.check returns: a list with one dict per trajectory, and the attributes planner (the "
        "server's planner that scored them, e.g. 'learned' or 'ego-speed') and learned_scores (float64 "
        "array, one per trajectory when the learned scorer scored them, else empty).";
    py::object type = py::module_::import("builtins").attr("type");
    py::object list_type = py::reinterpret_borrow<py::object>(reinterpret_cast<PyObject*>(&PyList_Type));
    py::object cls = type("CheckResult", py::make_tuple(list_type), attrs);
    m.attr("CheckResult") = cls;
    g_check_result = cls.release().ptr();  // kept for the life of the interpreter
  }
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const client::Error& e) {
      PyObject* type = g_error;
      switch (e.kind()) {
        case client::Error::Kind::kTimeout:
          type = g_timeout;
          break;
        case client::Error::Kind::kNoServer:
          type = g_no_server;
          break;
        case client::Error::Kind::kBadRequest:
          type = g_bad_request;
          break;
        case client::Error::Kind::kServer:
          type = g_server_error;
          break;
        case client::Error::Kind::kCancelled:
          type = g_cancelled;
          break;
        case client::Error::Kind::kNotReady:
          type = g_not_ready;
          break;
      }
      PyErr_SetString(type, e.what());
    }
  });

  m.attr("UNKNOWN") = 0;
  m.attr("FREE") = 1;
  m.attr("OCCUPIED") = 2;

  py::class_<PyClient>(m, "Client", "Synchronous calls to an occ4d-server over Cyclone DDS.")
      .def(py::init<int, double, double, const std::string&>(), py::arg("domain") = 0,
           py::arg("timeout") = 2.0, py::arg("connect_timeout") = 0.0, py::arg("client_id") = "",
           "Joins the DDS domain and waits for a server (raises NoServerError). Timeouts in seconds.")
      .def_property_readonly("id", &PyClient::id)
      .def("_time_cpp_occupancy", &PyClient::timeCppOccupancy, py::arg("point"), py::arg("n"),
           "Bench helper: seconds per single-point occupancy call, n calls timed in C++.")
      .def("status", &PyClient::status, "Server health as a dict (frames fused/rejected, layers, ...).")
      .def("occupancy", &PyClient::occupancy, py::arg("points"), py::arg("t") = 0.0,
           py::arg("relative") = true, py::arg("ego") = false,
           "points (N, 3): dict of state (uint8: UNKNOWN/FREE/OCCUPIED), probability (float32), cls (uint8).")
      .def(
          "box", &PyClient::box, py::arg("min_corner"), py::arg("max_corner"), py::arg("t") = 0.0,
          py::arg("relative") = true, py::arg("ego") = false, py::arg("max_voxels") = 100000,
          "Occupied voxels in a box: dict of centers (M, 3), probability, cls, t_abs, voxel_size, truncated.")
      .def("flow", &PyClient::flow, py::arg("points"), py::arg("t") = 0.0, py::arg("relative") = true,
           py::arg("ego") = false, py::arg("follow") = 0.0,
           "Backward flow, velocity and (follow > 0) the future position of each point's object.")
      .def("plan", &PyClient::plan, py::arg("command") = "none", py::arg("horizon") = 0, py::arg("top_k") = 3,
           py::arg("speed") = -1.0, py::arg("curvature") = 0.0, py::arg("length") = 0.0,
           py::arg("width") = 0.0, py::arg("weights") = py::none(),
           "The safest sampled trajectory; waypoints as (K, 7) arrays [t, x, y, heading, speed, collision, "
           "clearance].")
      .def("check", &PyClient::check, py::arg("trajectories"), py::arg("speed") = -1.0,
           py::arg("curvature") = 0.0, py::arg("length") = 0.0, py::arg("width") = 0.0,
           "Cost and collisions of trajectories (T, K, 3|5) in the newest ego frame: a CheckResult (a list "
           "of one dict per trajectory) with .planner and .learned_scores.")
      .def("rollout", &PyClient::rollout, py::arg("steps") = 3, py::arg("command") = "none",
           py::arg("horizon") = 4, py::arg("speed") = -1.0, py::arg("curvature") = 0.0,
           py::arg("length") = 0.0, py::arg("width") = 0.0)
      .def("export", &PyClient::exportLayers, py::arg("layers") = py::none(), py::arg("relative") = false,
           py::arg("ego") = false, py::arg("formats") = std::vector<std::string>{"pcd"},
           py::arg("prefix") = "", py::arg("timeout") = 60.0,
           "Writes layers under the server's export_dir; returns the files written.");

  py::class_<PyFramePublisher>(m, "FramePublisher",
                               "Publishes forecasts to occ4d-server (a world model's output).")
      .def(py::init<int, double, const std::string&>(), py::arg("domain") = 0, py::arg("timeout") = 2.0,
           py::arg("source_id") = "python")
      .def("wait_for_server", &PyFramePublisher::waitForServer, py::arg("timeout") = 5.0)
      .def(
          "publish_forecast", &PyFramePublisher::publishForecast, py::arg("stamp"), py::arg("T_world_ego"),
          py::arg("grid"), py::arg("steps"), py::arg("dt") = 0.5, py::arg("sequence") = py::none(),
          "steps: one dict per future step j with the sequence format's arrays: semantics (N, 4) "
          "[x, y, z, label], optional probability (N,), flow (K, 6) [x, y, z, fx, fy, fz], free_probability. "
          "grid: dict(origin, voxel_size, dims). Returns the sequence number sent.")
      .def("publish_observation", &PyFramePublisher::publishObservation, py::arg("stamp"),
           py::arg("T_world_ego"), py::arg("grid"), py::arg("arrays"), py::arg("sequence") = py::none(),
           "One observed timestep for the server's forecaster: arrays as one forecast step's.");
}
