#include "tests/team/netns_team.h"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

namespace deltamap::team {
namespace {

using core::Status;

constexpr const char kChildEnv[] = "DELTAMAP_TEAM_NETNS_CHILD";
constexpr const char kLossTable[] = "deltamap_loss";
// The first 8 bytes of an LCM channel name "DELTAMAP..." at UDP payload offset 8 (after LCM's
// 4-byte magic and 4-byte sequence number): bits 128..191 of the transport header.
constexpr const char kTeamChannelMatch[] = "@th,128,64 0x44454c54414d4150";

Status failure(const std::string& what) { return Status(core::StatusCode::kUnavailable, what); }

// argv as the NULL-terminated array exec wants (built before fork: the child only execs).
std::vector<char*> cArgv(std::vector<std::string>* argv) {
  std::vector<char*> out;
  for (std::string& a : *argv) out.push_back(a.data());
  out.push_back(nullptr);
  return out;
}

std::string joined(const std::vector<std::string>& argv) {
  std::string s;
  for (const std::string& a : argv) s += (s.empty() ? "" : " ") + a;
  return s;
}

bool onPath(const char* program) {
  const char* path = std::getenv("PATH");
  std::string dirs = path != nullptr ? path : "/usr/sbin:/usr/bin:/sbin:/bin";
  dirs += ":/usr/sbin:/sbin";
  std::stringstream ss(dirs);
  std::string dir;
  while (std::getline(ss, dir, ':')) {
    if (!dir.empty() && ::access((dir + "/" + program).c_str(), X_OK) == 0) return true;
  }
  return false;
}

}  // namespace

std::string missingCapability() {
  for (const char* tool : {"ip", "nft", "unshare"}) {
    if (!onPath(tool))
      return std::string("`") + tool + "` is not installed (scripts/install-deps.sh)";
  }
  // The probe the real run makes: a private namespace with lo up, a bridge and an nft table.
  const std::string probe =
      std::string("unshare ") + (::geteuid() == 0 ? "-n" : "-rn") +
      " sh -c 'ip link set lo up && ip link add deltamap_probe type bridge && "
      "nft add table inet deltamap_probe' >/dev/null 2>&1";
  const int status = std::system(probe.c_str());
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return "cannot make a network namespace with a bridge and nftables here (needs root or "
           "CAP_SYS_ADMIN + CAP_NET_ADMIN, or unprivileged user namespaces): `" +
           probe.substr(0, probe.find(" >/dev/null")) + "` failed";
  }
  return std::string();
}

bool insidePrivateNetns() { return std::getenv(kChildEnv) != nullptr; }

int runInPrivateNetns(const std::string& test_name) {
  char self[4096];
  const ssize_t n = ::readlink("/proc/self/exe", self, sizeof(self) - 1);
  if (n <= 0) return -1;
  self[n] = '\0';
  const std::string command =
      std::string(kChildEnv) + "=1 unshare " + (::geteuid() == 0 ? "-n" : "-rn") +
      " sh -c 'ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" "
      "--gtest_filter=" +
      test_name + "' " + self;
  const int status = std::system(command.c_str());
  if (!WIFEXITED(status)) return -1;
  return WEXITSTATUS(status);
}

// ---------------------------------------------------------------------------------------------
Process::Process(pid_t pid, std::string name, std::string log_path)
    : pid_(pid), name_(std::move(name)), log_path_(std::move(log_path)) {}

Process::~Process() {
  if (!reaped_) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status_, 0);
  }
}

bool Process::running() {
  if (reaped_) return false;
  const pid_t r = ::waitpid(pid_, &status_, WNOHANG);
  if (r == pid_) reaped_ = true;
  return !reaped_;
}

void Process::signal(int sig) {
  if (running()) ::kill(pid_, sig);
}

bool Process::wait(int timeout_ms, int* exit_status) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (running()) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  if (exit_status != nullptr) *exit_status = status_;
  return true;
}

std::string Process::logTail(std::size_t max_bytes) const {
  std::ifstream in(log_path_, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string all = ss.str();
  return all.size() <= max_bytes ? all : all.substr(all.size() - max_bytes);
}

// ---------------------------------------------------------------------------------------------
core::Result<std::unique_ptr<NetnsTeam>> NetnsTeam::create(int robots, const std::string& log_dir) {
  if (!insidePrivateNetns()) {
    return failure("NetnsTeam::create must run inside the private namespace (runInPrivateNetns)");
  }
  if (robots < 1 || robots > 200) return core::invalidArgument("robots must be in 1..200");
  std::unique_ptr<NetnsTeam> team(new NetnsTeam(log_dir));
  const std::vector<std::vector<std::string>> hub = {
      {"ip", "link", "add", "br0", "type", "bridge", "mcast_snooping", "0"},
      {"ip", "link", "set", "br0", "up"},
      {"ip", "addr", "add", "10.77.0.254/24", "dev", "br0"},
      {"ip", "route", "replace", "224.0.0.0/4", "dev", "br0"},
  };
  for (const auto& argv : hub) {
    auto r = team->run(-1, argv);
    if (!r) return r.status();
  }
  for (int k = 0; k < robots; ++k) {
    if (Status s = team->addRobot(k); !s) return s;
  }
  return team;
}

NetnsTeam::~NetnsTeam() {
  for (pid_t pid : anchors_) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, nullptr, 0);
  }
  for (int fd : netns_fds_) ::close(fd);
}

Status NetnsTeam::addRobot(int k) {
  int ready[2];
  if (::pipe(ready) != 0) return failure(std::string("pipe: ") + std::strerror(errno));
  const pid_t pid = ::fork();
  if (pid < 0) return failure(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    // The anchor: holds robot k's namespace until the harness kills it (or the test dies).
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    ::close(ready[0]);
    const char ok = ::unshare(CLONE_NEWNET) == 0 ? 1 : 0;
    if (::write(ready[1], &ok, 1) != 1) ::_exit(1);
    ::close(ready[1]);
    for (;;) ::pause();
  }
  ::close(ready[1]);
  char ok = 0;
  const ssize_t got = ::read(ready[0], &ok, 1);
  ::close(ready[0]);
  anchors_.push_back(pid);
  loss_percent_.push_back(0);
  if (got != 1 || ok != 1) return failure("robot namespace " + std::to_string(k) + ": unshare");
  const std::string ns_path = "/proc/" + std::to_string(pid) + "/ns/net";
  const int fd = ::open(ns_path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return failure("open " + ns_path + ": " + std::strerror(errno));
  netns_fds_.push_back(fd);
  const std::string host_end = "vh" + std::to_string(k);
  const std::string address = "10.77.0." + std::to_string(k + 1) + "/24";
  const std::vector<std::vector<std::string>> hub = {
      {"ip", "link", "add", host_end, "type", "veth", "peer", "name", "eth0", "netns",
       std::to_string(pid)},
      {"ip", "link", "set", host_end, "master", "br0"},
      {"ip", "link", "set", host_end, "up"},
  };
  for (const auto& argv : hub) {
    auto r = run(-1, argv);
    if (!r) return r.status();
  }
  const std::vector<std::vector<std::string>> inside = {
      {"ip", "link", "set", "lo", "up"},
      {"ip", "link", "set", "eth0", "up", "multicast", "on"},
      {"ip", "addr", "add", address, "dev", "eth0"},
      {"ip", "route", "add", "224.0.0.0/4", "dev", "eth0"},
  };
  for (const auto& argv : inside) {
    auto r = run(k, argv);
    if (!r) return r.status();
  }
  return Status::ok();
}

core::Result<std::unique_ptr<Process>> NetnsTeam::spawn(int k, const std::string& name,
                                                        const std::vector<std::string>& argv) {
  if (k < -1 || k >= robots()) return core::invalidArgument("no namespace " + std::to_string(k));
  if (argv.empty()) return core::invalidArgument("empty argv");
  const std::string log_path = log_dir_ + "/" + name + ".log";
  std::vector<std::string> args = argv;
  std::vector<char*> c_argv = cArgv(&args);
  const int ns_fd = k >= 0 ? netns_fds_[k] : -1;
  const pid_t pid = ::fork();
  if (pid < 0) return failure(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);  // a test killed mid-run takes its processes along
    if (ns_fd >= 0 && ::setns(ns_fd, CLONE_NEWNET) != 0) ::_exit(126);
    const int log = ::open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (log >= 0) {
      ::dup2(log, STDOUT_FILENO);
      ::dup2(log, STDERR_FILENO);
      ::close(log);
    }
    const int null_in = ::open("/dev/null", O_RDONLY);
    if (null_in >= 0) ::dup2(null_in, STDIN_FILENO);
    ::setpgid(0, 0);  // its own group: a signal to the test's group does not reach it
    ::execv(c_argv[0], c_argv.data());
    ::_exit(127);
  }
  return std::make_unique<Process>(pid, name, log_path);
}

core::Result<std::string> NetnsTeam::run(int k, const std::vector<std::string>& argv,
                                         const std::string& stdin_text) {
  if (k < -1 || k >= robots()) return core::invalidArgument("no namespace " + std::to_string(k));
  std::vector<std::string> args = argv;
  std::vector<char*> c_argv = cArgv(&args);
  int in[2], out[2];
  if (::pipe(in) != 0 || ::pipe(out) != 0) return failure("pipe");
  const int ns_fd = k >= 0 ? netns_fds_[k] : -1;
  const pid_t pid = ::fork();
  if (pid < 0) return failure(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    if (ns_fd >= 0 && ::setns(ns_fd, CLONE_NEWNET) != 0) ::_exit(126);
    ::dup2(in[0], STDIN_FILENO);
    ::dup2(out[1], STDOUT_FILENO);
    ::dup2(out[1], STDERR_FILENO);
    ::close(in[0]);
    ::close(in[1]);
    ::close(out[0]);
    ::close(out[1]);
    ::execvp(c_argv[0], c_argv.data());
    ::_exit(127);
  }
  ::close(in[0]);
  ::close(out[1]);
  std::size_t written = 0;
  while (written < stdin_text.size()) {
    const ssize_t w = ::write(in[1], stdin_text.data() + written, stdin_text.size() - written);
    if (w <= 0) break;
    written += static_cast<std::size_t>(w);
  }
  ::close(in[1]);
  std::string output;
  char buffer[4096];
  for (;;) {
    const ssize_t r = ::read(out[0], buffer, sizeof(buffer));
    if (r <= 0) break;
    output.append(buffer, static_cast<std::size_t>(r));
  }
  ::close(out[0]);
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return failure("`" + joined(argv) + "` in namespace " + std::to_string(k) +
                   " failed: " + output);
  }
  return output;
}

Status NetnsTeam::setLoss(int k, int percent) {
  if (k < 0 || k >= robots()) return core::invalidArgument("no robot " + std::to_string(k));
  if (percent < 0 || percent > 100) return core::invalidArgument("loss percent not in 0..100");
  if (loss_percent_[k] > 0 || percent == 0) {
    (void)run(k, {"nft", "delete", "table", "inet", kLossTable});  // absent is fine
  }
  loss_percent_[k] = percent;
  if (percent == 0) return Status::ok();
  const std::string match = "udp dport " + std::to_string(kLcmPort) + " " + kTeamChannelMatch;
  const std::string rules = std::string("table inet ") + kLossTable +
                            " {\n"
                            "  chain input {\n"
                            "    type filter hook input priority 0; policy accept;\n"
                            "    " +
                            match + " counter\n    " + match + " numgen random mod 100 < " +
                            std::to_string(percent) + " counter drop\n  }\n}\n";
  auto r = run(k, {"nft", "-f", "-"}, rules);
  return r ? Status::ok() : r.status();
}

core::Result<LossCounters> NetnsTeam::lossCounters(int k) {
  if (k < 0 || k >= robots()) return core::invalidArgument("no robot " + std::to_string(k));
  LossCounters counters;
  if (loss_percent_[k] == 0) return counters;
  auto listing = run(k, {"nft", "list", "table", "inet", kLossTable});
  if (!listing) return listing.status();
  // Two rules in order: "counter packets N" of all team datagrams, then of the dropped ones.
  std::vector<std::uint64_t> values;
  std::size_t at = 0;
  const std::string key = "counter packets ";
  while ((at = listing->find(key, at)) != std::string::npos) {
    at += key.size();
    values.push_back(std::strtoull(listing->c_str() + at, nullptr, 10));
  }
  if (values.size() != 2) return failure("unexpected nft listing: " + *listing);
  counters.team_packets = values[0];
  counters.dropped = values[1];
  return counters;
}

}  // namespace deltamap::team
