#pragma once
// Cyclone DDS's own latency tool, `ddsperf` (Debian package cyclonedds-tools), as the query
// suite's second baseline: `ddsperf pong` in a child process for the whole suite and, for each
// measurement, `ddsperf ping` for a few seconds, both on their own domain with occ4d's built-in
// Cyclone config (loopback; pong takes a participant index as a server does, ping joins as a
// client). ddsperf's default topic (KS, 12 bytes) and modes.
//
// ddsperf prints HALF the round trip: ddsperf.c `process_pong` records
// (time the pong arrived - source timestamp of the ping) / 2. This class doubles it and names both.
//
// Without ddsperf (not installed, or OCC4D_DDSPERF naming something that does not run) start()
// says why and every measurement is absent; the suite goes on without it.

#include <sys/types.h>

#include <optional>
#include <string>

namespace occ4d::bench {

struct DdsperfRtt {
  double half_rtt_p50_us = 0;  ///< as ddsperf prints it ("50%" of its per-second lines)
  double rtt_p50_us = 0;       ///< the true round trip: twice that
  double rtt_p99_us = 0;       ///< twice ddsperf's "99%"
  long pings = 0;              ///< round trips behind the figures
};

class Ddsperf {
 public:
  /// Finds ddsperf ($OCC4D_DDSPERF, else `ddsperf` on PATH) and starts its pong on `domain`.
  /// False, with why() saying what to install, when it cannot.
  bool start(int domain);
  void stop();
  ~Ddsperf() { stop(); }
  bool running() const { return pong_ > 0; }
  const std::string& why() const { return why_; }

  /// One `ddsperf ping` of `seconds` (>= 3: ddsperf prints its first figures after 2 s) against
  /// the pong; absent (why() says why) when ddsperf is not running or printed no figures.
  std::optional<DdsperfRtt> ping(double seconds);

 private:
  std::string exe_, why_;
  int domain_ = 0;
  pid_t pong_ = -1;
};

}  // namespace occ4d::bench
