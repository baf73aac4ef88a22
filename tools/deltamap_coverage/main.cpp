// deltamap-coverage: the paper's Fig. 3 from a map and time-map, the auction's evaluation
// against the Hungarian optimum, and the coverage-versus-wander comparison of simulator runs.

#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "hal/files/ros_map.h"
#include "simulator/world/layout.h"
#include "simulator/world/world.h"
#include "tools/deltamap_coverage/auction_eval.h"
#include "tools/deltamap_coverage/compare_runs.h"
#include "tools/deltamap_coverage/figure3.h"

namespace {

using deltamap::core::Status;

int fail(const std::string& message) {
  std::fprintf(stderr, "deltamap-coverage: %s\n", message.c_str());
  return 1;
}

// Progress line with an ETA on stderr, at most every 2 s.
class Progress {
 public:
  explicit Progress(int total) : total_(total), start_(std::chrono::steady_clock::now()) {}
  void update(int done) {
    const auto now = std::chrono::steady_clock::now();
    if (done < total_ && now - last_ < std::chrono::seconds(2)) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    const double eta = done > 0 ? s * (total_ - done) / done : 0.0;
    std::fprintf(stderr, "  %d/%d instances, %.0f s, ETA %.0f s\n", done, total_, s, eta);
  }

 private:
  int total_;
  std::chrono::steady_clock::time_point start_, last_{};
};

struct Figure3Args {
  std::string map, time_map, out;
  int robots = 3;
  double threshold = 0.3, quantile = 0.2, d_min = 5.0, scale = 1.0;
};

int runFigure3(const Figure3Args& a) {
  auto map = deltamap::hal::loadRosMap(a.map);
  if (!map) return fail(map.status().message());
  auto tm = deltamap::hal::loadRosMap(a.time_map);
  if (!tm) return fail(tm.status().message());
  deltamap::tools::Figure3Inputs in;
  in.map = *map;
  in.time_map = *tm;
  in.robots = a.robots;
  in.goals.reliability_threshold = a.threshold;
  in.goals.threshold_quantile = a.quantile;
  in.goals.min_goal_separation_m = a.d_min;
  in.scale = a.scale;
  auto fig = deltamap::tools::renderFigure3(in);
  if (!fig) return fail(fig.status().message());
  if (!cv::imwrite(a.out, fig->image)) return fail("cannot write " + a.out);
  std::printf("%s: %lld free cells below %.2f, skeleton %lld cells, %zu goals:\n", a.out.c_str(),
              static_cast<long long>(fig->low_cells), fig->threshold,
              static_cast<long long>(fig->skeleton_cells), fig->goals.size());
  for (std::size_t k = 0; k < fig->goals.size(); ++k) {
    const auto& g = fig->goals[k];
    std::printf("  goal %zu: (%.2f, %.2f) m, time-map %.3f, stale mass %.0f cells\n", k + 1, g.x_m,
                g.y_m, g.reliability, g.stale_mass);
  }
  return 0;
}

struct EvalArgs {
  std::string layout = "config/layouts/fig4.yaml";
  std::string csv;
  int instances = 1000, min_robots = 3, max_robots = 10, queue = 1;
  double loss = 0.0;
  bool kill = false;
  std::uint64_t seed = 1;
};

int runEval(const EvalArgs& a) {
  auto layout = deltamap::sim::loadLayoutFile(a.layout);
  if (!layout) return fail(layout.status().message());
  auto world = deltamap::sim::World::create(*layout, a.seed);
  if (!world) return fail(world.status().message());
  if (a.min_robots < 1 || a.max_robots < a.min_robots || a.max_robots > 32 || a.instances < 1) {
    return fail("need 1 <= min-robots <= max-robots <= 32 and instances >= 1");
  }
  deltamap::core::WavefrontPlanner planner(world->geometry(),
                                           deltamap::core::WavefrontPlannerOptions{});
  Status s = planner.setMap(world->truth());
  if (!s) return fail(s.message());
  std::FILE* csv = nullptr;
  if (!a.csv.empty()) {
    csv = std::fopen(a.csv.c_str(), "wb");
    if (csv == nullptr) return fail("cannot open " + a.csv);
    std::fprintf(csv,
                 "instance,robots,goals,hungarian_m,auction_m,ratio,assigned,latency_s,"
                 "messages,lost,max_duplicate_s\n");
  }
  std::printf(
      "auction vs Hungarian on %s: %d instances, %d..%d robots, as many goals, loss %.0f %%%s, "
      "queue %d\n",
      world->layout().name.c_str(), a.instances, a.min_robots, a.max_robots, 100.0 * a.loss,
      a.kill ? ", one robot killed at 1.15 s" : "", a.queue);
  std::vector<double> ratios, latencies;
  int unassigned = 0;
  Progress progress(a.instances);
  deltamap::tools::InstanceCosts costs;
  std::uint64_t state = a.seed;
  for (int k = 0; k < a.instances; ++k) {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    const int n =
        a.min_robots + static_cast<int>((state >> 33) % (a.max_robots - a.min_robots + 1));
    const auto inst = deltamap::tools::randomInstance(planner, n, n, a.seed * 1000003ULL + k);
    deltamap::tools::computeCosts(&planner, inst, &costs);
    std::vector<int> optimal;
    const double best = deltamap::tools::hungarianCost(costs, &optimal);
    deltamap::tools::AuctionRunOptions o;
    o.auction.first_epoch_delay_s = 1.0;
    o.auction.max_queue = a.queue;
    o.auction.duplicate_radius_m = 0.01;  // random goals may lie closer than 1 m
    o.bus.loss_probability = a.loss;
    o.bus.seed = a.seed * 7919ULL + static_cast<std::uint64_t>(k);
    o.max_s = 120.0;
    if (a.kill) {
      o.kill_robot = static_cast<int>((state >> 40) % static_cast<std::uint64_t>(n));
      o.kill_at_s = 1.15;
      o.auction.max_queue = std::max(a.queue, 2);  // the survivors must take its goal too
    }
    const auto r = deltamap::tools::runAuction(inst, costs, o);
    const double ratio = best > 0.0 ? r.total_cost_m / best : 1.0;
    if (r.all_assigned) {
      ratios.push_back(ratio);
      latencies.push_back(r.assigned_at_s - 1.0);
    } else {
      ++unassigned;
    }
    if (csv != nullptr) {
      std::fprintf(csv, "%d,%d,%d,%.4f,%.4f,%.5f,%d,%.3f,%llu,%llu,%.3f\n", k, n, n, best,
                   r.total_cost_m, ratio, r.all_assigned ? 1 : 0,
                   r.all_assigned ? r.assigned_at_s - 1.0 : -1.0,
                   static_cast<unsigned long long>(r.messages_sent),
                   static_cast<unsigned long long>(r.messages_lost), r.max_duplicate_s);
    }
    progress.update(k + 1);
  }
  if (csv != nullptr) std::fclose(csv);
  if (ratios.empty()) return fail("no instance was fully assigned");
  auto stats = [](std::vector<double> v, const char* name, const char* unit) {
    std::sort(v.begin(), v.end());
    double sum = 0.0;
    for (double x : v) sum += x;
    std::printf("  %-26s mean %.4f%s, median %.4f, 95th %.4f, worst %.4f (n = %zu)\n", name,
                sum / v.size(), unit, v[v.size() / 2],
                v[std::min(v.size() - 1, v.size() * 95 / 100)], v.back(), v.size());
  };
  stats(ratios, "auction / Hungarian cost", "");
  stats(latencies, "allocation latency [s]", " s");
  const auto within =
      std::count_if(ratios.begin(), ratios.end(), [](double r) { return r <= 1.10 + 1e-12; });
  std::printf("  instances within 1.10x: %lld of %zu; not fully assigned within 120 s: %d of %d\n",
              static_cast<long long>(within), ratios.size(), unassigned, a.instances);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "deltamap-coverage: coverage goals (paper Fig. 3), auction evaluation, coverage "
      "vs wander"};
  app.require_subcommand(1);
  app.failure_message([](const CLI::App*, const CLI::Error& e) {
    return "deltamap-coverage: " + std::string(e.what()) + " (see --help)\n";
  });

  Figure3Args f;
  CLI::App* fig = app.add_subcommand(
      "figure3", "Fig. 3 as a PNG: time-map, skeleton of its low-reliability area, goal points");
  fig->add_option("--map", f.map, "ROS map YAML (e.g. OUT/run-S/robot_r1_map.yaml)")->required();
  fig->add_option("--timemap", f.time_map, "time-map YAML as deltamap-sim writes it (value x 100)")
      ->required();
  fig->add_option("--out", f.out, "PNG to write")->required();
  fig->add_option("--robots", f.robots, "goal points (one per robot)")->capture_default_str();
  fig->add_option("--threshold", f.threshold, "time-map value below which a cell needs a visit")
      ->capture_default_str();
  fig->add_option("--quantile", f.quantile,
                  "raise the threshold to this quantile of the free cells' values when fewer lie "
                  "below it (0: the fixed threshold, the paper's rule)")
      ->capture_default_str();
  fig->add_option("--d-min", f.d_min, "minimum distance between goals [m]")->capture_default_str();
  fig->add_option("--scale", f.scale, "pixels per cell")->capture_default_str();
  fig->callback([&]() { std::exit(runFigure3(f)); });

  EvalArgs e;
  CLI::App* ev = app.add_subcommand(
      "eval-auction", "the auction's total path cost against the Hungarian optimum on a layout");
  ev->add_option("--layout", e.layout, "layout YAML (rasterised; wavefront path costs)")
      ->capture_default_str();
  ev->add_option("--instances", e.instances, "random instances")->capture_default_str();
  ev->add_option("--min-robots", e.min_robots, "fewest robots (as many goals)")
      ->capture_default_str();
  ev->add_option("--max-robots", e.max_robots, "most robots")->capture_default_str();
  ev->add_option("--queue", e.queue, "goals a robot may hold (1: the Hungarian's problem)")
      ->capture_default_str();
  ev->add_option("--loss", e.loss, "probability that a message copy is lost")
      ->capture_default_str();
  ev->add_flag("--kill", e.kill, "kill a random robot in the middle of the first epoch");
  ev->add_option("--seed", e.seed, "seed of the instances and the losses")->capture_default_str();
  ev->add_option("--csv", e.csv, "per-instance CSV");
  ev->callback([&]() { std::exit(runEval(e)); });

  deltamap::tools::addCompareCommand(app);
  CLI11_PARSE(app, argc, argv);
  return 0;
}
