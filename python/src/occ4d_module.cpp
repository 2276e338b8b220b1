// Python bindings of occ4d::client (pybind11): `occ4d.Client` for queries, planning, export and
// render (client::Client and client::ExportClient in one object), `occ4d.CancelToken` to stop
// planning calls, and `occ4d.FramePublisher` for world models publishing forecasts. Arrays go in and out as
// NumPy arrays, copied once in C++ (no per-point Python work); the GIL is released while a call waits for the
// server. Client errors become occ4d.Error subclasses carrying the server's reason.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <future>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <unordered_map>
#include <vector>

#include "occ4d/client/client.hpp"
#include "occ4d/client/export.hpp"
#include "occ4d/client/publisher.hpp"
#include "occ4d/model/validation.hpp"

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

/// The longest wait any call takes (the C++ client's bound: client::Options).
constexpr double kMaxTimeoutSeconds = 24 * 3600;

/// A timeout argument named `name` in seconds, as milliseconds: a finite number in 0 .. 24 h (above
/// 0 unless `zero_ok`), else ValueError naming it. Before, inf, NaN or 1e300 went through
/// llround unchecked (undefined: "within -9223372036854775808 ms"), and a negative value as is.
std::chrono::milliseconds millisecondsOf(double seconds, const char* name, bool zero_ok = true) {
  const auto shown = [&] {
    std::ostringstream s;
    s << seconds;
    return s.str();
  };
  if (!std::isfinite(seconds) || seconds < 0 || (!zero_ok && seconds == 0) || seconds > kMaxTimeoutSeconds)
    throw py::value_error(std::string(name) + " must be a finite number of seconds, " +
                          (zero_ok ? "0" : "above 0") + " to 86400 (24 h), got " + shown());
  return std::chrono::milliseconds(std::llround(seconds * 1000));
}

client::Options makeOptions(int domain, double timeout_s, double connect_timeout_s,
                            const std::string& client_id, bool builtin_config) {
  client::Options o;
  o.domain_id = domain;
  o.timeout = millisecondsOf(timeout_s, "timeout", false);
  o.connect_timeout = millisecondsOf(connect_timeout_s, "connect_timeout");
  o.client_id = client_id;
  o.builtin_config = builtin_config;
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

std::string shapeOf(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

Eigen::Isometry3d isometryOf(const F64Array& a) {
  if (!(a.ndim() == 2 && a.shape(0) == 4 && a.shape(1) == 4))
    throw py::value_error("T_world_ego must be a 4x4 matrix, got shape " + shapeOf(a));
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

// A planning call (plan, check, rollout) that can be stopped while it waits: by `cancel` (an
// occ4d.CancelToken, cancelled from another Python thread) and by Ctrl-C. The C++ call runs on a
// worker thread with a token of its own, which this thread cancels when `cancel` is or when a
// signal handler raises (Python runs signal handlers only in the main thread, and only when it
// gets the GIL back: a call blocked in C++ for its whole length would sit through Ctrl-C). The
// server is then asked to drop the request, as the C++ client does for a cancelled call; the
// KeyboardInterrupt is raised once the call has ended.
template <class F>
auto cancellable(const client::CancelToken* cancel, F&& call) {
  client::CancelToken own;
  if (cancel && cancel->cancelled()) own.cancel();
  auto result = std::async(std::launch::async, [&] { return call(&own); });
  constexpr auto kPoll = std::chrono::milliseconds(20);
  for (;;) {
    if (withoutGil([&] { return result.wait_for(kPoll) == std::future_status::ready; })) return result.get();
    if (cancel && cancel->cancelled()) own.cancel();
    if (PyErr_CheckSignals() != 0) {
      own.cancel();
      withoutGil([&] {
        result.wait();
        return 0;
      });
      throw py::error_already_set();
    }
  }
}

// One layer selection (export, render): None = the server's default; else integer keys.
std::vector<int64_t> layerKeysOf(const std::optional<std::vector<int64_t>>& layers) {
  return layers ? *layers : std::vector<int64_t>{};
}

// Writes `bytes` to the path `out` (str or os.PathLike), making its parent directories, with
// Python's own file errors (PermissionError, IsADirectoryError, ...).
void writeFile(const py::object& out, const py::bytes& bytes) {
  const py::object path = py::module_::import("pathlib").attr("Path")(out);
  path.attr("parent").attr("mkdir")(py::arg("parents") = true, py::arg("exist_ok") = true);
  path.attr("write_bytes")(bytes);
}

py::bytes bytesOf(const std::vector<uint8_t>& v) {
  return py::bytes(reinterpret_cast<const char*>(v.data()), v.size());
}

bool endsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

class PyClient {
 public:
  PyClient(int domain, double timeout_s, double connect_timeout_s, const std::string& client_id,
           bool builtin_config)
      : options_(makeOptions(domain, timeout_s, connect_timeout_s, client_id, builtin_config)),
        client_(withoutGil([&] { return std::make_unique<client::Client>(options_); })) {}

  py::dict status() {
    const client::ServerStatus s = withoutGil([&] { return client_->status(); });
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
    d["cancelled_queued"] = s.cancelled_queued;
    d["cancelled_running"] = s.cancelled_running;
    d["fuse_ms_last"] = s.fuse_ms_last;
    d["fuse_ms_mean"] = s.fuse_ms_mean;
    d["forecast_ms_last"] = s.forecast_ms_last;
    d["rejected"] = s.rejected;
    d["requests_refused"] = s.requests_refused;
    d["bad_client_ids"] = s.bad_client_ids;
    d["worker_failures"] = s.worker_failures;
    d["cancels_refused"] = s.cancels_refused;
    d["planning_queued"] = s.planning_queued;
    d["planning_running"] = s.planning_running;
    d["heartbeats_ignored"] = s.heartbeats_ignored;
    d["queries_queued"] = s.queries_queued;
    d["queries_running"] = s.queries_running;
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
                double length, double width, const std::optional<std::map<std::string, double>>& weights,
                const client::CancelToken* cancel) {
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
    const client::PlanAnswer a =
        cancellable(cancel, [&](const client::CancelToken* c) { return client_->plan(r, c); });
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
  py::object check(const F64Array& trajectories, double speed, double curvature, double length, double width,
                   const client::CancelToken* cancel) {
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
    const client::CheckAnswer out =
        cancellable(cancel, [&](const client::CancelToken* c) { return client_->check(trajs, ego, c); });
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
                   double curvature, double length, double width, const client::CancelToken* cancel) {
    const auto ego = egoOf(speed, curvature, length, width);
    const auto cmd = commandOf(command);
    const client::RolloutAnswer a = cancellable(
        cancel, [&](const client::CancelToken* c) { return client_->rollout(ego, cmd, steps, horizon, c); });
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

  // Files the server wrote (a list of str), or with `stream` the layers' file bytes (a list of
  // dict key, t, format, bytes; with `out` also written there as `occ4d export --stream --out`
  // names them, and "path" added).
  py::list exportLayers(const std::optional<std::vector<int64_t>>& layers, bool relative, bool ego,
                        const std::vector<std::string>& formats, const std::string& prefix, double timeout_s,
                        bool stream, const py::object& out) {
    if (!stream && !out.is_none())
      throw py::value_error(
          "export: out is where stream=True writes the streamed files; without stream the "
          "server writes them under its export_dir");
    client::ExportOptions o;
    o.keys = layerKeysOf(layers);
    o.relative = relative;
    o.ego_frame = ego;
    o.formats = formats;
    o.prefix = prefix;
    const auto exporter = exportClient(timeout_s);
    py::list result;
    if (!stream) {
      for (const auto& f : withoutGil([&] { return exporter->exportLayers(o); })) result.append(f);
      return result;
    }
    const std::vector<client::StreamedLayer> streamed = withoutGil([&] { return exporter->streamLayers(o); });
    const py::object dir = out.is_none() ? out : py::module_::import("pathlib").attr("Path")(out);
    for (const auto& l : streamed) {
      py::dict d;
      const py::bytes bytes = bytesOf(l.bytes);
      d["key"] = l.key, d["t"] = l.t, d["format"] = l.format, d["bytes"] = bytes;
      if (!dir.is_none()) {
        const py::object path =
            dir.attr("__truediv__")(client::streamedFileName(prefix, l, formats.size() > 1));
        writeFile(path, bytes);
        d["path"] = py::str(path);
      }
      result.append(d);
    }
    return result;
  }

  // The image as a dict of bytes and mime; with `out` also written there. mode None: "gif" when
  // `out` ends in .gif, else "bev" (as `occ4d render`).
  py::dict renderImage(const std::optional<std::vector<int64_t>>& layers, bool relative,
                       const std::optional<std::string>& mode, double range_m, double px_per_m,
                       const py::object& out, double timeout_s) {
    const std::string out_name = out.is_none() ? "" : std::string(py::str(out));
    const bool gif_name = endsWith(out_name, ".gif");
    client::RenderOptions o;
    o.keys = layerKeysOf(layers);
    o.relative = relative;
    o.mode = mode ? *mode : (gif_name ? "gif" : "bev");
    o.range_m = range_m;
    o.px_per_m = px_per_m;
    if (!out.is_none() && (o.mode == "gif") != gif_name)
      throw py::value_error("render mode '" + o.mode + "' makes a " + (o.mode == "gif" ? "GIF" : "PNG") +
                            "; name the output ." + (o.mode == "gif" ? "gif" : "png") + " (got '" + out_name +
                            "')");
    const auto exporter = exportClient(timeout_s);
    const client::RenderedImage img = withoutGil([&] { return exporter->renderImage(o); });
    const py::bytes bytes = bytesOf(img.bytes);
    if (!out.is_none()) writeFile(out, bytes);
    py::dict d;
    d["bytes"] = bytes, d["mime"] = img.mime;
    return d;
  }

  py::bytes render(const std::optional<std::vector<int64_t>>& layers, bool relative,
                   const std::optional<std::string>& mode, double range_m, double px_per_m,
                   const py::object& out, double timeout_s) {
    return renderImage(layers, relative, mode, range_m, px_per_m, out, timeout_s)["bytes"].cast<py::bytes>();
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
  // The export and render calls' client, made at the first such call (most scripts never make
  // one) and again when a call asks for another timeout. Shared: a call in another thread keeps
  // the one it uses.
  // The GIL is let go before the lock is taken: a thread holding the lock while it waits for
  // discovery must get the GIL back afterwards.
  std::shared_ptr<client::ExportClient> exportClient(double timeout_s) {
    const auto call_timeout = millisecondsOf(timeout_s, "timeout", false);
    return withoutGil([&] {
      const std::lock_guard<std::mutex> lock(export_mutex_);
      if (!exporter_ || exporter_timeout_ != call_timeout) {
        exporter_ = std::make_shared<client::ExportClient>(options_, call_timeout);
        exporter_timeout_ = call_timeout;
      }
      return exporter_;
    });
  }

  client::Options options_;
  std::unique_ptr<client::Client> client_;
  std::mutex export_mutex_;
  std::shared_ptr<client::ExportClient> exporter_;
  std::chrono::milliseconds exporter_timeout_{0};
};

// ---- Frames from Python: every argument checked for type and shape here (TypeError /
// ValueError naming it), the frame's content then by the server's own validation in
// client::FramePublisher::publish (occ4d.BadRequestError with the server's reason).

std::string typeName(const py::handle& o) { return py::str(py::type::handle_of(o).attr("__name__")); }

// numpy.asarray(obj), or TypeError naming `what` and what it should be.
py::array arrayOf(const py::handle& obj, const std::string& what, const std::string& expected) {
  if (obj.is_none() || py::isinstance<py::str>(obj) || py::isinstance<py::dict>(obj))
    throw py::type_error(what + " must be " + expected + ", got " + typeName(obj));
  try {
    return py::module_::import("numpy").attr("asarray")(obj);
  } catch (py::error_already_set& e) {
    throw py::type_error(what + " must be " + expected +
                         " (numpy cannot make an array of it: " + std::string(py::str(e.value())) + ")");
  }
}

// Numbers of any real dtype as float64 (bools, strings and objects refused by name).
F64Array realsOf(const py::handle& obj, const std::string& what, const std::string& expected) {
  py::array a = arrayOf(obj, what, expected);
  const char k = a.dtype().kind();
  if (k != 'f' && k != 'i' && k != 'u')
    throw py::type_error(what + " must be " + expected + ", got dtype " + std::string(py::str(a.dtype())) +
                         " (not numbers)");
  return F64Array::ensure(a);
}

// Integer values as int64: integer dtypes as they are, floats only when whole (a fractional cell
// index is refused, not truncated), uint64 and Python ints beyond int64 refused (not wrapped).
I64Array integersOf(const py::handle& obj, const std::string& what, const std::string& expected) {
  py::array a = arrayOf(obj, what, expected);
  const char k = a.dtype().kind();
  if (k == 'i') return I64Array::ensure(a);
  if (k == 'u') {
    const auto u = py::array_t<uint64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    for (py::ssize_t i = 0; i < u.size(); ++i)
      if (u.data()[i] > uint64_t(std::numeric_limits<int64_t>::max()))
        throw py::value_error(what + " holds " + std::to_string(u.data()[i]) + ", beyond any index");
    return I64Array::ensure(a);
  }
  if (k == 'f') {
    const F64Array f = F64Array::ensure(a);
    for (py::ssize_t i = 0; i < f.size(); ++i) {
      const double v = f.data()[i];
      if (!std::isfinite(v) || v != std::floor(v) || std::abs(v) > 9.0e15)
        throw py::value_error(what + " must hold whole numbers (" + expected + "); element " +
                              std::to_string(i) + " is " + std::string(py::str(py::float_(v))));
    }
    return I64Array::ensure(a);
  }
  if (k == 'O') {  // Python ints beyond int64, or mixed objects
    try {
      return I64Array::ensure(a.attr("astype")("int64"));
    } catch (py::error_already_set& e) {
      throw py::value_error(what + " must be " + expected +
                            " within int64: " + std::string(py::str(e.value())));
    }
  }
  throw py::type_error(what + " must be " + expected + ", got dtype " + std::string(py::str(a.dtype())) +
                       " (not integers)");
}

// A step's keys (a typo such as 'observed-mask' would otherwise be ignored without a word).
constexpr const char* kStepKeys[] = {"semantics", "probability", "flow", "free_probability", "observed_mask"};

std::string stepKeyList() {
  std::string s;
  for (const char* k : kStepKeys) s += (s.empty() ? "" : ", ") + std::string(k);
  return s;
}

// "row i cell (x, y, z)" of a cell, refused unless inside the grid (checked on the values given,
// before any narrowing: a cell at 2^32 + 10 is not cell 10).
Eigen::Vector3i cellOf(const GridSpec& grid, const int64_t* c, const std::string& where) {
  for (int a = 0; a < 3; ++a)
    if (c[a] < 0 || c[a] >= grid.dims[a])
      throw py::value_error(where + " cell (" + std::to_string(c[0]) + ", " + std::to_string(c[1]) + ", " +
                            std::to_string(c[2]) + ") is outside the grid " + std::to_string(grid.dims.x()) +
                            "x" + std::to_string(grid.dims.y()) + "x" + std::to_string(grid.dims.z()));
  return {int(c[0]), int(c[1]), int(c[2])};
}

// Sparse step arrays of the sequence format -> one OccupancyGrid. `where` names the step
// ("steps[2]", "arrays") in every error.
OccupancyGrid gridOf(const GridSpec& grid, const py::handle& step, const std::string& where) {
  if (!py::isinstance<py::dict>(step))
    throw py::type_error(where +
                         " must be a dict with 'semantics' ((N, 4) int [x, y, z, label]) and optional " +
                         "'probability', 'flow', 'free_probability', 'observed_mask'; got " + typeName(step));
  const auto d = py::reinterpret_borrow<py::dict>(step);
  for (const auto& kv : d) {
    const std::string key = py::isinstance<py::str>(kv.first) ? kv.first.cast<std::string>() : "";
    if (std::find_if(std::begin(kStepKeys), std::end(kStepKeys), [&](const char* k) { return key == k; }) ==
        std::end(kStepKeys))
      throw py::value_error(where + ": unknown key " + std::string(py::repr(kv.first)) +
                            " (keys: " + stepKeyList() + ")");
  }
  const auto has = [&](const char* k) { return d.contains(k) && !d[k].is_none(); };
  if (!has("semantics")) throw py::value_error(where + " needs 'semantics' ((N, 4) int [x, y, z, label])");
  const std::string sem_what = where + "['semantics']";
  const I64Array sem = integersOf(d["semantics"], sem_what, "an (N, 4) array [x, y, z, label]");
  if (sem.ndim() != 2 || sem.shape(1) != 4)
    throw py::value_error(sem_what + " must have shape (N, 4) [x, y, z, label], got " + shapeOf(sem));
  const auto n = size_t(sem.shape(0));
  OccupancyGrid g;
  g.voxels.resize(n);
  const int64_t* s = sem.data();
  std::unordered_map<uint32_t, size_t> row_of;
  const bool has_flow = has("flow");
  if (has_flow) row_of.reserve(n);
  for (size_t i = 0; i < n; ++i, s += 4) {
    const std::string row = sem_what + " row " + std::to_string(i);
    VoxelReport& v = g.voxels[i];
    v.index = grid.linearIndex(cellOf(grid, s, row));
    // The class is the server's check (classLabelProblem, as validateFrame makes it), made here on
    // the label as given: 260 and -1 do not fit the wire's uint8 and must not become 255 or 0.
    if (std::string why = classLabelProblem(s[3]); !why.empty())
      throw client::Error(client::Error::Kind::kBadRequest,
                          "frame not sent: the server would refuse it as unknown_class: " + row + ": " + why);
    v.cls = uint8_t(s[3]);
    if (has_flow) row_of.emplace(v.index, i);
  }
  if (has("probability")) {
    const std::string what = where + "['probability']";
    const F64Array p = realsOf(d["probability"], what, "an (N,) array, one per semantics row");
    if (p.ndim() != 1 || size_t(p.shape(0)) != n)
      throw py::value_error(what + " must have shape (" + std::to_string(n) +
                            ",), one per semantics row, got " + shapeOf(p));
    for (size_t i = 0; i < n; ++i) g.voxels[i].probability = float(p.data()[i]);
  }
  if (has_flow) {
    const std::string what = where + "['flow']";
    const F64Array f = realsOf(d["flow"], what, "a (K, 6) array [x, y, z, fx, fy, fz]");
    if (f.ndim() != 2 || f.shape(1) != 6)
      throw py::value_error(what + " must have shape (K, 6) [x, y, z, fx, fy, fz], got " + shapeOf(f));
    const double* r = f.data();
    for (py::ssize_t k = 0; k < f.shape(0); ++k, r += 6) {
      const std::string row = what + " row " + std::to_string(k);
      int64_t c[3];
      for (int a = 0; a < 3; ++a) {
        if (!std::isfinite(r[a]) || r[a] != std::floor(r[a]) || std::abs(r[a]) > 9.0e15)
          throw py::value_error(row + ": cell index " + std::string(py::str(py::float_(r[a]))) +
                                " is not a whole number");
        c[a] = int64_t(r[a]);
      }
      const auto it = row_of.find(grid.linearIndex(cellOf(grid, c, row)));
      if (it == row_of.end()) throw py::value_error(row + " is for a cell not in 'semantics'");
      g.voxels[it->second].flow = Eigen::Vector3d(r[3], r[4], r[5]).cast<float>();
    }
  }
  if (has("free_probability")) {
    const py::object fp = d["free_probability"];
    try {
      g.free_probability = float(py::float_(fp).cast<double>());
    } catch (py::error_already_set&) {
      throw py::type_error(where + "['free_probability'] must be a number, got " + typeName(fp));
    }
  }
  if (has("observed_mask")) {
    // Packed like OccupancyGrid::observed_mask (bit i % 8 of byte i / 8, LSB first: what
    // numpy.packbits(cells, bitorder="little") gives), or one bool per cell (numvoxels of them,
    // e.g. shape dims, C order = linear index order), packed here.
    const std::string what = where + "['observed_mask']";
    const py::object m = d["observed_mask"];
    const bool raw = py::isinstance<py::bytes>(m) || py::isinstance<py::bytearray>(m);
    py::array a = raw ? py::array(py::module_::import("numpy").attr("frombuffer")(m, "uint8"))
                      : arrayOf(m, what, "packed uint8 bytes (ceil(cells / 8)) or one bool per cell");
    const std::string packed_or_bool = "packed uint8 bytes (ceil(cells / 8)) or one bool per cell";
    if (a.dtype().kind() == 'b') {
      if (a.size() != grid.numVoxels())
        throw py::value_error(what + " of bools needs one per cell (" + std::to_string(grid.numVoxels()) +
                              "), got " + std::to_string(a.size()) + " of shape " + shapeOf(a));
      const auto b = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(a);
      g.observed_mask.assign(size_t((grid.numVoxels() + 7) / 8), 0);
      for (py::ssize_t i = 0; i < b.size(); ++i)
        if (b.data()[i]) g.observed_mask[size_t(i) >> 3] |= uint8_t(1u << (i & 7));
    } else if (a.dtype().kind() == 'u' && a.dtype().itemsize() == 1 && a.ndim() == 1) {
      // Its length is the server's check (validateFrame: size_mismatch naming observed_mask).
      const auto u = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
      g.observed_mask.assign(u.data(), u.data() + u.size());
    } else {
      throw py::type_error(what + " must be " + packed_or_bool + ", got dtype " +
                           std::string(py::str(a.dtype())) + " of shape " + shapeOf(a));
    }
  }
  return g;
}

GridSpec gridSpecOf(const py::dict& grid) {
  GridSpec g;
  const auto need = [&](const char* k) {
    if (!grid.contains(k) || grid[k].is_none())
      throw py::value_error(std::string("grid needs '") + k + "' (grid: dict(origin, voxel_size, dims))");
    return py::object(grid[k]);
  };
  for (const auto& kv : grid) {
    const std::string key = py::isinstance<py::str>(kv.first) ? kv.first.cast<std::string>() : "";
    if (key != "origin" && key != "voxel_size" && key != "dims")
      throw py::value_error("grid: unknown key " + std::string(py::repr(kv.first)) +
                            " (keys: origin, voxel_size, dims)");
  }
  const auto get3f = [&](const char* k, const char* expected, Eigen::Vector3f* v) {
    const std::string what = std::string("grid['") + k + "']";
    const F64Array a = realsOf(need(k), what, expected);
    if (a.size() != 3) throw py::value_error(what + " must be " + expected + ", got shape " + shapeOf(a));
    *v = Eigen::Vector3d(a.data()[0], a.data()[1], a.data()[2]).cast<float>();
  };
  get3f("origin", "3 numbers [x, y, z] (m, ego frame)", &g.origin);
  get3f("voxel_size", "3 numbers [dx, dy, dz] (m)", &g.voxel_size);
  const py::object dims_obj = need("dims");
  const py::array dims_arr = arrayOf(dims_obj, "grid['dims']", "3 integers [nx, ny, nz]");
  if (dims_arr.dtype().kind() != 'i' && dims_arr.dtype().kind() != 'u')
    throw py::type_error("grid['dims'] must be 3 integers [nx, ny, nz], got " +
                         std::string(py::str(dims_obj)) + " (dtype " +
                         std::string(py::str(dims_arr.dtype())) + ")");
  const I64Array dims = integersOf(dims_arr, "grid['dims']", "3 integers [nx, ny, nz]");
  if (dims.size() != 3)
    throw py::value_error("grid['dims'] must be 3 integers [nx, ny, nz], got shape " + shapeOf(dims));
  for (int a = 0; a < 3; ++a)
    if (dims.data()[a] < 1 || dims.data()[a] > std::numeric_limits<int>::max())
      throw py::value_error("grid['dims'] must be 3 integers >= 1, got " + std::string(py::str(dims_obj)));
  g.dims = Eigen::Vector3i(int(dims.data()[0]), int(dims.data()[1]), int(dims.data()[2]));
  if (const Validation v = validateGrid(g, FrameLimits::forProducers()); !v.ok())
    throw client::Error(client::Error::Kind::kBadRequest, "frame not sent: the server would refuse it as " +
                                                              std::string(reasonName(v.reason)) + ": " +
                                                              v.message);
  return g;
}

class PyFramePublisher {
 public:
  PyFramePublisher(int domain, double timeout_s, const std::string& source_id, double connect_timeout_s,
                   bool builtin_config)
      : source_id_(source_id), pub_(withoutGil([&] {
          return std::make_unique<client::FramePublisher>(
              makeOptions(domain, timeout_s, connect_timeout_s, "", builtin_config));
        })) {}

  bool waitForServer(double timeout_s) {
    return withoutGil([&] { return pub_->waitForServer(millisecondsOf(timeout_s, "timeout")); });
  }

  // One forecast: steps[j] holds the arrays of time stamp + j * dt. The sequence number is used
  // up only by a frame that was sent.
  uint64_t publishForecast(double stamp, const F64Array& T_world_ego, const py::dict& grid,
                           const py::object& steps, double dt, std::optional<uint64_t> sequence) {
    if (!py::isinstance<py::list>(steps) && !py::isinstance<py::tuple>(steps))
      throw py::type_error("steps must be a list of dicts, one per future step j, got " + typeName(steps));
    const auto seq = py::reinterpret_borrow<py::sequence>(steps);
    ForecastFrame f;
    f.source_id = source_id_;
    f.sequence = sequence ? *sequence : next_sequence_;
    f.stamp = stamp;
    f.dt = dt;
    f.T_world_ego = isometryOf(T_world_ego);
    f.grid = gridSpecOf(grid);
    for (size_t j = 0; j < seq.size(); ++j) {
      ForecastStep s;
      s.j = uint32_t(j);
      s.occupancy = gridOf(f.grid, seq[j], "steps[" + std::to_string(j) + "]");
      f.steps.push_back(std::move(s));
    }
    withoutGil([&] {
      pub_->publish(f);
      return 0;
    });
    next_sequence_ = f.sequence + 1;
    return f.sequence;
  }

  // One observed timestep (for the server's own forecaster; plan rollouts need them).
  uint64_t publishObservation(double stamp, const F64Array& T_world_ego, const py::dict& grid,
                              const py::object& arrays, std::optional<uint64_t> sequence) {
    ObservedFrame f;
    f.stamp = stamp;
    f.T_world_ego = isometryOf(T_world_ego);
    f.grid = gridSpecOf(grid);
    f.occupancy = gridOf(f.grid, arrays, "arrays");
    const uint64_t seq = sequence ? *sequence : next_observation_;
    withoutGil([&] {
      pub_->publish(f, source_id_, seq);
      return 0;
    });
    next_observation_ = seq + 1;
    return seq;
  }

  // The server's verdict on this publisher's frame `sequence` (an observation when
  // `observation`), or None when none came within `timeout` seconds.
  py::object verdict(uint64_t sequence, double timeout_s, bool observation) {
    const auto v = withoutGil([&] {
      return pub_->verdict(source_id_, sequence, millisecondsOf(timeout_s, "timeout"), observation);
    });
    if (!v) return py::none();
    py::dict d;
    d["accepted"] = v->accepted;
    d["reason"] = v->reason;
    d["message"] = v->message;
    return std::move(d);
  }

  py::dict verdicts() const {
    const client::FramePublisher::Verdicts v = pub_->verdicts();
    py::dict d;
    d["accepted"] = v.accepted;
    d["refused"] = v.refused;
    d["last_refusal"] = v.last_refusal;
    return d;
  }

  const std::string& sourceId() const { return source_id_; }
  uint64_t nextSequence() const { return next_sequence_; }

 private:
  std::string source_id_;
  uint64_t next_sequence_ = 0, next_observation_ = 0;
  std::unique_ptr<client::FramePublisher> pub_;
};

// The module's parts, one function each, in the order PYBIND11_MODULE adds them.

/// occ4d.Error and its subclasses, one per client::Error kind, and the translator between them;
/// the CheckResult list type.
void bindErrors(py::module_& m) {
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
}

/// State numbers, the version and the cost-weight names.
void bindConstants(py::module_& m) {
  m.attr("UNKNOWN") = 0;
  m.attr("FREE") = 1;
  m.attr("OCCUPIED") = 2;

  m.attr("__version__") = OCC4D_VERSION;

  m.def(
      "state_name", [](int state) { return client::stateName(client::State(uint8_t(state))); },
      py::arg("state"),
      "The name of an occupancy state: 'unknown', 'free' or 'occupied' (UNKNOWN, FREE, OCCUPIED; "
      "'invalid' for any other number).");
  {
    py::list names;
    for (const auto& [name, field] : client::kCostWeightNames) names.append(std::string(name));
    m.attr("COST_WEIGHT_NAMES") = py::tuple(names);  // the keys plan(weights=...) takes
  }
}

void bindCancelToken(py::module_& m) {
  py::class_<client::CancelToken>(
      m, "CancelToken",
      "Stops a waiting plan, check or rollout (pass it as cancel=...) from another thread: the call asks "
      "the server to drop the request (a queued one never runs, a running rollout stops before its next "
      "step) and raises CancelledError. One token may serve many calls; it stays cancelled. Ctrl-C stops "
      "a planning call the same way and raises KeyboardInterrupt.")
      .def(py::init<>(), "A token not cancelled yet.")
      .def("cancel", &client::CancelToken::cancel,
           "Cancels every call waiting with this token, and any later call given it. Safe from any thread.")
      .def("cancelled", &client::CancelToken::cancelled, "True once cancel() was called.");
}

/// Client: construction, status and the map queries (occupancy, box, flow).
py::class_<PyClient> bindClientQueries(py::module_& m) {
  py::class_<PyClient> cls(m, "Client", "Synchronous calls to an occ4d-server over Cyclone DDS.");
  cls.def(py::init<int, double, double, const std::string&, bool>(), py::arg("domain") = 0,
          py::arg("timeout") = 2.0, py::arg("connect_timeout") = 0.0, py::arg("client_id") = "",
          py::arg("builtin_config") = true,
          "Joins DDS domain `domain` and waits up to connect_timeout (timeout when 0) seconds for a server "
          "(raises NoServerError). timeout: seconds per call. client_id: 1..128 of [A-Za-z0-9._-], empty = "
          "generated. builtin_config: occ4d's own Cyclone DDS config (loopback only); False = Cyclone's "
          "default (all interfaces, multicast). Either is ignored when CYCLONEDDS_URI is set.")
      .def_property_readonly("id", &PyClient::id, "This client's id (the reply partition it reads).")
      .def("_time_cpp_occupancy", &PyClient::timeCppOccupancy, py::arg("point"), py::arg("n"),
           "Bench helper: seconds per single-point occupancy call, n calls timed in C++.")
      .def("status", &PyClient::status,
           "Server health as a dict with every field of the C++ client::ServerStatus: version, uptime_s, "
           "newest_stamp, "
           "T_world_ego (4x4), layer_dt, resolution, frames_fused, frames_rejected, observations_received, "
           "queries_served, cancelled_queued, cancelled_running, fuse_ms_last, fuse_ms_mean, "
           "forecast_ms_last, "
           "rejected (dict reason -> count), layers (list of dict key, t, voxels, coverages), "
           "requests_refused, "
           "bad_client_ids, worker_failures, cancels_refused, planning_queued, planning_running, "
           "heartbeats_ignored (dict reason -> count), queries_queued, queries_running.")
      .def("occupancy", &PyClient::occupancy, py::arg("points"), py::arg("t") = 0.0,
           py::arg("relative") = true, py::arg("ego") = false,
           "points (N, 3): dict of state (uint8: UNKNOWN/FREE/OCCUPIED), probability (float32), cls (uint8). "
           "t: seconds after the newest stamp (relative) or absolute; ego: points in the newest ego frame.")
      .def("box", &PyClient::box, py::arg("min_corner"), py::arg("max_corner"), py::arg("t") = 0.0,
           py::arg("relative") = true, py::arg("ego") = false, py::arg("max_voxels") = 100000,
           "Occupied voxels in a box (world-frame corners): dict of centers (M, 3), probability, cls, t_abs, "
           "voxel_size, truncated (more than max_voxels). t, relative as occupancy; ego=True is refused by "
           "the "
           "server (boxes take world-frame corners).")
      .def("flow", &PyClient::flow, py::arg("points"), py::arg("t") = 0.0, py::arg("relative") = true,
           py::arg("ego") = false, py::arg("follow") = 0.0,
           "Backward flow, velocity and (follow > 0) the future position of each point's object: dict of "
           "state, "
           "cls, probability, flow (N, 3), velocity (N, 3), future_valid (N,), future_position (N, 3).");
  return cls;
}

/// Client: the planning calls (plan, check, rollout).
void bindClientPlanning(py::class_<PyClient>& cls) {
  cls.def("plan", &PyClient::plan, py::arg("command") = "none", py::arg("horizon") = 0, py::arg("top_k") = 3,
          py::arg("speed") = -1.0, py::arg("curvature") = 0.0, py::arg("length") = 0.0,
          py::arg("width") = 0.0, py::arg("weights") = py::none(), py::arg("cancel") = nullptr,
          "The safest of the sampled trajectories over the fused future layers: dict of t0, T_world_ego "
          "(4x4), "
          "best and alternatives (dicts of waypoints, cost, first_collision_t, candidate_index), "
          "candidates_sampled, candidates_evaluated, plan_ms, planner. Waypoints are (K, 7) arrays [t, x, y, "
          "heading, speed, collision, clearance] in the newest ego frame. command: 'left', 'forward', "
          "'right' "
          "or 'none'; horizon: future layers (0 = every fused one, up to 6); top_k: alternatives; speed < 0: "
          "from the server's poses; length, width: ego footprint (m, 0 = the planner's default); weights: "
          "dict of cost weights by name (COST_WEIGHT_NAMES; unnamed ones keep the reference weight); "
          "cancel: a CancelToken that stops the call (CancelledError).")
      .def("check", &PyClient::check, py::arg("trajectories"), py::arg("speed") = -1.0,
           py::arg("curvature") = 0.0, py::arg("length") = 0.0, py::arg("width") = 0.0,
           py::arg("cancel") = nullptr,
           "Cost and collisions of trajectories (T, K, 3|5) [t, x, y(, heading, speed)] in the newest ego "
           "frame: a CheckResult (a list of one dict per trajectory) with .planner and .learned_scores. Ego "
           "arguments as plan; cancel: a CancelToken that stops the call (CancelledError).")
      .def("rollout", &PyClient::rollout, py::arg("steps") = 3, py::arg("command") = "none",
           py::arg("horizon") = 4, py::arg("speed") = -1.0, py::arg("curvature") = 0.0,
           py::arg("length") = 0.0, py::arg("width") = 0.0, py::arg("cancel") = nullptr,
           "Continuous forecasting and planning on the server for `steps` steps of its forecaster (needs "
           "observations: raises NotReadyError without them), planning `horizon` future layers each step: "
           "dict "
           "of steps (list of dict t, x, y, yaw, plan, forecast_voxels), executed ((K, 7) waypoints in the "
           "start "
           "frame) and planner. Ego arguments as plan; cancel: a CancelToken that stops the call before its "
           "next step (CancelledError).");
}

/// Client: export and render.
void bindClientExport(py::class_<PyClient>& cls) {
  cls.def("export", &PyClient::exportLayers, py::arg("layers") = py::none(), py::arg("relative") = false,
          py::arg("ego") = false, py::arg("formats") = std::vector<std::string>{"pcd"},
          py::arg("prefix") = "", py::arg("timeout") = 60.0, py::arg("stream") = false,
          py::arg("out") = py::none(),
          "Exports time layers. layers: keys k = round(t / layer_dt) (status()['layers']), None = all; "
          "relative: keys count steps after the newest layer (0 = now); ego: points in the newest ego frame; "
          "formats: pcd (= pcd_binary), pcd_ascii, pcd_binary_compressed, ply (= ply_binary), ply_ascii, bt, "
          "ot (one file per layer and format, docs/EXPORT.md); prefix: file name prefix under the export "
          "directory ('run1/' = a sub-directory); timeout: seconds to wait for the answer. Returns the files "
          "the server wrote under its export_dir (list of str). stream=True: nothing is written on the "
          "server; returns the layers' files as a list of dict key, t, format, bytes (any format; with "
          "relative, key is the offset from the present), and with out=DIR also writes them there as `occ4d "
          "export --stream --out DIR` "
          "names them (each dict then has 'path'). Raises BadRequestError with the server's reason.")
      .def("render", &PyClient::render, py::arg("layers") = py::none(), py::arg("relative") = false,
           py::arg("mode") = py::none(), py::arg("range_m") = 0.0, py::arg("px_per_m") = 0.0,
           py::arg("out") = py::none(), py::arg("timeout") = 60.0,
           "A picture of the layers in the newest ego frame (x forward = up), rendered by the server, as "
           "bytes: mode 'bev' = one layer as PNG, 'strip' = layers side by side as PNG, 'gif' = an animation "
           "over the layers; None = 'gif' when out ends in .gif, else 'bev'. layers: keys as export, None = "
           "the current and future layers (bev: the current one); range_m: half-width of the view (m, 0 = "
           "51.2); px_per_m: resolution (0 = 5); out: also write the image to this path (.png or .gif, as "
           "the mode makes); timeout: seconds to wait for the answer.")
      .def("render_image", &PyClient::renderImage, py::arg("layers") = py::none(),
           py::arg("relative") = false, py::arg("mode") = py::none(), py::arg("range_m") = 0.0,
           py::arg("px_per_m") = 0.0, py::arg("out") = py::none(), py::arg("timeout") = 60.0,
           "As render, returning a dict of bytes and mime ('image/png' or 'image/gif').");
}

void bindFramePublisher(py::module_& m) {
  py::class_<PyFramePublisher>(
      m, "FramePublisher", "Publishes forecasts and observations to occ4d-server (a world model's output).")
      .def(py::init<int, double, const std::string&, double, bool>(), py::arg("domain") = 0,
           py::arg("timeout") = 2.0, py::arg("source_id") = "python", py::arg("connect_timeout") = 0.0,
           py::arg("builtin_config") = true,
           "Joins DDS domain `domain`. Each publish waits up to connect_timeout (timeout when 0) seconds for "
           "a "
           "server's frame reader and raises NoServerError without one, so a frame published right after "
           "construction is delivered, not lost. source_id: the source every frame is sent as (time must "
           "not go backwards per source). builtin_config: as Client's.")
      .def_property_readonly("source_id", &PyFramePublisher::sourceId, "The source id frames are sent with.")
      .def_property_readonly("next_sequence", &PyFramePublisher::nextSequence,
                             "The sequence number the next publish_forecast without `sequence` uses.")
      .def("wait_for_server", &PyFramePublisher::waitForServer, py::arg("timeout") = 5.0,
           "True once a server reads this publisher's forecasts and observations, False after `timeout` "
           "seconds. Optional: each publish waits itself.")
      .def("publish_forecast", &PyFramePublisher::publishForecast, py::arg("stamp"), py::arg("T_world_ego"),
           py::arg("grid"), py::arg("steps"), py::arg("dt") = 0.5, py::arg("sequence") = py::none(),
           "steps: a list of one dict per future step j with the sequence format's arrays: semantics (N, 4) "
           "int [x, y, z, label], optional probability (N,), flow (K, 6) [x, y, z, fx, fy, fz], "
           "free_probability, observed_mask (packed uint8, ceil(cells / 8) bytes LSB first, or one bool per "
           "cell; absent = every cell covered). grid: dict(origin, voxel_size, dims). Returns the sequence "
           "number sent. Raises TypeError / ValueError for a wrong type or shape (naming the argument), "
           "BadRequestError when the server would refuse the frame (its own checks, with its reason), "
           "NoServerError when no server reads frames; nothing is sent then and no sequence number is used.")
      .def("publish_observation", &PyFramePublisher::publishObservation, py::arg("stamp"),
           py::arg("T_world_ego"), py::arg("grid"), py::arg("arrays"), py::arg("sequence") = py::none(),
           "One observed timestep for the server's forecaster: arrays as one forecast step's (observed_mask: "
           "what the sensor saw). Returns the observation's sequence number; raises as publish_forecast.")
      .def(
          "verdict", &PyFramePublisher::verdict, py::arg("sequence"), py::arg("timeout") = 5.0,
          py::arg("observation") = false,
          "The server's verdict on this publisher's frame `sequence` (an observation when observation=True): "
          "dict(accepted, reason, message), reason e.g. 'time_backwards' and message quoting the value sent "
          "when refused; None when none came within `timeout` seconds (the frame was lost before the server "
          "read it: status counts it as dropped). The last 4096 frames' verdicts are kept.")
      .def("verdicts", &PyFramePublisher::verdicts,
           "Verdicts received so far for this publisher's frames: dict(accepted, refused, last_refusal).");
}

}  // namespace

PYBIND11_MODULE(occ4d, m) {
  m.doc() = "occ4d: 4D occupancy server client (queries, planning, export) and forecast publisher";
  bindErrors(m);
  bindConstants(m);
  bindCancelToken(m);
  py::class_<PyClient> client_class = bindClientQueries(m);
  bindClientPlanning(client_class);
  bindClientExport(client_class);
  bindFramePublisher(m);
}
