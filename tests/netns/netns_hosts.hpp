#pragma once
// Hosts on this machine for multi-host tests: network namespaces h1..hN, each with an eth0 at
// 10.77.0.<i>/24 on a veth pair whose other end is a port of a bridge in a "switch" namespace.
// Cutting host i's link takes its switch port down; restoring brings it up again. Needs root
// (CAP_NET_ADMIN and CAP_SYS_ADMIN) and iproute2.

#include <unistd.h>

#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "occ4d/model/status.hpp"

namespace occ4d::testing {

class NetnsHosts {
 public:
  /// Success, or why these tests cannot run here.
  static Status available() {
    if (geteuid() != 0)
      return Status::error(
          "these tests make network namespaces (ip netns, veth pairs) and need root; run them as root (CI "
          "does)");
    if (::access("/usr/sbin/ip", X_OK) != 0 && ::access("/sbin/ip", X_OK) != 0)
      return Status::error("iproute2 ('ip') is not installed: run tools/setup-debian.sh");
    return Status::success();
  }

  explicit NetnsHosts(int hosts) : tag_("o4d" + std::to_string(getpid() % 100000)), hosts_(hosts) {
    cleanup();
    run("ip netns add " + sw());
    run("ip -n " + sw() + " link add br0 type bridge");
    run("ip -n " + sw() + " link set br0 up");
    for (int i = 1; i <= hosts_; ++i) {
      run("ip netns add " + ns(i));
      run("ip link add " + port(i) + " type veth peer name eth0 netns " + ns(i));
      run("ip link set " + port(i) + " netns " + sw());
      run("ip -n " + sw() + " link set " + port(i) + " master br0 up");
      run("ip -n " + ns(i) + " addr add " + address(i) + "/24 dev eth0");
      run("ip -n " + ns(i) + " link set eth0 up");
      run("ip -n " + ns(i) + " link set lo up");
    }
    // Every link up (the carrier follows its peer's state) before a test starts on them.
    for (int i = 1; i <= hosts_; ++i)
      run("for k in $(seq 100); do ip -n " + ns(i) +
          " link show eth0 | grep -q 'state UP' && exit 0; sleep 0.1; "
          "done; exit 1");
  }
  ~NetnsHosts() { cleanup(); }
  NetnsHosts(const NetnsHosts&) = delete;
  NetnsHosts& operator=(const NetnsHosts&) = delete;

  std::string ns(int i) const { return tag_ + "-h" + std::to_string(i); }
  static std::string address(int i) { return "10.77.0." + std::to_string(i); }
  /// argv run inside host i.
  std::vector<std::string> on(int i, std::vector<std::string> argv) const {
    std::vector<std::string> full = {ipPath(), "netns", "exec", ns(i)};
    full.insert(full.end(), argv.begin(), argv.end());
    return full;
  }
  void cut(int i) { run("ip -n " + sw() + " link set " + port(i) + " down"); }
  void restore(int i) { run("ip -n " + sw() + " link set " + port(i) + " up"); }

 private:
  std::string sw() const { return tag_ + "-sw"; }
  std::string port(int i) const { return tag_ + "p" + std::to_string(i); }
  static std::string ipPath() { return ::access("/usr/sbin/ip", X_OK) == 0 ? "/usr/sbin/ip" : "/sbin/ip"; }
  static void run(const std::string& cmd) {
    if (std::system(cmd.c_str()) != 0) throw std::runtime_error("netns setup failed: " + cmd);
  }
  void cleanup() {
    // Deleting the namespaces removes their veth ends and the bridge.
    std::string cmd = "ip netns del " + sw() + " 2>/dev/null";
    for (int i = 1; i <= hosts_; ++i) cmd += "; ip netns del " + ns(i) + " 2>/dev/null";
    if (std::system(cmd.c_str()) != 0) {
      // Nothing to delete on a first setup.
    }
  }

  std::string tag_;
  int hosts_;
};

}  // namespace occ4d::testing
