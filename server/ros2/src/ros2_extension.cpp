#include "ros2_extension.hpp"

#include <spdlog/spdlog.h>

#include <map>
#include <set>

#include "occ4d/model/fusion.hpp"
#include "occ4d/ros2/point_cloud.hpp"

namespace occ4d::server {

namespace {

class Ros2Layers : public ServerExtension {
 public:
  explicit Ros2Layers(Occ4dServer& server) : server_(server) {}

  Status start() override {
    // The server's participant exists once the server has started (after construction).
    publisher_ = std::make_unique<ros2::LayerPublisher>(server_.participant());
    const ServerConfig& c = server_.config();
    if (const Status st = publisher_->prepare(c.ros2_layers); !st.ok()) return st;
    spdlog::info("ROS 2: layers now..+{} as sensor_msgs/PointCloud2 on {}..{} ({} frame, frame_id {})",
                 c.ros2_layers - 1, ros2::layerTopic(0), ros2::layerTopic(c.ros2_layers - 1), c.ros2_frame,
                 ros2::frameIdOf(c.ros2_frame));
    return Status::success();
  }

  void tick() override {
    if (!publisher_ || server_.map().empty()) return;
    const uint64_t version = server_.map().version();
    if (version == published_version_) return;
    published_version_ = version;
    const ServerConfig& c = server_.config();
    const int64_t newest = layerKey(server_.map().newestStamp(), c.map.layer_dt);
    std::set<int64_t> present;
    std::map<int64_t, double> times;
    for (const auto& l : server_.map().layers()) times[l.key] = l.t;
    for (int step = 0; step < c.ros2_layers; ++step) {
      const auto it = times.find(newest + step);
      if (it == times.end()) continue;  // beyond the forecast horizon: nothing to show
      const LayerCloud cloud = server_.map().layerCloud(it->first, c.ros2_frame == "ego", 0.0f);
      if (const Status st = publisher_->publish(step, cloud, it->second); !st.ok())
        spdlog::warn("ROS 2: {}", st.message);
    }
  }

 private:
  Occ4dServer& server_;
  std::unique_ptr<ros2::LayerPublisher> publisher_;
  uint64_t published_version_ = ~uint64_t(0);
};

}  // namespace

StatusOr<std::unique_ptr<ServerExtension>> makeRos2Extension(Occ4dServer& server) {
  if (!server.config().ros2_enabled) return std::unique_ptr<ServerExtension>();
  return std::unique_ptr<ServerExtension>(std::make_unique<Ros2Layers>(server));
}

}  // namespace occ4d::server
