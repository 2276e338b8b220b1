// occ4d_fuzz_peer run as a user runs it, against a real occ4d-server: a short mutation run and
// a replay of the kept corpus must leave the server answering; and the fuzzer itself must notice
// a server that crashes or hangs (otherwise its "0 crashes" would prove nothing).

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "../integration/process.hpp"
#include "../integration/test_domains.hpp"

using namespace occ4d::testing;
using namespace std::chrono_literals;
namespace fs = std::filesystem;

namespace {

constexpr const char* kCorpus = OCC4D_SOURCE_DIR "/tests/fuzz/peer_corpus";

fs::path freshDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("occ4d_fuzz_peer_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<std::string> peerArgs(int domain, const fs::path& dir, std::vector<std::string> more) {
  std::vector<std::string> argv = {OCC4D_FUZZ_PEER_EXE, "--domain", std::to_string(domain), "--crash-dir",
                                   (dir / "out").string()};
  argv.insert(argv.end(), more.begin(), more.end());
  return argv;
}

/// The server as the fuzzer starts it: exports into `dir`, at most 8 MB of them.
std::vector<std::string> ownServer(const fs::path& dir) {
  return {"--server",     OCC4D_SERVER_EXE,
          "--server-arg", "--set",
          "--server-arg", "export_dir=" + (dir / "exports").string(),
          "--server-arg", "--set",
          "--server-arg", "requests.export_max_disk_mb=8"};
}

/// A count the fuzzer's last progress line reports ("<n> <what>"). (No std::regex: GCC 12 warns
/// inside it under ASan, and the build has -Werror.)
uint64_t reported(const std::string& output, const std::string& what) {
  const size_t at = output.rfind(" " + what);
  if (at == std::string::npos) return 0;
  size_t from = at;
  while (from > 0 && std::isdigit(static_cast<unsigned char>(output[from - 1]))) --from;
  return from == at ? 0 : std::stoull(output.substr(from, at - from));
}

/// The server's pid, from the fuzzer's first line "... (pid N) ...".
pid_t serverPid(const std::string& output) {
  const size_t at = output.find("(pid ");
  return at == std::string::npos ? 0 : pid_t(std::stol(output.substr(at + 5)));
}

}  // namespace

TEST(FuzzPeer, MutatedFramesAndRequestsLeaveTheServerAnswering) {
  const fs::path dir = freshDir("run");
  std::vector<std::string> args = ownServer(dir);
  for (const char* a : {"--seconds", "30", "--seed", "7", "--corpus", kCorpus, "--save"}) args.push_back(a);
  args.push_back((dir / "found").string());
  ChildProcess peer(peerArgs(domains::kFuzzPeer, dir, args));
  const int rc = peer.wait(600s);
  const std::string& out = peer.output();
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("0 crashes, 0 hangs"), std::string::npos) << out;
  // Not vacuous: mutants reached the server and came back as replies and verdicts of many kinds.
  EXPECT_GT(reported(out, "delivered"), 500u) << out;
  EXPECT_GT(reported(out, "replies"), 100u) << out;
  EXPECT_GT(reported(out, "frame acks"), 50u) << out;
  EXPECT_GT(reported(out, "reasons"), 20u) << out;
  fs::remove_all(dir);
}

TEST(FuzzPeer, ReplaysTheKeptCorpusWithTheServerAnswering) {
  ASSERT_TRUE(fs::is_directory(kCorpus)) << kCorpus;
  const fs::path dir = freshDir("replay");
  std::vector<std::string> args = ownServer(dir);
  args.insert(args.end(), {"--replay", kCorpus});
  ChildProcess peer(peerArgs(domains::kFuzzPeerReplay, dir, args));
  const int rc = peer.wait(600s);
  ASSERT_EQ(rc, 0) << peer.output();
  EXPECT_GT(reported(peer.output(), "delivered"), 20u) << peer.output();
  fs::remove_all(dir);
}

TEST(FuzzPeer, ReportsAServerThatCrashesWithItsLastInputs) {
  const fs::path dir = freshDir("crash");
  std::vector<std::string> args = ownServer(dir);
  args.insert(args.end(), {"--seconds", "600"});
  ChildProcess peer(peerArgs(domains::kFuzzPeerCrash, dir, args));
  ASSERT_TRUE(peer.waitForOutput("(pid ", 180s)) << peer.output();
  const pid_t server = serverPid(peer.output());
  ASSERT_GT(server, 0) << peer.output();
  kill(server, SIGSEGV);  // what a crash looks like from outside
  const int rc = peer.wait(180s);
  EXPECT_EQ(rc, 1) << peer.output();
  // 11 (SIGSEGV), or 6 under ASan, whose handler reports the SEGV and aborts.
  EXPECT_NE(peer.output().find("the server killed by signal"), std::string::npos) << peer.output();
  size_t inputs = 0;
  for (const auto& e : fs::directory_iterator(dir / "out")) inputs += e.path().extension() == ".hex";
  EXPECT_GT(inputs, 0u) << "no inputs kept for a replay";
  fs::remove_all(dir);
}

TEST(FuzzPeer, ReportsAServerThatStopsAnswering) {
  const fs::path dir = freshDir("hang");
  // Its log goes to a file: a pipe nobody reads while the peer runs would fill with the refusals'
  // warnings and block the server, a hang of the test's own making.
  const fs::path log = dir / "server.log";
  ChildProcess server({"/bin/sh", "-c",
                       std::string("exec ") + OCC4D_SERVER_EXE + " --domain " +
                           std::to_string(domains::kFuzzPeerHang) + " --log-level warn --set export_dir=" +
                           (dir / "exports").string() + " > " + log.string() + " 2>&1"});
  // -F: the server's shell may not have created the log yet (plain -f then exits at once).
  ChildProcess ready({"/bin/sh", "-c", "exec tail -n +1 -F " + log.string() + " 2>/dev/null"});
  ASSERT_TRUE(ready.waitForOutput("ready", 120s)) << ready.output();
  ready.signal(SIGKILL);
  ChildProcess peer(peerArgs(domains::kFuzzPeerHang, dir, {"--seconds", "600", "--probe-timeout-s", "20"}));
  ASSERT_TRUE(peer.waitForOutput("honest checks answered", 180s)) << peer.output();
  server.signal(SIGSTOP);  // a hang: alive, and answering nothing
  const int rc = peer.wait(180s);
  server.signal(SIGCONT);
  EXPECT_EQ(rc, 1) << peer.output();
  EXPECT_NE(peer.output().find("was not answered within"), std::string::npos) << peer.output();
  fs::remove_all(dir);
}
