#include "commands.hpp"

namespace occ4d::cli {

void registerExtraCommands(CLI::App& app, GlobalOptions& g) {
  (void)app;
  (void)g;
}

}  // namespace occ4d::cli
