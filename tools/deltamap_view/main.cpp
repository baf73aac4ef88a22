// deltamap-view: a live picture of the team drawn from the LCM channels (each robot's map and
// time-map as it sends them, its pose and trace, the tiles arriving, the world server's ground
// truth), in a window or as PNG frames, and with --metrics the figures against the truth:
// localisation error per robot (paper eq. 4) and team mean (eq. 5), acceptance index per robot
// over time, and the bytes exchanged per channel and robot. SIGINT / SIGTERM stop it cleanly.

#include <signal.h>
#include <CLI/CLI.hpp>
#include <lcm/lcm-cpp.hpp>
#ifdef DELTAMAP_VIEW_HAVE_HIGHGUI
#include <opencv2/highgui.hpp>
#endif

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "tools/deltamap_view/plots.h"
#include "tools/deltamap_view/team_monitor.h"

namespace {

std::atomic<bool> g_stop{false};
void onSignal(int) { g_stop.store(true); }

std::int64_t wallUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

struct Context {
  deltamap::tools::TeamMonitor* monitor;
};

void onAnyMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
  auto* context = static_cast<Context*>(user);
  context->monitor->onMessage(channel, static_cast<const std::uint8_t*>(rbuf->data),
                              rbuf->data_size, wallUs());
}

}  // namespace

int main(int argc, char** argv) {
  using namespace deltamap;
  CLI::App app{
      "deltamap-view: a live picture of the team from the LCM channels (each robot's map and\n"
      "time-map as it sends them, pose, trace, arriving tiles; the world server's ground truth),\n"
      "as a window or PNG frames, and with --metrics the localisation error (eq. 4, 5),\n"
      "acceptance index and bytes exchanged against the truth. It mirrors the maps from the\n"
      "robots' own tile batches and asks them (as the operator, id -2) for tiles it lacks."};
  const char* env_url = std::getenv("LCM_DEFAULT_URL");
  std::string lcm_url = env_url != nullptr ? env_url : "udpm://239.255.76.67:7667?ttl=0";
  bool headless = false;
  std::string frames_dir, metrics_dir;
  double every_s = 1.0;
  double duration_s = 0.0;
  int panel_px = 360;
  bool passive = false;
  bool quiet = false;
  tools::TeamMonitorOptions options;
  app.add_option("--lcm-url", lcm_url, "LCM provider URL (default: LCM_DEFAULT_URL or ttl=0)")
      ->capture_default_str();
  app.add_flag("--headless", headless, "no window (PNG frames with --frames)");
  app.add_option("--frames", frames_dir, "write a PNG frame here every --every seconds");
  app.add_option("--every", every_s,
                 "team seconds between frames (simulated time when the "
                 "world server's clock is heard)")
      ->capture_default_str()
      ->check(CLI::Range(0.01, 3600.0));
  app.add_option("--metrics", metrics_dir,
                 "at exit write localization_error*.csv/.png, acceptance_index.csv/.png, "
                 "acceptance_initial_truth.csv, bytes.csv and dispatch.csv here");
  app.add_option("--duration", duration_s, "stop after this many team seconds (0: at a signal)")
      ->capture_default_str();
  app.add_option("--panel", panel_px, "width of each panel in pixels")
      ->capture_default_str()
      ->check(CLI::Range(64, 4096));
  app.add_option("--sim-prefix", options.sim_prefix, "the world server's channel prefix")
      ->capture_default_str();
  app.add_option("--acceptance-period", options.acceptance_period_s,
                 "team seconds between acceptance-index samples")
      ->capture_default_str();
  app.add_option("--error-period", options.error_period_s,
                 "bins of the team-mean localisation error (eq. 5)")
      ->capture_default_str();
  app.add_option("--forgetting-time", options.forgetting_time_s,
                 "the robots' time-map forgetting time C_t, s (decays the drawn time-maps)")
      ->capture_default_str();
  app.add_flag("--passive", passive, "never ask the robots for tiles (listen only)");
  app.add_flag("--quiet", quiet, "no progress line");
  CLI11_PARSE(app, argc, argv);
  options.mirror.request_missing = !passive;

  auto created = tools::TeamMonitor::create(options);
  if (!created) {
    std::fprintf(stderr, "deltamap-view: %s\n", created.status().message().c_str());
    return 2;
  }
  tools::TeamMonitor& monitor = **created;
  bool window = !headless;
#ifdef DELTAMAP_VIEW_HAVE_HIGHGUI
  if (window && std::getenv("DISPLAY") == nullptr && std::getenv("WAYLAND_DISPLAY") == nullptr) {
    std::fprintf(stderr, "deltamap-view: no display; running headless\n");
    window = false;
  }
#else
  if (window) std::fprintf(stderr, "deltamap-view: built without highgui; running headless\n");
  window = false;
#endif
  if (!frames_dir.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(frames_dir, ec);
    if (ec) {
      std::fprintf(stderr, "deltamap-view: cannot create %s: %s\n", frames_dir.c_str(),
                   ec.message().c_str());
      return 1;
    }
  }
  ::lcm::LCM lcm(lcm_url);
  if (!lcm.good()) {
    std::fprintf(stderr, "deltamap-view: cannot open LCM at %s\n", lcm_url.c_str());
    return 1;
  }
  Context context{&monitor};
  lcm_subscribe(lcm.getUnderlyingLCM(), ".*", &onAnyMessage, &context);

  struct sigaction action {};
  action.sa_handler = onSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);

  const bool tty = isatty(fileno(stderr)) != 0;
  double next_frame_s = 0.0;
  int frame = 0;
  std::int64_t last_progress_us = wallUs();
  std::printf("# deltamap-view on %s%s%s\n", lcm_url.c_str(),
              frames_dir.empty() ? "" : ", frames in ", frames_dir.c_str());
  std::fflush(stdout);
  while (!g_stop.load()) {
    lcm.handleTimeout(20);
    const std::int64_t now_us = wallUs();
    monitor.poll(now_us);
    daemon::OutgoingMessage out;
    while (monitor.pop(&out)) {
      lcm.publish(out.channel_name, out.data, static_cast<unsigned>(out.size));
    }
    const double t_s = monitor.teamTimeS();
    if (t_s >= next_frame_s && (window || !frames_dir.empty())) {
      const cv::Mat image = monitor.render(panel_px);
      if (!frames_dir.empty()) {
        char name[64];
        std::snprintf(name, sizeof(name), "/frame_%06d.png", frame);
        if (core::Status s = tools::writePng(frames_dir + name, image); !s) {
          std::fprintf(stderr, "deltamap-view: %s\n", s.message().c_str());
          return 1;
        }
      }
#ifdef DELTAMAP_VIEW_HAVE_HIGHGUI
      if (window) {
        cv::imshow("deltamap-view", image);
        if (cv::waitKey(1) == 'q') g_stop.store(true);
      }
#endif
      ++frame;
      while (next_frame_s <= t_s) next_frame_s += every_s;
    }
    if (!quiet && now_us - last_progress_us >= (tty ? 1000000 : 10000000)) {
      last_progress_us = now_us;
      std::fprintf(stderr, "%sview t %.1f s  robots %zu  truth tiles %d/%d  frames %d%s",
                   tty ? "\r" : "", t_s, monitor.robots().size(), monitor.truth().tilesReceived(),
                   monitor.truth().tileCount(), frame, tty ? "" : "\n");
      std::fflush(stderr);
    }
    if (duration_s > 0.0 && t_s >= duration_s) break;
  }
  if (!quiet && tty) std::fprintf(stderr, "\n");
  monitor.sampleAcceptance();
  if (!frames_dir.empty()) {
    (void)tools::writePng(frames_dir + "/final.png", monitor.render(panel_px));
  }
  if (!metrics_dir.empty()) {
    if (core::Status s = monitor.writeMetrics(metrics_dir); !s) {
      std::fprintf(stderr, "deltamap-view: %s\n", s.message().c_str());
      return 1;
    }
  }
  for (const std::string& line : monitor.summary()) std::printf("%s\n", line.c_str());
  return 0;
}
