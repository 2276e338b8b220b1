#pragma once
// Ego action conditions (Drive-OccWorld, "Diverse Action Conditions"): velocity, curvature,
// trajectory and high-level command. Any subset may be given.

#include <Eigen/Core>
#include <optional>
#include <string_view>
#include <vector>

namespace occ4d {

enum class Command : uint8_t { kLeft = 0, kForward = 1, kRight = 2 };

std::string_view commandName(Command c);
std::optional<Command> commandFromName(std::string_view name);

struct ActionCondition {
  std::optional<Eigen::Vector2d> velocity;  ///< (vx, vy) m/s in the present ego frame
  std::optional<double> curvature;          ///< 1/m, positive turns left
  std::vector<Eigen::Vector2d>
      trajectory;  ///< (dx, dy) m per future step, each in the ego frame of the step before
  std::optional<Command> command;

  bool empty() const { return !velocity && !curvature && trajectory.empty() && !command; }
};

}  // namespace occ4d
