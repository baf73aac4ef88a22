#include "tools/deltamap_map/align_command.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/merge/delta_merge.h"
#include "core/merge/map_aligner.h"
#include "hal/files/ros_map.h"

namespace deltamap::tools {
namespace {

constexpr double kPi = 3.14159265358979323846;

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "deltamap-map: " << message << "\n";
  throw CLI::RuntimeError(1);
}

void failIf(const core::Status& status) {
  if (!status.isOk()) fail(status.message());
}

struct AlignArgs {
  std::string a, b, out;
  bool json = false;
  core::MapAlignerOptions options;
  std::vector<double> prior;  // x_m y_m theta_rad
  double search_radius_m = 1.0;
  double search_angle_deg = 10.0;
};

// The tri-state view of a loaded map, through the log-odds thresholds the mapper uses.
core::TriStateGrid loadTriState(const std::string& path) {
  core::Result<core::ProbabilityGrid> map = hal::loadRosMap(path);
  failIf(map.status());
  core::OccupancyGrid grid(map->geometry, core::OccupancyGridOptions{});
  failIf(grid.fromProbability(*map));
  core::TriStateGrid tri;
  grid.toTriState(&tri);
  return tri;
}

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) out += c;
  }
  return out + "\"";
}

std::string fixed(double v, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", digits, v);
  return buffer;
}

// A merged map covering A and B's footprint in A's frame: A's cells, then B's known cells
// (aligned) replacing them — the Δ-map rule of the paper.
core::TriStateGrid mergeMaps(const core::TriStateGrid& a, const core::TriStateGrid& b,
                             const core::Pose2& T_a_b) {
  const core::GridGeometry& ga = a.geometry;
  const double res = ga.resolution();
  // B's corners in A's grid (cells).
  const core::Pose2 g = ga.origin().inverse().compose(T_a_b).compose(b.geometry.origin());
  double min_x = 0.0, min_y = 0.0, max_x = ga.width(), max_y = ga.height();
  const double w = b.geometry.widthMeters(), h = b.geometry.heightMeters();
  for (const auto& c : {std::make_pair(0.0, 0.0), std::make_pair(w, 0.0), std::make_pair(0.0, h),
                        std::make_pair(w, h)}) {
    double x, y;
    g.transformPoint(c.first, c.second, &x, &y);
    min_x = std::min(min_x, x / res);
    min_y = std::min(min_y, y / res);
    max_x = std::max(max_x, x / res);
    max_y = std::max(max_y, y / res);
  }
  const int x0 = static_cast<int>(std::floor(min_x)), y0 = static_cast<int>(std::floor(min_y));
  const int x1 = static_cast<int>(std::ceil(max_x)), y1 = static_cast<int>(std::ceil(max_y));
  core::Pose2 origin = ga.origin().compose(core::Pose2{x0 * res, y0 * res, 0.0});
  origin.theta_rad = ga.origin().theta_rad;
  core::Result<core::GridGeometry> geometry =
      core::GridGeometry::create(origin, res, x1 - x0, y1 - y0);
  failIf(geometry.status());
  core::TriStateGrid merged;
  merged.geometry = *geometry;
  merged.cells.assign(static_cast<std::size_t>(geometry->cellCount()),
                      static_cast<std::uint8_t>(core::CellState::kUnknown));
  for (int y = 0; y < ga.height(); ++y) {
    std::copy_n(
        a.cells.begin() + static_cast<std::int64_t>(y) * ga.width(), ga.width(),
        merged.cells.begin() + static_cast<std::int64_t>(y - y0) * geometry->width() + (0 - x0));
  }
  failIf(core::mergeDeltaMap(b, T_a_b, &merged).status());
  return merged;
}

void runAlign(const AlignArgs& args) {
  failIf(args.options.validate());
  const core::TriStateGrid a = loadTriState(args.a);
  const core::TriStateGrid b = loadTriState(args.b);
  core::MapAligner aligner(args.options);
  core::Result<core::AlignmentResult> result = [&] {
    if (args.prior.empty()) return aligner.align(a, b);
    core::AlignmentPrior prior;
    prior.T_first_second = {args.prior[0], args.prior[1], args.prior[2]};
    prior.search_radius_m = args.search_radius_m;
    prior.search_angle_rad = args.search_angle_deg * kPi / 180.0;
    return aligner.alignLocal(a, b, prior);
  }();
  if (!result.isOk()) fail(args.b + " against " + args.a + ": " + result.status().message());
  const core::AlignmentResult& r = *result;

  auto hypothesisJson = [](const core::Hypothesis& h) {
    return "{\"x_m\": " + fixed(h.x_m, 6) + ", \"y_m\": " + fixed(h.y_m, 6) +
           ", \"theta_rad\": " + fixed(h.theta_rad, 6) +
           ", \"acceptance\": " + fixed(h.acceptance, 6) +
           ", \"overlap_cells\": " + std::to_string(h.overlap_cells) +
           ", \"occupied_agreement\": " + fixed(h.occupied_agreement, 4) +
           ", \"wall_cells\": " + std::to_string(h.wall_cells) +
           ", \"score\": " + fixed(h.score, 1) + ", \"significance\": " + fixed(h.significance, 3) +
           ", \"mirrored\": " + (h.mirrored ? "true" : "false") + "}";
  };
  if (args.json) {
    std::cout << "{\"x_m\": " << fixed(r.x_m, 6) << ", \"y_m\": " << fixed(r.y_m, 6)
              << ", \"theta_rad\": " << fixed(r.theta_rad, 6)
              << ", \"theta_deg\": " << fixed(r.theta_rad * 180.0 / kPi, 4)
              << ", \"acceptance\": " << fixed(r.acceptance, 6)
              << ", \"accepted\": " << (r.accepted ? "true" : "false")
              << ", \"overlap_cells\": " << r.overlap_cells
              << ", \"occupied_agreement\": " << fixed(r.occupied_agreement, 4)
              << ", \"wall_cells\": "
              << (r.hypotheses.empty() ? 0 : r.hypotheses.front().wall_cells)
              << ", \"significance\": " << fixed(r.significance, 3)
              << ", \"significance_required\": " << fixed(r.required_significance, 3)
              << ", \"regions\": " << r.regions
              << ", \"contradicted_regions\": " << r.contradicted_regions
              << ", \"allowed_contradictions\": " << fixed(r.allowed_contradictions, 2)
              << ", \"separation_tested\": " << (r.separation_tested ? "true" : "false")
              << ", \"separation\": " << fixed(r.separation, 3)
              << ", \"separation_required\": " << fixed(r.required_separation, 3)
              << ", \"rivals_tested\": " << r.rivals_tested << ", \"runner_up\": "
              << (r.has_runner_up ? hypothesisJson(r.runner_up) : std::string("null"))
              << ", \"reason\": " << jsonString(r.reason) << ", \"hypotheses\": [";
    for (std::size_t i = 0; i < r.hypotheses.size(); ++i) {
      std::cout << (i ? ", " : "") << hypothesisJson(r.hypotheses[i]);
    }
    std::cout << "]}\n";
  } else {
    std::cout << "transform (B in A): x " << fixed(r.x_m, 4) << " m, y " << fixed(r.y_m, 4)
              << " m, theta " << fixed(r.theta_rad, 5) << " rad ("
              << fixed(r.theta_rad * 180.0 / kPi, 3) << " deg)\n"
              << "acceptance index:   " << fixed(r.acceptance, 4) << " over " << r.overlap_cells
              << " cells\n"
              << "occupied agreement: " << fixed(r.occupied_agreement, 3) << "\n"
              << "significance:       " << fixed(r.significance, 2) << " (needed "
              << fixed(r.required_significance, 2) << ")\n"
              << "consistency:        " << r.contradicted_regions << " of " << r.regions
              << " regions contradict (at most " << fixed(r.allowed_contradictions, 1)
              << " allowed)\n";
    if (r.separation_tested) {
      std::cout << "separation:         " << fixed(r.separation, 2) << " (needed "
                << fixed(r.required_separation, 2) << ", " << r.rivals_tested
                << " rivals tested; runner-up x " << fixed(r.runner_up.x_m, 4) << " m, y "
                << fixed(r.runner_up.y_m, 4) << " m, theta " << fixed(r.runner_up.theta_rad, 5)
                << " rad)\n";
    } else {
      std::cout << "separation:         not tested\n";
    }
    std::cout << "decision:           " << r.reason << "\n"
              << "hypotheses:         " << r.hypotheses.size() << " distinct\n";
  }
  if (!r.accepted) {
    if (!args.out.empty()) {
      std::cerr << "deltamap-map: alignment refused, " << args.out << " not written\n";
    }
    throw CLI::RuntimeError(2);
  }
  if (!args.out.empty()) {
    const core::TriStateGrid merged = mergeMaps(a, b, r.transform());
    const core::ProbabilityGrid out = core::toProbabilityGrid(merged);
    failIf(hal::saveRosMap(args.out, out, hal::RosMapMode::kTrinary));
    if (!args.json) std::cout << "merged map:         " << args.out << "\n";
  }
}

}  // namespace

void addAlignCommand(CLI::App& app) {
  auto args = std::make_shared<AlignArgs>();
  CLI::App* align = app.add_subcommand(
      "align",
      "Find the transform of map B in map A (Hough spectrum + correlation, acceptance gate); "
      "exit 0 accepted, 2 refused, 1 error");
  align->add_option("a", args->a, "first (reference) map YAML file")->required();
  align->add_option("b", args->b, "second map YAML file (same resolution)")->required();
  align->add_flag("--json", args->json,
                  "print one JSON object (x_m, y_m, theta_rad, acceptance, accepted, ...)");
  align->add_option("--out", args->out,
                    "write A merged with the aligned B (B's known cells win) as a trinary map");
  align
      ->add_option("--min-acceptance", args->options.min_acceptance,
                   "refuse below this acceptance index")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  align
      ->add_option("--min-overlap", args->options.min_overlap_cells,
                   "refuse with fewer cells known in both maps")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  align
      ->add_option("--min-occupied-agreement", args->options.min_occupied_agreement,
                   "refuse below this wall agreement above chance")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  align
      ->add_option("--angle-resolution", args->options.angle_resolution_deg,
                   "Hough spectrum bin width (degrees)")
      ->capture_default_str()
      ->check(CLI::Range(0.05, 10.0));
  align
      ->add_option("--hypotheses", args->options.max_rotation_hypotheses,
                   "rotation hypotheses from the spectrum (each tried at θ and θ+π)")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  align
      ->add_option("--prior", args->prior,
                   "local alignment around a prior pose of B in A: X_M Y_M THETA_RAD")
      ->expected(3);
  align->add_option("--search-radius", args->search_radius_m, "with --prior: metres")
      ->capture_default_str();
  align->add_option("--search-angle", args->search_angle_deg, "with --prior: degrees")
      ->capture_default_str();
  align->callback([args] { runAlign(*args); });
}

}  // namespace deltamap::tools
