#pragma once
// occ4d::client: synchronous calls to an occ4d-server over Cyclone DDS, with timeouts.
// Thread-safe: several threads may call one Client at once; each gets its own reply.

#include <memory>

#include "occ4d/client/types.hpp"

namespace occ4d::client {

class Client {
 public:
  /// Joins the DDS domain and waits up to options.connect_timeout (options.timeout when that is
  /// 0) for a server to be discovered; throws Error(kNoServer) with a hint when none answers.
  explicit Client(Options options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  const std::string& id() const;

  ServerStatus status();
  std::vector<OccupancyAnswer> occupancy(const std::vector<Eigen::Vector3d>& points, const QueryTime& when);
  BoxAnswer box(const Eigen::Vector3d& min_corner, const Eigen::Vector3d& max_corner, const QueryTime& when,
                uint32_t max_voxels = 100000);
  /// follow_dt > 0: also follow each point's object along the flow to t + follow_dt.
  std::vector<FlowAnswer> flow(const std::vector<Eigen::Vector3d>& points, const QueryTime& when,
                               double follow_dt = 0.0);

  // Planning calls run on the server's planning pool. When `cancel` is cancelled while the call
  // waits, or the call times out, the server is asked to drop the request (a queued one never
  // runs, a running rollout stops before its next step); the call throws Error(kCancelled) or
  // Error(kTimeout).

  /// The safest of the sampled trajectories over the fused future layers.
  PlanAnswer plan(const PlanRequest& request, const CancelToken* cancel = nullptr);
  /// Cost, collision flags, first collision time and clearance of each given trajectory
  /// (waypoints in the newest ego frame, t = 0.5, 1.0, ... s), which planner scored them, and the
  /// learned scorer's scores when it did.
  CheckAnswer check(const std::vector<std::vector<PlanWaypoint>>& trajectories, const EgoInput& ego = {},
                    const CancelToken* cancel = nullptr);
  /// Continuous forecasting and planning for `steps` steps (needs the server's forecaster).
  RolloutAnswer rollout(const EgoInput& ego, PlanCommand command, uint32_t steps, uint32_t horizon_steps = 4,
                        const CancelToken* cancel = nullptr);

  struct Impl;  // DDS details; defined in client/src

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace occ4d::client
