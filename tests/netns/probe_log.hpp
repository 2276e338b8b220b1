// What occ4d-reply-probe (reply_probe.cpp beside this file) printed, parsed: the send time of each
// request and the arrival times of its replies, duplicates included. Shared by the multi-host
// tests (test_netns.cpp) and the failover tests on loopback (tests/integration/test_failover.cpp).
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace occ4d::testing {

struct ProbeLog {
  std::map<uint64_t, int64_t> sent_us;                  // "S <seq> <t_us>"
  std::map<uint64_t, std::vector<int64_t>> replies_us;  // "R <seq> <t_us>", per request
  std::vector<int64_t> arrivals_us;                     // every reply arrival, in order

  /// Lines other than S and R ("ready", "done <n>", a server's log) are skipped.
  static ProbeLog parse(const std::string& out) {
    ProbeLog log;
    std::istringstream in(out);
    std::string kind;
    while (in >> kind) {
      if (kind == "S" || kind == "R") {
        uint64_t seq = 0;
        int64_t t = 0;
        in >> seq >> t;
        if (kind == "S") {
          log.sent_us[seq] = t;
        } else {
          log.replies_us[seq].push_back(t);
          log.arrivals_us.push_back(t);
        }
      } else {
        std::string rest;
        std::getline(in, rest);
      }
    }
    return log;
  }
  /// Requests with more than one reply.
  size_t answeredTwice() const {
    size_t n = 0;
    for (const auto& [seq, r] : replies_us) n += r.size() > 1;
    return n;
  }
  /// Requests sent and never answered.
  size_t unanswered() const {
    size_t n = 0;
    for (const auto& [seq, t] : sent_us) n += replies_us.count(seq) == 0;
    return n;
  }
  /// Reply arrivals at monotonic times in [a, b) µs.
  size_t arrivalsBetween(int64_t a, int64_t b) const {
    size_t n = 0;
    for (int64_t t : arrivals_us) n += t >= a && t < b;
    return n;
  }
};

}  // namespace occ4d::testing
