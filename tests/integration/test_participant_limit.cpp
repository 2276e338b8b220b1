// The built-in Cyclone config admits kMaxAutoParticipantIndex + 1 occ4d processes per domain and
// host. The next one used to fail with "cannot create DDS domain: Error" (Cyclone's reason lost);
// its error now says what is full and what to change. The test takes every participant index's
// discovery port itself, as that many running processes would; its domain lies below the
// ephemeral port range so that no unrelated socket can hold one of those ports (test_domains.hpp).

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "occ4d/client/client.hpp"
#include "occ4d/transport/participant.hpp"
#include "test_domains.hpp"

namespace {
constexpr int kDomainFull = occ4d::testing::domains::kParticipantLimit;
}

TEST(ParticipantLimit, TheParticipantPastTheLimitIsToldWhatToChange) {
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
  occ4d::client::Options o;
  o.domain_id = kDomainFull;
  o.timeout = std::chrono::milliseconds(2000);
  try {
    occ4d::client::Client c(o);
    ADD_FAILURE() << "a participant joined a domain with every index taken";
  } catch (const occ4d::client::Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("participant indices"), std::string::npos) << what;
    EXPECT_NE(what.find("MaxAutoParticipantIndex"), std::string::npos) << what;
    EXPECT_NE(what.find("--domain"), std::string::npos) << what;
  }
  for (int fd : taken) ::close(fd);
}
