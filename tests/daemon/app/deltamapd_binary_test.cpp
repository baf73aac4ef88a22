// Tests of the deltamapd binary itself: exit codes and one-line errors for every class of bad
// configuration, --help, --print-config read back, the sample configurations, and kill -9 at
// random moments against the LMS200 / P2OS emulator programs (serial backend, memq:// LCM).

#include <fcntl.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "daemon/persistence/snapshot_codec.h"
#include "daemon/persistence/snapshot_store.h"
#include "hal/files/file_io.h"
#include "hal/files/ros_map.h"
#include "tests/daemon/support/temp_folder.h"

namespace deltamap::daemon {
namespace {

using testing::TempFolder;

const std::string kBin = std::string(DELTAMAP_BINARY_DIR) + "/bin/";

// A child process with stdout / stderr in files.
class Process {
 public:
  Process(const std::vector<std::string>& args, const std::string& out, const std::string& err,
          const std::vector<std::pair<std::string, std::string>>& env = {})
      : out_(out), err_(err) {
    pid_ = fork();
    if (pid_ == 0) {
      for (const auto& [key, value] : env) setenv(key.c_str(), value.c_str(), 1);
      const int o = ::open(out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(o, 1);
      dup2(e, 2);
      std::vector<char*> argv;
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(argv[0], argv.data());
      _exit(127);
    }
  }
  ~Process() {
    if (pid_ > 0 && !waited_) {
      kill(pid_, SIGKILL);
      wait();
    }
  }
  // Waits for the exit; the exit code, or 128 + signal.
  int wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    waited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  void signal(int sig) { kill(pid_, sig); }
  std::string out() const { return slurp(out_); }
  std::string err() const { return slurp(err_); }
  static std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

 private:
  pid_t pid_ = -1;
  bool waited_ = false;
  std::string out_, err_;
};

struct RunResult {
  int code;
  std::string out, err;
};

RunResult runDeltamapd(const TempFolder& dir, std::vector<std::string> args) {
  args.insert(args.begin(), kBin + "deltamapd");
  Process p(args, dir.file("stdout.txt"), dir.file("stderr.txt"));
  const int code = p.wait();
  return {code, p.out(), p.err()};
}

int lines(const std::string& text) {
  int n = 0;
  for (char c : text) n += c == '\n';
  return n;
}

void writeText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// A 40 m x 40 m open map (big enough for every sample configuration's start pose).
std::string writeOpenMap(const TempFolder& dir) {
  core::ProbabilityGrid p;
  p.geometry = *core::GridGeometry::create({0, 0, 0}, 0.1, 400, 400);
  p.cells.assign(400 * 400, 0);
  for (int i = 0; i < 400; ++i) {
    p.cells[static_cast<std::size_t>(i)] = 100;
    p.cells[static_cast<std::size_t>(399 * 400 + i)] = 100;
  }
  const std::string path = dir.file("open.yaml");
  EXPECT_TRUE(hal::saveRosMap(path, p).isOk());
  return path;
}

TEST(DeltamapdBinaryTest, HelpExitsZeroAndNamesTheOptionsAndExitCodes) {
  TempFolder dir("deltamapd_help");
  const RunResult r = runDeltamapd(dir, {"--help"});
  EXPECT_EQ(r.code, 0);
  for (const char* word : {"--check-config", "--print-config", "--set", "--map", "--robot-id",
                           "--lcm-url", "--snapshot-dir", "Exit codes", "SIGTERM"}) {
    EXPECT_NE(r.out.find(word), std::string::npos) << word;
  }
}

TEST(DeltamapdBinaryTest, EachClassOfBadInputIsOneClearLineAndExitCodeTwo) {
  TempFolder dir("deltamapd_bad");
  const std::string map = writeOpenMap(dir);
  const std::string good = "robot_id: 1\nmap_file: " + map + "\ninitial_pose: [5, 5, 0]\n";
  struct Case {
    const char* what;
    std::string yaml;
    std::vector<std::string> args;
    const char* expect;
  } cases[] = {
      {"unknown key", good + "motion: {cruise_speed: 1}\n", {}, "motion.cruise_speed: unknown key"},
      {"unknown section", good + "mapper: {}\n", {}, "mapper: unknown key"},
      {"wrong type", good + "loop: {scan_wait_ms: soon}\n", {}, "expected an integer"},
      {"wrong type (bool)", good + "persistence: {resume: maybe}\n", {}, "expected true or false"},
      {"out of range", "robot_id: 256\nmap_file: " + map + "\n", {}, "robot_id: 256 is outside"},
      {"not finite", good + "motion: {cruise_v_mps: .inf}\n", {}, "must be a finite number"},
      {"inconsistent",
       good + "mapping: {change_detector: {q_on: 0.01, q_off: 0.02}}\n",
       {},
       "q_off"},
      {"bad backend", good + "hal: {laser: usb}\n", {}, "hal.laser: unknown backend"},
      {"malformed yaml", good + "loop: {scan_wait_ms: [1, 2\n", {}, "cfg.yaml:"},
      {"not a mapping", "- 1\n- 2\n", {}, "expected a mapping"},
      {"no map", "robot_id: 1\n", {}, "map_file: a prior map is required"},
      {"missing map", "robot_id: 1\nmap_file: " + dir.file("nope.yaml") + "\n", {}, "nope.yaml"},
      {"pose outside the map",
       "map_file: " + map + "\ninitial_pose: [99, 5, 0]\n",
       {},
       "lies outside the map"},
      {"bad --set", good, {"--set", "loop.scan_wait_ms"}, "expected key.path=value"},
      {"--set wrong type", good, {"--set", "motion.enabled=3"}, "expected true or false"},
      {"--set unknown key", good, {"--set", "loop.wait=3"}, "loop.wait: unknown key"},
      {"bad --robot-id", good, {"--robot-id", "-3"}, "robot_id: -3 is outside"},
      {"unknown flag", good, {"--frobnicate"}, "--frobnicate"},
      {"missing config file", "", {"--config-is-positional"}, ""},
  };
  for (const Case& c : cases) {
    const std::string cfg = dir.file("cfg.yaml");
    writeText(cfg, c.yaml);
    for (bool check : {true, false}) {
      std::vector<std::string> args = {cfg};
      args.insert(args.end(), c.args.begin(), c.args.end());
      if (check) args.push_back("--check-config");
      const RunResult r = runDeltamapd(dir, args);
      EXPECT_EQ(r.code, 2) << c.what << (check ? " (--check-config)" : "") << ": " << r.err;
      EXPECT_EQ(lines(r.err), 1) << c.what << ": " << r.err;
      EXPECT_NE(r.err.find(c.expect), std::string::npos) << c.what << ": " << r.err;
    }
  }
  const RunResult missing = runDeltamapd(dir, {dir.file("absent.yaml")});
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.err.find("absent.yaml: cannot open"), std::string::npos) << missing.err;
  const RunResult none = runDeltamapd(dir, {});
  EXPECT_EQ(none.code, 2) << none.err;
}

TEST(DeltamapdBinaryTest, PrintedConfigurationReadsBackToTheSameText) {
  TempFolder dir("deltamapd_print");
  const std::string map = writeOpenMap(dir);
  writeText(dir.file("a.yaml"), "robot_id: 7\nmap_file: " + map +
                                    "\nmotion: {scan_period_s: 0.0133333333333}\n"
                                    "mapping: {tracker: {T_robot_laser: [0.16, 0, 0.01]}}\n");
  const RunResult first =
      runDeltamapd(dir, {dir.file("a.yaml"), "--print-config", "--set", "loop.scan_wait_ms=50",
                         "--set", "exchange.max_peers=3"});
  ASSERT_EQ(first.code, 0) << first.err;
  EXPECT_NE(first.out.find("scan_wait_ms: 50"), std::string::npos);
  EXPECT_NE(first.out.find("max_peers: 3"), std::string::npos);
  writeText(dir.file("b.yaml"), first.out);
  const RunResult second = runDeltamapd(dir, {dir.file("b.yaml"), "--print-config"});
  ASSERT_EQ(second.code, 0) << second.err;
  EXPECT_EQ(second.out, first.out);
  EXPECT_GT(lines(first.out), 140);  // every key of every section
}

TEST(DeltamapdBinaryTest, SampleConfigurationsPassCheckConfig) {
  TempFolder dir("deltamapd_samples");
  const std::string map = writeOpenMap(dir);
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(std::string(DELTAMAP_SOURCE_DIR) +
                                                               "/config/deltamapd")) {
    if (entry.path().extension() != ".yaml") continue;
    const RunResult r =
        runDeltamapd(dir, {entry.path().string(), "--map", map, "--snapshot-dir", dir.file("snap"),
                           "--output-dir", dir.file("out"), "--check-config"});
    EXPECT_EQ(r.code, 0) << entry.path() << ": " << r.err;
    EXPECT_NE(r.out.find("configuration OK"), std::string::npos) << r.out;
    ++checked;
  }
  EXPECT_GE(checked, 4);
}

// The deltamap-lms200-emulator room (laser at the origin: 6 m ahead, 2 m behind, 3 m left,
// 4 m right, a 0.3 m pillar at (2, 0.5)).
std::string writeRoomMap(const TempFolder& dir) {
  core::ProbabilityGrid p;
  p.geometry = *core::GridGeometry::create({-3.0, -5.0, 0.0}, 0.05, 200, 180);
  p.cells.assign(200 * 180, -1);
  for (int cy = 0; cy < 180; ++cy) {
    for (int cx = 0; cx < 200; ++cx) {
      double x, y;
      p.geometry.cellCenter({cx, cy}, &x, &y);
      const bool inside = x > -2.0 && x < 6.0 && y > -4.0 && y < 3.0;
      const bool pillar = std::hypot(x - 2.0, y - 0.5) < 0.3;
      const bool wall = !inside && x > -2.3 && x < 6.3 && y > -4.3 && y < 3.3;
      p.cells[static_cast<std::size_t>(p.geometry.linear({cx, cy}))] = (wall || pillar) ? 100
                                                                       : inside         ? 0
                                                                                        : -1;
    }
  }
  const std::string path = dir.file("room.yaml");
  EXPECT_TRUE(hal::saveRosMap(path, p).isOk());
  return path;
}

bool waitForFile(const std::string& path, int tenths) {
  for (int i = 0; i < tenths * 10; ++i) {
    if (std::filesystem::exists(path)) return true;
    usleep(10000);
  }
  return false;
}

// Every named snapshot in the folder verifies; returns how many there are.
int verifyAllSnapshots(const std::string& dir, std::string* why) {
  auto store = SnapshotStore::open(dir, 3);
  if (!store.isOk()) {
    *why = store.status().message();
    return -1;
  }
  int n = 0;
  for (const SnapshotFile& f : (*store)->list()) {
    auto bytes = hal::readFile(f.path, 1 << 26);
    SnapshotHeader h;
    if (!bytes.isOk() || !decodeSnapshotHeader(reinterpret_cast<const std::uint8_t*>(bytes->data()),
                                               bytes->size(), 1 << 24, &h)
                              .isOk()) {
      *why = f.path + " does not verify";
      return -1;
    }
    ++n;
  }
  return n;
}

TEST(DeltamapdBinaryTest, KillNineAtRandomMomentsNeverLeavesAnUnreadableSnapshot) {
  TempFolder dir("deltamapd_kill");
  const std::string laser = dir.file("laser"), base = dir.file("base");
  Process lms({kBin + "deltamap-lms200-emulator", "--link", laser}, dir.file("lms.out"),
              dir.file("lms.err"));
  Process p2os({kBin + "deltamap-p2os-emulator", "--link", base}, dir.file("p2os.out"),
               dir.file("p2os.err"));
  ASSERT_TRUE(waitForFile(laser, 50) && waitForFile(base, 50));
  const std::string map = writeRoomMap(dir);
  const std::string snapshots = dir.file("snapshots");
  writeText(dir.file("robot.yaml"), "robot_id: 4\nmap_file: " + map +
                                        "\nlcm_url: \"memq://\"\n"
                                        "hal: {laser: serial, laser_port: " +
                                        laser +
                                        ", laser_baud: 500000, base: serial, "
                                        "base_port: " +
                                        base +
                                        "}\n"
                                        "motion: {enabled: false}\n"
                                        "persistence: {snapshot_dir: " +
                                        snapshots +
                                        ", snapshot_period_s: 0.25, "
                                        "output_dir: " +
                                        dir.file("out") + "}\n");
  std::mt19937 rng(2024);
  int rounds_with_snapshots = 0;
  for (int round = 0; round < 10; ++round) {
    Process d({kBin + "deltamapd", dir.file("robot.yaml")}, dir.file("d.out"), dir.file("d.err"));
    // Start-up (LMS200 baud search, P2OS handshake) takes 0.5-6 s: kills land in it and later.
    usleep(static_cast<useconds_t>(300000 + rng() % 7700000));
    d.signal(SIGKILL);
    ASSERT_EQ(d.wait(), 128 + SIGKILL) << d.err();
    std::string why;
    const int n = verifyAllSnapshots(snapshots, &why);
    ASSERT_GE(n, 0) << "round " << round << ": " << why;
    rounds_with_snapshots += n > 0 ? 1 : 0;
  }
  EXPECT_GE(rounds_with_snapshots, 4) << "the daemon rarely got to write a snapshot";
  // The next start resumes from the newest snapshot and SIGTERM ends it cleanly.
  Process d({kBin + "deltamapd", dir.file("robot.yaml")}, dir.file("d.out"), dir.file("d.err"));
  bool running = false;
  for (int i = 0; i < 300 && !running; ++i) {
    usleep(100000);
    running = d.err().find("initialised at") != std::string::npos;
  }
  ASSERT_TRUE(running) << d.err();
  usleep(600000);
  d.signal(SIGTERM);
  EXPECT_EQ(d.wait(), 0) << d.err();
  const std::string log = d.err();
  EXPECT_NE(log.find("resuming from snapshot"), std::string::npos) << log;
  EXPECT_NE(log.find("final snapshot written"), std::string::npos) << log;
  EXPECT_TRUE(std::filesystem::exists(dir.file("out/r4_map.yaml")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("out/r4_timemap.png")));
  std::string why;
  EXPECT_GE(verifyAllSnapshots(snapshots, &why), 1) << why;
  lms.signal(SIGTERM);
  p2os.signal(SIGTERM);
  lms.wait();
  p2os.wait();
}

// Under systemd (Type=notify, WatchdogSec): READY=1 once running, WATCHDOG=1 while the loop
// cycles, STOPPING=1 at SIGTERM. The test plays systemd's notification socket.
TEST(DeltamapdBinaryTest, TellsSystemdItIsReadyPetsTheWatchdogAndSaysWhenStopping) {
  TempFolder dir("deltamapd_notify");
  const std::string laser = dir.file("laser"), base = dir.file("base");
  Process lms({kBin + "deltamap-lms200-emulator", "--link", laser}, dir.file("lms.out"),
              dir.file("lms.err"));
  Process p2os({kBin + "deltamap-p2os-emulator", "--link", base}, dir.file("p2os.out"),
               dir.file("p2os.err"));
  ASSERT_TRUE(waitForFile(laser, 50) && waitForFile(base, 50));
  const std::string socket_path = dir.file("notify");
  const int fd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof(addr.sun_path), "%s", socket_path.c_str());
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  timeval tv{0, 100000};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  writeText(dir.file("robot.yaml"), "robot_id: 5\nmap_file: " + writeRoomMap(dir) +
                                        "\nlcm_url: \"memq://\"\n"
                                        "hal: {laser: serial, laser_port: " +
                                        laser + ", laser_baud: 500000, base: serial, base_port: " +
                                        base + "}\nmotion: {enabled: false}\n");
  Process d({kBin + "deltamapd", dir.file("robot.yaml")}, dir.file("d.out"), dir.file("d.err"),
            {{"NOTIFY_SOCKET", socket_path}, {"WATCHDOG_USEC", "400000"}});
  int ready = 0, pets = 0, stopping = 0;
  bool signalled = false;
  for (int i = 0; i < 400 && stopping == 0; ++i) {  // up to ~40 s
    char buffer[256];
    const ssize_t n = ::recv(fd, buffer, sizeof(buffer) - 1, 0);
    if (n > 0) {
      buffer[n] = '\0';
      const std::string m(buffer);
      ready += m.find("READY=1") != std::string::npos;
      pets += m.find("WATCHDOG=1") != std::string::npos;
      stopping += m.find("STOPPING=1") != std::string::npos;
    }
    if (!signalled && pets >= 10) {
      d.signal(SIGTERM);
      signalled = true;
    }
  }
  EXPECT_EQ(d.wait(), 0) << d.err();
  ::close(fd);
  EXPECT_EQ(ready, 1) << d.err();
  EXPECT_GE(pets, 10);
  EXPECT_EQ(stopping, 1);
  lms.signal(SIGTERM);
  p2os.signal(SIGTERM);
  lms.wait();
  p2os.wait();
}

}  // namespace
}  // namespace deltamap::daemon
