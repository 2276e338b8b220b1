#include "ros2_extension.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <map>
#include <optional>
#include <tuple>

#include "nav_msgs/msg/OccupancyGrid.h"
#include "occ4d/model/fusion.hpp"
#include "occ4d/ros2/layer_views.hpp"
#include "occ4d/ros2/messages.hpp"
#include "occ4d/ros2/point_cloud.hpp"
#include "octomap_msgs/msg/Octomap.h"
#include "sensor_msgs/msg/PointCloud2.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace occ4d::server {

namespace {

using ros2::Durability;
using ros2::TopicWriter;

/// What a published message was made from: it is made again only when this changes. The layer
/// (its key and the map version that last changed it) and the present (stamp and pose: they move
/// the rolling window, the ego frame and the issue-time stamp).
struct Source {
  int64_t key = 0;
  uint64_t changed_at = 0;
  double present = 0;
  Eigen::Matrix4d pose = Eigen::Matrix4d::Zero();
  bool operator==(const Source& o) const {
    return key == o.key && changed_at == o.changed_at && present == o.present && pose == o.pose;
  }
};

/// One topic: its writer, what its last sample was made from, and when it is sent again because
/// a reader joined.
struct Topic {
  std::unique_ptr<TopicWriter> writer;
  std::optional<Source> sent;
  std::optional<std::chrono::steady_clock::time_point> resend_at;
};

class Ros2Layers : public ServerExtension {
 public:
  explicit Ros2Layers(Occ4dServer& server) : server_(server) {}

  Status start() override {
    // The server's participant exists once the server has started (after construction).
    const ServerConfig& c = server_.config();
    const dds_entity_t p = server_.participant();
    base_frame_ = ros2::frameIdOf(c.ros2_frame);
    for (int step = 0; step < c.ros2_layers; ++step) {
      if (Status st = add(&clouds_[step], p, &sensor_msgs_msg_dds__PointCloud2__desc, ros2::layerTopic(step));
          !st.ok())
        return st;
      if (c.ros2_octomap)
        if (Status st = add(&octomaps_[step], p, &octomap_msgs_msg_dds__Octomap__desc,
                            "rt/occ4d/octomap_" + std::to_string(step));
            !st.ok())
          return st;
    }
    if (c.ros2_grid) {
      if (Status st = add(&grid_, p, &nav_msgs_msg_dds__OccupancyGrid__desc, "rt/occ4d/grid"); !st.ok())
        return st;
      if (Status st = add(&grid_future_, p, &nav_msgs_msg_dds__OccupancyGrid__desc, "rt/occ4d/grid_future");
          !st.ok())
        return st;
    }
    // TF as tf2_ros broadcasts it: /tf reliable, volatile, keep-last 100; /tf_static reliable,
    // transient-local, keep-last 1 (one message with every static transform).
    auto tf = TopicWriter::create(p, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf", Durability::kVolatile, 100);
    if (!tf.ok()) return tf.status();
    tf_.writer = std::move(*tf);
    auto tf_static = TopicWriter::create(p, &tf2_msgs_msg_dds__TFMessage__desc, "rt/tf_static",
                                         Durability::kTransientLocal, 1);
    if (!tf_static.ok()) return tf_static.status();
    tf_static_ = std::move(*tf_static);
    if (c.ros2_stamp == "issue") {
      // The future steps' frames: the base frame itself, named with the offset (stepFrameId).
      std::vector<ros2::TransformInfo> statics;
      const int grid_step = gridStep();
      for (int step = 1; step < std::max(c.ros2_layers, c.ros2_grid ? grid_step + 1 : 0); ++step)
        statics.push_back({base_frame_,
                           ros2::stepFrameId(base_frame_, step, c.map.layer_dt),
                           {},
                           Eigen::Isometry3d::Identity()});
      if (!statics.empty())
        if (Status st = tf_static_->write(ros2::tfSample(std::move(statics))); !st.ok()) return st;
    }
    spdlog::info(
        "ROS 2: layers now..+{} as sensor_msgs/PointCloud2 on {}..{} ({} frame, frame_id {}, stamps {}, "
        "{} Hz{}{}), TF on rt/tf",
        c.ros2_layers - 1, ros2::layerTopic(0), ros2::layerTopic(c.ros2_layers - 1), c.ros2_frame,
        base_frame_, c.ros2_stamp, c.ros2_rate_hz,
        c.ros2_octomap ? ", Octomap on rt/occ4d/octomap_<step>" : "",
        c.ros2_grid ? ", OccupancyGrid on rt/occ4d/grid and rt/occ4d/grid_future" : "");
    return Status::success();
  }

  void tick() override {
    const auto now = std::chrono::steady_clock::now();
    const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(1.0 / server_.config().ros2_rate_hz));
    // A reader that matched is sent the current sample on the tick that notices it (~5 Hz), and
    // once more a period later, for when the reader's side of discovery finished after ours.
    forEachTopic([&](Topic& t) {
      if (t.writer->readersJoined()) {
        resend(t);
        t.resend_at = now + period;
      } else if (t.resend_at && now >= *t.resend_at) {
        resend(t);
        t.resend_at.reset();
      }
    });
    if (now < next_check_) return;
    next_check_ = now + period;
    if (!server_.map().empty()) publishChanged();
  }

 private:
  static void resend(Topic& t) {
    if (const Status st = t.writer->resend(); !st.ok()) spdlog::warn("ROS 2: {}", st.message);
  }

  Status add(Topic* t, dds_entity_t p, const dds_topic_descriptor_t* type, const std::string& name) {
    auto w = TopicWriter::create(p, type, name, Durability::kTransientLocal, 1);
    if (!w.ok()) return w.status();
    t->writer = std::move(*w);
    return Status::success();
  }

  template <class F>
  void forEachTopic(F f) {
    for (auto& [step, t] : clouds_) f(t);
    for (auto& [step, t] : octomaps_) f(t);
    if (grid_.writer) f(grid_);
    if (grid_future_.writer) f(grid_future_);
    f(tf_);
  }

  int gridStep() const {
    const ServerConfig& c = server_.config();
    return int(std::lround(c.ros2_grid_t / c.map.layer_dt));
  }

  /// Writes make()'s sample on `t` when `src` differs from what its last sample was made from.
  template <class Make>
  void update(Topic& t, const Source& src, Make make) {
    if (t.sent && *t.sent == src) return;
    t.sent = src;
    TopicWriter::Sample sample = make();
    if (!sample) return;  // nothing to send for this source (an Octomap of a layer with no known voxel)
    t.resend_at.reset();  // this write reaches the readers that joined too
    if (const Status st = t.writer->write(std::move(sample)); !st.ok()) spdlog::warn("ROS 2: {}", st.message);
  }

  void publishChanged() {
    const ServerConfig& c = server_.config();
    const TimeLayeredMap& map = server_.map();
    const double present = map.newestStamp();
    const Eigen::Isometry3d pose = map.newestPose();
    const bool ego = c.ros2_frame == "ego";
    const bool issue = c.ros2_stamp == "issue";
    const int64_t newest = layerKey(present, c.map.layer_dt);
    std::map<int64_t, LayerSummary> layers;
    for (const LayerSummary& l : map.layers()) layers[l.key] = l;

    // TF first, so that a message stamped at the present finds its transform.
    Source tf_src{0, 0, present, pose.matrix()};
    update(tf_, tf_src, [&] {
      return ros2::tfSample({{"occ4d_world", "occ4d_ego", ros2::rosTime(present), pose}});
    });

    auto sourceOf = [&](const LayerSummary& l) {
      return Source{l.key, l.changed_at, present, pose.matrix()};
    };
    auto stampOf = [&](const LayerSummary& l) { return ros2::rosTime(issue ? present : l.t); };
    auto frameOf = [&](int step) {
      return issue ? ros2::stepFrameId(base_frame_, step, c.map.layer_dt) : base_frame_;
    };
    // Observed free space costs a walk of the coverages' voxels: read it once per layer and check.
    std::map<int64_t, ObservedLayer> observed;
    auto observedOf = [&](int64_t key) -> const ObservedLayer& {
      auto it = observed.find(key);
      if (it == observed.end()) it = observed.emplace(key, map.observedLayer(key, ego)).first;
      return it->second;
    };
    for (int step = 0; step < c.ros2_layers; ++step) {
      const auto it = layers.find(newest + step);
      if (it == layers.end()) continue;  // beyond the forecast horizon: nothing to show
      const LayerSummary& l = it->second;
      update(clouds_[step], sourceOf(l), [&] {
        const LayerCloud cloud = ros2::downsample(map.layerCloud(l.key, ego, 0.0f), c.ros2_voxel_stride);
        return ros2::pointCloudSample(cloud, stampOf(l), frameOf(step));
      });
      if (c.ros2_octomap)
        update(octomaps_[step], sourceOf(l), [&] {
          const ObservedLayer& o = observedOf(l.key);
          LayerCloud occupied = o.occupied;
          occupied.points.insert(occupied.points.end(), o.implicit_occupied.points.begin(),
                                 o.implicit_occupied.points.end());
          ros2::BinaryOctomap tree = ros2::binaryOctomap(occupied, o.free, map.params().resolution);
          if (tree.data.empty()) return TopicWriter::Sample();
          return ros2::octomapSample(std::move(tree.data), map.params().resolution, stampOf(l),
                                     frameOf(step));
        });
    }
    if (c.ros2_grid) {
      const Eigen::Vector3d centre =
          ego ? Eigen::Vector3d(Eigen::Vector3d::Zero()) : Eigen::Vector3d(pose.translation());
      const ros2::GridGeometry g =
          ros2::gridAround(centre.x(), centre.y(), c.ros2_grid_size_m, map.params().resolution,
                           c.ros2_grid_z_min, c.ros2_grid_z_max);
      auto grid = [&](Topic& t, int step) {
        const auto it = layers.find(newest + step);
        if (it == layers.end()) return;
        const LayerSummary& l = it->second;
        update(t, sourceOf(l), [&] {
          const ObservedLayer& o = observedOf(l.key);
          LayerCloud occupied = o.occupied;
          occupied.points.insert(occupied.points.end(), o.implicit_occupied.points.begin(),
                                 o.implicit_occupied.points.end());
          return ros2::gridSample(g, ros2::projectGrid(occupied, o.free, g), stampOf(l), ros2::rosTime(l.t),
                                  frameOf(step));
        });
      };
      grid(grid_, 0);
      grid(grid_future_, gridStep());
    }
  }

  Occ4dServer& server_;
  std::string base_frame_;
  std::map<int, Topic> clouds_, octomaps_;
  Topic grid_, grid_future_, tf_;
  std::unique_ptr<TopicWriter> tf_static_;
  std::chrono::steady_clock::time_point next_check_{};
};

}  // namespace

StatusOr<std::unique_ptr<ServerExtension>> makeRos2Extension(Occ4dServer& server) {
  if (!server.config().ros2_enabled) return std::unique_ptr<ServerExtension>();
  return std::unique_ptr<ServerExtension>(std::make_unique<Ros2Layers>(server));
}

}  // namespace occ4d::server
