#include "occ4d/model/action.hpp"

namespace occ4d {

std::string_view commandName(Command c) {
  switch (c) {
    case Command::kLeft:
      return "left";
    case Command::kForward:
      return "forward";
    case Command::kRight:
      return "right";
  }
  return "invalid";
}

std::optional<Command> commandFromName(std::string_view name) {
  if (name == "left") return Command::kLeft;
  if (name == "forward") return Command::kForward;
  if (name == "right") return Command::kRight;
  return std::nullopt;
}

}  // namespace occ4d
