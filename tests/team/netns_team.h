#pragma once

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/types/status.h"

// The multi-process team harness: one network namespace per robot, joined by veth pairs to a
// bridge in the test's own private namespace (the hub), and packet loss injected with nftables
// inside a robot's namespace. Nothing reaches the host's network: the hub itself is a namespace
// the test made (unshare -n), and every namespace dies with its last process.
//
// Why one namespace per robot rather than one shared lo: on a shared lo a multicast datagram
// passes the input hook once for all receivers, so a drop rule loses it for the whole team at
// once (correlated loss, like a sender's radio failing). With a namespace per robot each
// receiver's input hook decides alone: independent loss on every link, as on WiFi, and a
// message one robot missed may still reach the others. It also makes each daemon's multicast
// group membership, interface and MTU (1500, so messages above one frame are IP-fragmented as
// on Ethernet) its own.
namespace deltamap::team {

// LCM's UDP multicast port and group inside the namespaces. ttl=1, not the host's ttl=0: a
// datagram must cross one veth and the bridge to reach another robot's namespace (ttl=0 never
// leaves the sender's own stack). That is safe here: the hub namespace has no interface to the
// outside, only the bridge and the robots' veths.
inline constexpr int kLcmPort = 7667;
inline constexpr const char kLcmUrl[] = "udpm://239.255.76.67:7667?ttl=1";

// Why the harness cannot run here (empty when it can): not root / no CAP_SYS_ADMIN and
// CAP_NET_ADMIN, no `ip` or `nft`. Probes by making (and dropping) a namespace in a child.
std::string missingCapability();

// True inside the private hub namespace that runInPrivateNetns re-ran this test in.
bool insidePrivateNetns();

// Re-runs the current test binary, filtered to `test_name` ("Suite.Name"), inside a new network
// namespace whose lo is up with multicast routed to it; returns its exit status (0 = passed).
// The caller checks insidePrivateNetns() first and runs the body there.
int runInPrivateNetns(const std::string& test_name);

// A process the harness started (in the hub or in a robot's namespace), its output in a log.
class Process {
 public:
  Process(pid_t pid, std::string name, std::string log_path);
  ~Process();  // SIGKILLs and reaps it if still running
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  const std::string& name() const { return name_; }
  const std::string& logPath() const { return log_path_; }
  // True while it has not exited (reaps it when it has).
  bool running();
  // Sends a signal (no-op after exit).
  void signal(int sig);
  // Waits up to timeout_ms for it to exit; returns false if it is still running. exit_status
  // (optional) receives the waitpid status.
  bool wait(int timeout_ms, int* exit_status = nullptr);
  // The last `max_bytes` of its log, for failure messages.
  std::string logTail(std::size_t max_bytes = 4000) const;

 private:
  pid_t pid_;
  std::string name_;
  std::string log_path_;
  bool reaped_ = false;
  int status_ = 0;
};

// Loss counters of one robot namespace's drop rule (nftables counters).
struct LossCounters {
  std::uint64_t team_packets = 0;  // deltamap team datagrams that arrived at the namespace
  std::uint64_t dropped = 0;       // of those, dropped by the rule
};

// The team's namespaces. Create from inside the private hub namespace.
class NetnsTeam {
 public:
  // Makes the bridge in the hub (10.77.0.254/24, multicast routed to it, snooping off) and
  // `robots` namespaces, robot k (0-based) with eth0 at 10.77.0.(k+1)/24, lo up, multicast
  // routed to eth0. log_dir receives the processes' logs.
  static core::Result<std::unique_ptr<NetnsTeam>> create(int robots, const std::string& log_dir);
  ~NetnsTeam();  // kills every process, then the namespaces
  NetnsTeam(const NetnsTeam&) = delete;
  NetnsTeam& operator=(const NetnsTeam&) = delete;

  int robots() const { return static_cast<int>(anchors_.size()); }
  const std::string& logDir() const { return log_dir_; }

  // Starts argv (argv[0] an absolute path) in robot k's namespace, or in the hub for k = -1,
  // with stdout and stderr to <log_dir>/<name>.log (appended, so a restart keeps the history).
  core::Result<std::unique_ptr<Process>> spawn(int k, const std::string& name,
                                               const std::vector<std::string>& argv);
  // Runs argv to completion in namespace k (-1: hub); returns its output, or an error with it.
  core::Result<std::string> run(int k, const std::vector<std::string>& argv,
                                const std::string& stdin_text = std::string());

  // Drops `percent` % (0..100) of the deltamap team datagrams (LCM channels "DELTAMAP*": tiles,
  // digests, requests, auctions, poses, status) arriving in robot k's namespace, at random per
  // datagram (nftables numgen). The simulator's HAL channels (SIM_*) stand for the robot's own
  // cables and are never dropped. 0 removes the rule. Replaces any earlier rule of k.
  core::Status setLoss(int k, int percent);
  // The counters of robot k's rule (zeros when none).
  core::Result<LossCounters> lossCounters(int k);

 private:
  NetnsTeam(std::string log_dir) : log_dir_(std::move(log_dir)) {}
  core::Status addRobot(int k);

  std::string log_dir_;
  std::vector<pid_t> anchors_;  // one sleeping process holding each robot's namespace
  std::vector<int> netns_fds_;  // /proc/<anchor>/ns/net, for setns() in spawned children
  std::vector<int> loss_percent_;
};

}  // namespace deltamap::team
