#pragma once
// The baseline of the query suite: a raw Cyclone DDS ping-pong of the query's own payload (an
// OccupancyRequest of n points out, an OccupancyReply of n results back) between this process and
// a child process (`occ4d-bench __pong <domain>`), with occ4d's transport: the built-in Cyclone
// config (loopback, the child takes a participant index as a server does, this process joins as a
// client), the request and reply QoS (reliable; requests transient-local, replies volatile in a
// reply partition). Each side waits on a waitset and answers on its own thread, as a plain DDS
// application would: no work queue, no correlation book, no map. What occ4d adds to a query is its
// round trip minus this one.

#include <dds/dds.h>
#include <sys/types.h>

#include <cstddef>
#include <cstdint>
#include <string>

namespace occ4d::bench {

class RawPingPong {
 public:
  /// Starts the pong child on `domain` and waits until both directions matched and one exchange
  /// went through. False (and a message on stderr) on failure.
  bool start(int domain);
  void stop();
  ~RawPingPong() { stop(); }
  /// One request of `points` points and its reply of as many results; microseconds, or -1 when
  /// no reply came within 5 s.
  double roundTripUs(size_t points);

 private:
  pid_t pid_ = -1;
  dds_entity_t participant_ = 0, writer_ = 0, reader_ = 0, waitset_ = 0;
  uint64_t seq_ = 0;
};

/// The child's main: answers every request on `domain` until its parent exits.
int runPong(int domain);

}  // namespace occ4d::bench
