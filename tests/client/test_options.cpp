// client::Options checked before a domain is joined: a timeout that no deadline can hold is
// refused with its value (issue 30: Client(timeout=inf) failed at once "within
// -9223372036854775808 ms", the infinity converted to INT64_MIN).

#include <gtest/gtest.h>

#include <chrono>
#include <limits>
#include <string>

#include "../integration/test_domains.hpp"
#include "occ4d/client/client.hpp"
#include "occ4d/client/export.hpp"
#include "occ4d/client/publisher.hpp"

namespace occ4d::client {
namespace {

using namespace std::chrono_literals;

Options withTimeout(std::chrono::milliseconds timeout) {
  Options o;
  o.domain_id = occ4d::testing::domains::kClientOptions;
  o.timeout = timeout;
  return o;
}

/// The message of the Error(kBadRequest) that `make` throws, or a failure.
template <typename F>
std::string badRequestOf(F&& make) {
  try {
    make();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), Error::Kind::kBadRequest) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no error thrown";
  return "";
}

TEST(ClientOptions, TimeoutsNoDeadlineCanHoldAreRefusedWithTheirValue) {
  const auto min = std::chrono::milliseconds(std::numeric_limits<int64_t>::min());
  const auto max = std::chrono::milliseconds::max();
  for (const auto bad : {min, max, -1ms, 0ms, std::chrono::milliseconds(std::chrono::hours(25))}) {
    const std::string value = std::to_string(bad.count()) + " ms";
    std::string why = badRequestOf([&] { Client c(withTimeout(bad)); });
    EXPECT_NE(why.find("Options.timeout must be in 1..86400000 ms (24 h), got " + value), std::string::npos)
        << why;
    why = badRequestOf([&] { ExportClient c(withTimeout(bad)); });
    EXPECT_NE(why.find("Options.timeout must be in 1..86400000 ms"), std::string::npos) << why;
    why = badRequestOf([&] { ExportClient c(withTimeout(1s), bad); });
    EXPECT_NE(why.find("ExportClient call_timeout must be in 1..86400000 ms (24 h), got " + value),
              std::string::npos)
        << why;
    why = badRequestOf([&] { FramePublisher p(withTimeout(bad)); });
    EXPECT_NE(why.find("Options.timeout must be in 1..86400000 ms"), std::string::npos) << why;
    if (bad.count() != 0) {
      Options o = withTimeout(1s);
      o.connect_timeout = bad;
      why = badRequestOf([&] { Client c(o); });
      EXPECT_NE(
          why.find("Options.connect_timeout must be in 0..86400000 ms (24 h; 0 = Options.timeout), got " +
                   value),
          std::string::npos)
          << why;
    }
  }
}

TEST(ClientOptions, AFiniteTimeoutWithNoServerFailsAfterItsWait) {
  // The bound is not in the way of an ordinary wait: no server on this domain, so the
  // constructor waits its 200 ms and says so.
  const auto t0 = std::chrono::steady_clock::now();
  try {
    Client c(withTimeout(200ms));
    ADD_FAILURE() << "a server answered on the test's empty domain";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), Error::Kind::kNoServer) << e.what();
    EXPECT_NE(std::string(e.what()).find("within 200 ms"), std::string::npos) << e.what();
  }
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 200ms);
}

}  // namespace
}  // namespace occ4d::client
