#pragma once
// A real occ4d-server process for the suites that measure over DDS (query, plan): started the way
// a user starts it, on its own domain, fed the built-in demo scene's 6-step forecast, stopped
// with SIGINT.

#include <sys/types.h>

#include <string>
#include <vector>

#include "occ4d/client/client.hpp"

namespace occ4d::bench {

class BenchServer {
 public:
  /// Starts occ4d-server on `domain` with extra arguments (e.g. {"--set", "plan_threads=2"}) and
  /// waits until it has fused the demo forecast (with `feed_demo`; without, until a publisher
  /// matched it, its map still empty). False (and a message on stderr) on failure.
  bool start(int domain, const std::vector<std::string>& extra_args = {}, bool feed_demo = true);
  void stop();
  ~BenchServer() { stop(); }

  /// Client options for this server's domain.
  client::Options options() const;

 private:
  pid_t pid_ = -1;
  int domain_ = 0;
};

}  // namespace occ4d::bench
