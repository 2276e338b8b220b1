#include "occ4d/import/pandaset.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

extern char** environ;

namespace occ4d::import {

namespace fs = std::filesystem;

namespace {

constexpr const char* kInstallHint = "install python3-pandas (tools/setup-debian.sh)";

std::string readAll(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  std::string m = s.str();
  while (!m.empty() && (m.back() == '\n' || m.back() == ' ')) m.pop_back();
  return m;
}

}  // namespace

StatusOr<InputFormat> detectFormat(const std::string& root) {
  const fs::path r(root);
  std::error_code ec;
  if (!fs::is_directory(r, ec))
    return Status::error(root + ": not a directory (occ4d's import format or a PandaSet scene)");
  if (fs::exists(r / "sequence.json", ec)) return InputFormat::kOcc4d;
  if (fs::is_directory(r / "lidar", ec) && fs::is_directory(r / "annotations", ec))
    return InputFormat::kPandaSet;
  return Status::error(root +
                       ": neither occ4d's import format (sequence.json is missing) nor a PandaSet scene "
                       "(lidar/ and annotations/); give --format to say which it should be");
}

TempDir::TempDir(const std::string& prefix) {
  std::string tmpl = (fs::temp_directory_path() / (prefix + "XXXXXX")).string();
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (::mkdtemp(buf.data())) path_ = buf.data();
}

TempDir::~TempDir() {
  if (path_.empty()) return;
  std::error_code ec;
  fs::remove_all(path_, ec);
}

std::string pandasetConverter() {
  if (const char* env = std::getenv("OCC4D_PANDASET_CONVERTER"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "occ4d" / "pandaset_to_occ4d.py";
    if (fs::exists(installed, ec)) return installed.string();
  }
  return OCC4D_PANDASET_SCRIPT_SOURCE;
}

Status convertPandaSet(const std::string& root, const std::string& out_dir, const PandaSetOptions& opt) {
  const std::string python = opt.python.empty() ? std::string(OCC4D_PYTHON3) : opt.python;
  const std::string script = opt.script.empty() ? pandasetConverter() : opt.script;
  if (::access(python.c_str(), X_OK) != 0)
    return Status::error("reading PandaSet needs " + python + " with pandas, and " + python +
                         " is missing: " + kInstallHint);
  std::error_code ec;
  if (!fs::exists(script, ec))
    return Status::error("the PandaSet converter " + script +
                         " is missing (set OCC4D_PANDASET_CONVERTER to tools/import/pandaset_to_occ4d.py)");
  const fs::path log = fs::path(out_dir) / "converter.stderr";
  const fs::path seq = fs::path(out_dir);
  std::vector<std::string> args = {python,       script,     root,
                                   seq.string(), "--sensor", std::to_string(opt.sensor)};
  if (opt.quiet) args.push_back("--quiet");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = 0;
  const int err = posix_spawn(&pid, python.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (err != 0)
    return Status::error("cannot run " + python + " (" + std::string(std::strerror(err)) +
                         "): " + kInstallHint);
  int wstatus = 0;
  while (::waitpid(pid, &wstatus, 0) < 0 && errno == EINTR) {
  }
  std::string msg = readAll(log);
  fs::remove(log, ec);
  const std::string prefix = "occ4d-import: ";
  if (msg.rfind(prefix, 0) == 0) msg = msg.substr(prefix.size());
  if (!WIFEXITED(wstatus))
    return Status::error("the PandaSet converter " + script + " was killed" +
                         (msg.empty() ? "" : ": " + msg));
  const int rc = WEXITSTATUS(wstatus);
  if (rc == 0) return Status::success();
  if (rc == 3 || msg.find("No module named") != std::string::npos)
    return Status::error(msg.find(kInstallHint) != std::string::npos
                             ? msg
                             : "reading PandaSet needs pandas for " + python + ": " + kInstallHint + " (" +
                                   msg + ")");
  return Status::error(
      msg.empty() ? "the PandaSet converter " + script + " failed (exit " + std::to_string(rc) + ")" : msg);
}

}  // namespace occ4d::import
