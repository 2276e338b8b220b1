#pragma once
#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <iostream>

#include "occ4d/client/client.hpp"

namespace occ4d::cli {

struct GlobalOptions {
  int domain = 0;
  int timeout_ms = 3000;
  bool json = false;
  int exit_code = 0;

  client::Options clientOptions() const {
    client::Options o;
    o.domain_id = domain;
    o.timeout = std::chrono::milliseconds(timeout_ms);
    return o;
  }
};

/// A token that Ctrl-C (SIGINT) and SIGTERM cancel, for the planning commands: an interrupted
/// plan, check or rollout asks the server to drop the request instead of leaving it queued.
/// The handlers are installed on the first call.
client::CancelToken& interruptToken();

/// Runs `fn` with a connected client; reports errors as "occ4d: ..." with exit code 1 (130 when
/// the user interrupted a planning call).
inline void withClient(GlobalOptions& g, const std::function<void(client::Client&)>& fn) {
  try {
    client::Client c(g.clientOptions());
    fn(c);
  } catch (const client::Error& e) {
    std::cerr << "occ4d: " << e.what() << "\n";
    g.exit_code = e.kind() == client::Error::Kind::kCancelled ? 130 : 1;
  } catch (const std::exception& e) {
    std::cerr << "occ4d: " << e.what() << "\n";
    g.exit_code = 1;
  }
}

void registerQueryCommands(CLI::App& app, GlobalOptions& g);
/// Commands of later components (plan, check, rollout, export, render).
void registerExtraCommands(CLI::App& app, GlobalOptions& g);
/// occ4d export, occ4d render (export_commands.cpp).
void registerExportCommands(CLI::App& app, GlobalOptions& g);

}  // namespace occ4d::cli
