// occ4d: command line client of occ4d-server. Human output by default, --json for scripts.

#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.hpp"

int main(int argc, char** argv) {
  using namespace occ4d::cli;
  CLI::App app{"occ4d: ask a running occ4d-server about future occupancy, flow and safe trajectories."};
  app.require_subcommand(1);
  GlobalOptions g;
  app.add_option("-d,--domain", g.domain, "DDS domain id of the server")->check(CLI::Range(0, 232));
  app.add_option("--timeout-ms", g.timeout_ms, "per-request timeout (ms)")->check(CLI::Range(1, 600000));
  app.add_flag("--json", g.json, "print JSON instead of text");
  registerQueryCommands(app, g);
  registerExtraCommands(app, g);
  registerExportCommands(app, g);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return g.exit_code;
}
