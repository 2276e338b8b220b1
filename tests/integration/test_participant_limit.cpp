// The built-in Cyclone config gives every occ4d-server a participant index, and admits
// kMaxAutoParticipantIndex + 1 of them per domain and host; clients and publishers take none.
// The server past the limit used to fail with "cannot create DDS domain: Error" (Cyclone's
// reason lost); its error now says what is full and what to change. The test takes every
// participant index's discovery port itself, as that many running servers would; its domain lies
// below the ephemeral port range so that no unrelated socket holds one of them (test_domains.hpp).

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "occ4d/client/publisher.hpp"
#include "occ4d/transport/participant.hpp"
#include "process.hpp"
#include "test_domains.hpp"

using namespace std::chrono_literals;

namespace {
constexpr int kDomainFull = occ4d::testing::domains::kParticipantLimit;
}

TEST(ParticipantLimit, TheServerPastTheLimitIsToldWhatToChangeAndClientsNeedNoIndex) {
  std::vector<int> taken;
  for (int index = 0; index <= occ4d::transport::kMaxAutoParticipantIndex; ++index) {
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    ASSERT_GE(fd, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(7400 + 250 * kDomainFull + 10 + 2 * index));
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0)
        << "port of index " << index << " in use";
    taken.push_back(fd);
  }
  occ4d::testing::ChildProcess server({OCC4D_SERVER_EXE, "--domain", std::to_string(kDomainFull)});
  EXPECT_EQ(server.wait(60s), 1) << server.output();
  const std::string& what = server.output();
  EXPECT_NE(what.find("participant indices"), std::string::npos) << what;
  EXPECT_NE(what.find("MaxAutoParticipantIndex"), std::string::npos) << what;
  EXPECT_NE(what.find("--domain"), std::string::npos) << what;

  // A publisher (like every client) joins on ephemeral ports: the full index range does not stop it.
  occ4d::client::Options o;
  o.domain_id = kDomainFull;
  EXPECT_NO_THROW(occ4d::client::FramePublisher publisher(o));
  for (int fd : taken) ::close(fd);
}
