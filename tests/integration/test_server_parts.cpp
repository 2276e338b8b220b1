// The server's optional parts plug in one way (server/daemon/server_extensions.hpp); a part that
// cannot run stops occ4d-server with the part's name and reason instead of leaving it running
// without it (or throwing past main).

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "process.hpp"
#include "test_domains.hpp"

using occ4d::testing::ChildProcess;
using namespace std::chrono_literals;

namespace {

/// A loopback TCP port this process listens on, so that nobody else can.
class BusyPort {
 public:
  BusyPort() {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    socklen_t len = sizeof(a);
    if (fd_ < 0 || bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0 || listen(fd_, 1) != 0 ||
        getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0)
      throw std::runtime_error("cannot listen on a loopback port");
    port_ = ntohs(a.sin_port);
  }
  ~BusyPort() { close(fd_); }
  int port() const { return port_; }

 private:
  int fd_ = -1;
  int port_ = 0;
};

}  // namespace

TEST(ServerParts, ADashboardThatCannotListenStopsTheServerWithItsReason) {
  const BusyPort busy;
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(occ4d::testing::domains::kServerParts),
                       "--set", "dashboard.enabled=true", "--set",
                       "dashboard.port=" + std::to_string(busy.port())});
  // An event: the server exits (a server that kept running would only be stopped by the deadline).
  const int rc = server.wait(120s);
  EXPECT_EQ(rc, 1) << server.output();
  EXPECT_NE(server.output().find("dashboard: cannot serve on 127.0.0.1:" + std::to_string(busy.port())),
            std::string::npos)
      << server.output();
  EXPECT_EQ(server.output().find("ready on domain"), std::string::npos) << server.output();
}

TEST(ServerParts, AFreePortServesAndTheServerSaysReady) {
  // The positive control of the case above: the same config on a free port starts.
  int port;
  {
    const BusyPort probe;
    port = probe.port();
  }
  ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(occ4d::testing::domains::kServerParts),
                       "--set", "dashboard.enabled=true", "--set", "dashboard.port=" + std::to_string(port)});
  EXPECT_TRUE(server.waitForOutput("ready on domain", 120s)) << server.output();
}
