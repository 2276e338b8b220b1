#include "bench_server.hpp"

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include "occ4d/client/publisher.hpp"
#include "occ4d/scene/box_scene.hpp"

extern char** environ;

namespace occ4d::bench {

client::Options BenchServer::options() const {
  client::Options o;
  o.domain_id = domain_;
  o.timeout = std::chrono::milliseconds(10000);
  return o;
}

bool BenchServer::start(int domain, const std::vector<std::string>& extra_args, bool feed_demo) {
  domain_ = domain;
  // OCC4D_BENCH_SERVER names another occ4d-server (e.g. a baseline build's, tools/bench/compare.sh).
  const char* override_exe = std::getenv("OCC4D_BENCH_SERVER");
  const std::string exe = override_exe && *override_exe
                              ? std::string(override_exe)
                              : std::string(OCC4D_BIN_DIR) + "/server/daemon/occ4d-server";
  std::vector<std::string> args = {exe, "--domain", std::to_string(domain), "--log-level", "warn"};
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  // The server's stdout ("ready ...") goes to stderr: `occ4d-bench all --json` keeps stdout for JSON.
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, 2, 1);
  const int spawned = posix_spawn(&pid_, exe.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) {
    std::fprintf(stderr, "cannot start %s\n", exe.c_str());
    pid_ = -1;
    return false;
  }
  try {
    client::FramePublisher pub(options());
    if (!pub.waitForServer(std::chrono::seconds(10))) {
      std::fprintf(stderr, "occ4d-server on domain %d did not appear within 10 s\n", domain);
      return false;
    }
    if (!feed_demo) return true;
    pub.publish(scene::BoxScene::demo().forecast(0.0, 6, 0.5, GridSpec::coarse(), "bench", 0));
    client::Client c(options());
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (c.status().frames_fused < 1) {
      if (std::chrono::steady_clock::now() > deadline) {
        std::fprintf(stderr, "occ4d-server on domain %d fused nothing within 20 s\n", domain);
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench server setup: %s\n", e.what());
    return false;
  }
  return true;
}

void BenchServer::stop() {
  if (pid_ > 0) {
    kill(pid_, SIGINT);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
}

}  // namespace occ4d::bench
