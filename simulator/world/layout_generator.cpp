#include "simulator/world/layout_generator.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <vector>

#include "simulator/world/forklift.h"
#include "simulator/world/world.h"

namespace deltamap::sim {
namespace {

using core::invalidArgument;
using core::Status;

constexpr double kPi = 3.14159265358979323846;
constexpr double kWall = 0.25;      // outer wall thickness
constexpr double kPartition = 0.2;  // partition wall thickness
constexpr int kMaxAttempts = 40;    // redraws before giving up on a seed

// Standard pallets as (along the row, into the lane), metres: the 1 × 1 m; EUR
// 1200 × 800 (EN 13698-1) long side into the lane and sideways; ISO 1200 × 1000; the North
// American 48 × 40 in (GMA) pallet.
constexpr double kPallets[][2] = {{1.0, 1.0}, {0.8, 1.2}, {1.2, 0.8}, {1.0, 1.2}, {1.016, 1.219}};

// Uniform draws written out so a seed gives the same layout with every standard library.
class Draw {
 public:
  explicit Draw(std::uint64_t seed) : rng_(seed ^ 0x1a70e7a1ULL) {}
  double uniform() { return static_cast<double>(rng_() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  int integer(int a, int b) {
    return a + static_cast<int>(rng_() % static_cast<std::uint64_t>(b - a + 1));
  }
  bool chance(double p) { return uniform() < p; }

 private:
  std::mt19937_64 rng_;
};

double roundTo(double v, double step) { return std::round(v / step) * step; }

// Distance from a point to a rectangle (0 inside).
double pointRectDistance(double x, double y, const RectM& r) {
  const double dx = std::max({r.x_m - x, 0.0, x - (r.x_m + r.w_m)});
  const double dy = std::max({r.y_m - y, 0.0, y - (r.y_m + r.h_m)});
  return std::hypot(dx, dy);
}

bool rectsOverlap(const RectM& a, const RectM& b, double margin) {
  return a.x_m < b.x_m + b.w_m + margin && b.x_m < a.x_m + a.w_m + margin &&
         a.y_m < b.y_m + b.h_m + margin && b.y_m < a.y_m + a.h_m + margin;
}

// The layout drawn in a frame whose u axis runs along the rack rows and v across them; mapped
// to x, y at the end (rows along the building's longer side).
struct Canvas {
  double lu = 0.0, lv = 0.0;
  bool rows_along_x = true;
  std::vector<RectM> obstacles;  // everything solid, walls included (u, v)
  std::vector<StorageBlock> blocks;
  std::vector<RectM> pillars;
  std::vector<WallSegment> walls;
  RectM toXy(const RectM& r) const { return rows_along_x ? r : RectM{r.y_m, r.x_m, r.h_m, r.w_m}; }
  core::Pose2 toXy(double u, double v, double heading_uv) const {
    if (rows_along_x) return {u, v, heading_uv};
    return {v, u, core::normalizeAngle(0.5 * kPi - heading_uv)};
  }
  double clearance(double u, double v) const {
    double d = std::min({u, v, lu - u, lv - v}) - kWall;
    for (const RectM& r : obstacles) d = std::min(d, pointRectDistance(u, v, r));
    return d;
  }
};

// One rack row: its pallet (along the row, into the lane), the gap, how many deep.
struct RowSpec {
  double along = 1.0, into = 1.0, gap = 0.0;
  int depth = 1;
  double extent() const { return depth * into + (depth - 1) * gap; }
};

RowSpec drawRow(Draw* draw, const LayoutGeneratorOptions& o) {
  RowSpec r;
  const double* pallet = kPallets[draw->integer(0, 4)];
  r.along = pallet[0];
  r.into = pallet[1];
  r.gap = roundTo(draw->uniform(o.gap_min_m, o.gap_max_m), 0.01);
  r.depth = draw->integer(o.rack_depth_min, o.rack_depth_max);
  return r;
}

// Places a row across [v, v + extent] running from u0 to u1 (split by the cross aisle when
// there is one); returns its extent.
double placeRow(Canvas* c, const RowSpec& row, double u0, double u1, double v, double cross_at,
                double cross_w) {
  auto block = [&](double a, double b) {
    const int n = static_cast<int>(std::floor((b - a + row.gap + 1e-9) / (row.along + row.gap)));
    if (n < 2) return;
    StorageBlock blk;
    blk.area = {a, v, n * (row.along + row.gap) - row.gap, row.extent()};
    blk.slot_w_m = row.along;
    blk.slot_h_m = row.into;
    blk.gap_m = row.gap;
    blk.access = SlotAccess::kAll;
    c->blocks.push_back(blk);
    c->obstacles.push_back(blk.area);
  };
  if (cross_at > 0.0) {
    block(u0, cross_at - 0.5 * cross_w);
    block(cross_at + 0.5 * cross_w, u1);
  } else {
    block(u0, u1);
  }
  return row.extent();
}

core::Result<Layout> drawLayout(const LayoutGeneratorOptions& o, Draw* draw) {
  const double width = o.width_m > 0.0 ? o.width_m : roundTo(draw->uniform(30.0, 46.0), 0.5);
  const double height = o.height_m > 0.0 ? o.height_m : roundTo(draw->uniform(24.0, 36.0), 0.5);
  Canvas c;
  c.rows_along_x = width >= height;
  c.lu = std::max(width, height);
  c.lv = std::min(width, height);
  auto aisle = [&] { return roundTo(draw->uniform(o.aisle_min_m, o.aisle_max_m), 0.1); };

  // Staging area at one end of the rows, storage in the rest.
  const double frac = o.staging_fraction >= 0.0 ? o.staging_fraction : draw->uniform(0.2, 0.4);
  const double staging = std::max(6.0, roundTo(frac * c.lu, 0.5));
  const bool staging_high = draw->chance(0.5);
  const double boundary = staging_high ? c.lu - staging : staging;
  const double store0 = staging_high ? kWall : boundary + 0.5 * kPartition;
  const double store1 = staging_high ? boundary - 0.5 * kPartition : c.lu - kWall;
  const double stage0 = staging_high ? boundary + 0.5 * kPartition : kWall;
  const double stage1 = staging_high ? c.lu - kWall : boundary - 0.5 * kPartition;

  // A partition wall with two doorways (3-4 m) at about a quarter and three quarters across.
  if (draw->chance(o.partition_probability)) {
    std::vector<std::pair<double, double>> doors;
    for (double at : {0.25, 0.75}) {
      const double w = roundTo(draw->uniform(3.0, 4.0), 0.1);
      const double mid = roundTo(at * c.lv + draw->uniform(-1.5, 1.5), 0.1);
      doors.emplace_back(mid - 0.5 * w, mid + 0.5 * w);
    }
    double from = kWall;
    for (const auto& [a, b] : doors) {
      if (a - from > 0.3) {
        WallSegment w{boundary, from, boundary, a, kPartition};
        c.walls.push_back(w);
        c.obstacles.push_back({boundary - 0.5 * kPartition, from, kPartition, a - from});
      }
      from = b;
    }
    if (c.lv - kWall - from > 0.3) {
      c.walls.push_back({boundary, from, boundary, c.lv - kWall, kPartition});
      c.obstacles.push_back({boundary - 0.5 * kPartition, from, kPartition, c.lv - kWall - from});
    }
  }

  // Rack rows across the storage zone: end aisles at both ends, a cross aisle in long rows.
  const double row_u0 = store0 + aisle(), row_u1 = store1 - aisle();
  if (row_u1 - row_u0 < 6.0) return invalidArgument("layout generator: storage zone too short");
  double cross_at = -1.0, cross_w = 0.0;
  if (row_u1 - row_u0 > 22.0) {
    cross_w =
        roundTo(draw->uniform(std::max(3.0, o.aisle_min_m), std::max(4.0, o.aisle_min_m)), 0.1);
    cross_at = roundTo(row_u0 + (row_u1 - row_u0) * draw->uniform(0.4, 0.6), 0.1);
  }
  double v = kWall;
  if (draw->chance(0.5)) {  // a row against the wall: its back lanes are reached through it
    v += placeRow(&c, drawRow(draw, o), row_u0, row_u1, v, cross_at, cross_w);
  }
  for (;;) {
    const double a = aisle();
    const RowSpec first = drawRow(draw, o);
    const bool pair = draw->chance(o.back_to_back_probability);
    const RowSpec second = pair ? drawRow(draw, o) : RowSpec{};
    const double unit = first.extent() + (pair ? second.extent() : 0.0);
    if (v + a + unit + o.aisle_min_m > c.lv - kWall) {
      // Last: a row against the far wall when an aisle still fits before it.
      const double start = c.lv - kWall - first.extent();
      if (start - v >= o.aisle_min_m && start - v <= o.aisle_max_m && draw->chance(0.5)) {
        placeRow(&c, first, row_u0, row_u1, start, cross_at, cross_w);
      }
      break;
    }
    v += a;
    v += placeRow(&c, first, row_u0, row_u1, v, cross_at, cross_w);
    if (pair) v += placeRow(&c, second, row_u0, row_u1, v, cross_at, cross_w);
  }
  if (c.blocks.empty()) return invalidArgument("layout generator: no rack row fits");

  // Staging area: building columns on a grid, maybe a floor-stacked block.
  const double spacing =
      o.pillar_spacing_m >= 0.0 ? o.pillar_spacing_m : roundTo(draw->uniform(6.0, 10.0), 0.5);
  if (spacing > 0.0) {
    // A grid of columns kept 2.5 m from the staging area's walls, centred in it.
    const double side = roundTo(draw->uniform(0.4, 0.6), 0.05);
    auto lines = [&](double from, double to, std::vector<double>* at) {
      const double span = to - from - 5.0;
      if (span < 0.0) return;
      const int n = static_cast<int>(std::floor(span / spacing)) + 1;
      const double start = from + 2.5 + 0.5 * (span - (n - 1) * spacing);
      for (int k = 0; k < n; ++k) at->push_back(start + k * spacing);
    };
    std::vector<double> us, vs;
    lines(stage0, stage1, &us);
    lines(kWall, c.lv - kWall, &vs);
    for (double pu : us) {
      for (double pv : vs) {
        const RectM r{roundTo(pu - 0.5 * side, 0.05), roundTo(pv - 0.5 * side, 0.05), side, side};
        c.pillars.push_back(r);
        c.obstacles.push_back(r);
      }
    }
  }
  if (draw->chance(o.staging_block_probability)) {
    const int n = draw->integer(2, 5);
    const double along = 1.0, into = 1.2, gap = 0.05;
    const RectM probe{0, 0, n * (along + gap) - gap, 2 * into + gap};
    for (int attempt = 0; attempt < 30; ++attempt) {
      RectM r = probe;
      r.x_m =
          roundTo(draw->uniform(stage0 + 3.0, std::max(stage0 + 3.0, stage1 - 3.0 - r.w_m)), 0.05);
      r.y_m = roundTo(draw->uniform(kWall + 3.0, std::max(kWall + 3.0, c.lv - kWall - 3.0 - r.h_m)),
                      0.05);
      bool clear = r.x_m + r.w_m <= stage1 - 3.0 && r.y_m + r.h_m <= c.lv - kWall - 3.0;
      for (const RectM& ob : c.obstacles) clear = clear && !rectsOverlap(r, ob, 3.0);
      if (!clear) continue;
      StorageBlock blk;
      blk.area = r;
      blk.slot_w_m = along;
      blk.slot_h_m = into;
      blk.gap_m = gap;
      blk.access = SlotAccess::kAll;
      c.blocks.push_back(blk);
      c.obstacles.push_back(r);
      break;
    }
  }

  Layout layout;
  layout.name = o.name.empty() ? "gen-" + std::to_string(o.seed) : o.name;
  layout.width_m = width;
  layout.height_m = height;
  layout.resolution_m = o.resolution_m;
  layout.outer_wall_thickness_m = kWall;
  layout.initial_fill = roundTo(draw->uniform(o.fill_min, o.fill_max), 0.01);
  layout.generated = true;
  for (const WallSegment& w : c.walls) {
    const RectM a = c.toXy({w.x0_m, w.y0_m, 0.0, 0.0});
    const RectM b = c.toXy({w.x1_m, w.y1_m, 0.0, 0.0});
    layout.walls.push_back({a.x_m, a.y_m, b.x_m, b.y_m, w.thickness_m});
  }
  for (const RectM& p : c.pillars) layout.solid_rects.push_back(c.toXy(p));
  for (StorageBlock b : c.blocks) {
    b.area = c.toXy(b.area);
    if (!c.rows_along_x) std::swap(b.slot_w_m, b.slot_h_m);
    layout.blocks.push_back(b);
  }
  // Robots start in the staging area, 1.5 m clear of everything and 2 m from each other; the
  // dock is the spot 1.6 m clear nearest to the middle of the staging area's end wall.
  std::vector<std::pair<double, double>> starts;
  for (int attempt = 0; attempt < 400 && starts.size() < 3; ++attempt) {
    const double u = draw->uniform(stage0 + 1.5, stage1 - 1.5);
    const double vv = draw->uniform(kWall + 1.5, c.lv - kWall - 1.5);
    if (c.clearance(u, vv) < 1.5) continue;
    bool apart = true;
    for (const auto& [su, sv] : starts) apart = apart && std::hypot(su - u, sv - vv) >= 2.0;
    if (!apart) continue;
    starts.emplace_back(u, vv);
    layout.start_poses.push_back(
        c.toXy(roundTo(u, 0.05), roundTo(vv, 0.05), draw->uniform(-kPi, kPi)));
  }
  if (starts.size() < 3) return invalidArgument("layout generator: no room for the robots' starts");
  const double end_u = staging_high ? c.lu - kWall : kWall;
  double best = 1e300, dock_u = 0.0, dock_v = 0.0;
  for (double u = stage0 + 1.7; u <= stage1 - 1.7; u += 0.25) {
    for (double vv = kWall + 1.7; vv <= c.lv - kWall - 1.7; vv += 0.25) {
      if (c.clearance(u, vv) < 1.6) continue;
      bool away = true;
      for (const auto& [su, sv] : starts) away = away && std::hypot(su - u, sv - vv) >= 3.0;
      if (!away) continue;
      const double d = std::hypot(u - end_u, vv - 0.5 * c.lv);
      if (d < best) {
        best = d;
        dock_u = u;
        dock_v = vv;
      }
    }
  }
  if (best == 1e300) return invalidArgument("layout generator: no room for the fork-lift's dock");
  layout.has_forklift_dock = true;
  layout.forklift_dock = c.toXy(dock_u, dock_v, 0.5 * kPi);
  Status v_status = layout.validate();
  if (!v_status) return v_status;
  return layout;
}

}  // namespace

Status LayoutGeneratorOptions::validate() const {
  auto in = [](double x, double a, double b) { return std::isfinite(x) && x >= a && x <= b; };
  if (!(width_m == 0.0 || in(width_m, 20.0, 80.0)) ||
      !(height_m == 0.0 || in(height_m, 16.0, 80.0))) {
    return invalidArgument(
        "layout.generate.width_m/height_m: 0 (drawn) or in [20, 80] / [16, 80] m");
  }
  if (!in(resolution_m, 0.02, 0.1)) {
    return invalidArgument("layout.generate.resolution_m: must be in [0.02, 0.1] m");
  }
  if (rack_depth_min < 1 || rack_depth_max > 3 || rack_depth_min > rack_depth_max) {
    return invalidArgument("layout.generate.rack_depth_min/max: need 1 <= min <= max <= 3");
  }
  if (!in(gap_min_m, 0.0, 0.5) || !in(gap_max_m, gap_min_m, 0.5)) {
    return invalidArgument("layout.generate.gap_min_m/max_m: need 0 <= min <= max <= 0.5 m");
  }
  if (!in(aisle_min_m, 2.5, 8.0) || !in(aisle_max_m, aisle_min_m, 8.0)) {
    return invalidArgument(
        "layout.generate.aisle_min_m/max_m: need 2.5 <= min <= max <= 8 m (the fork-lift turns "
        "in 2.5 m)");
  }
  if (!(staging_fraction == -1.0 || in(staging_fraction, 0.1, 0.6))) {
    return invalidArgument("layout.generate.staging_fraction: -1 (drawn) or in [0.1, 0.6]");
  }
  if (!(pillar_spacing_m == -1.0 || pillar_spacing_m == 0.0 || in(pillar_spacing_m, 4.0, 30.0))) {
    return invalidArgument("layout.generate.pillar_spacing_m: -1 (drawn), 0 (none) or [4, 30] m");
  }
  if (!in(partition_probability, 0.0, 1.0) || !in(back_to_back_probability, 0.0, 1.0) ||
      !in(staging_block_probability, 0.0, 1.0)) {
    return invalidArgument("layout.generate: probabilities must be in [0, 1]");
  }
  if (!in(fill_min, 0.0, 1.0) || !in(fill_max, fill_min, 1.0)) {
    return invalidArgument("layout.generate.fill_min/fill_max: need 0 <= min <= max <= 1");
  }
  return Status::ok();
}

Status validateGeneratedLayout(const Layout& layout, double robot_radius_m,
                               const ForkliftGeometry& forklift) {
  auto world = World::create(layout, 1);
  if (!world) return world.status();
  const core::GridGeometry& g = world->geometry();
  if (layout.start_poses.empty()) return invalidArgument("layout: no robot start poses");
  // Free space a robot's centre may take (initial world), and its components.
  cv::Mat mask(g.height() + 2, g.width() + 2, CV_8UC1, cv::Scalar(0));
  for (int cy = 0; cy < g.height(); ++cy) {
    for (int cx = 0; cx < g.width(); ++cx) {
      if (!world->occupied({cx, cy})) mask.at<std::uint8_t>(cy + 1, cx + 1) = 255;
    }
  }
  // Closed: free space never touches the grid's edge.
  for (int cx = 0; cx < g.width(); ++cx) {
    if (!world->occupied({cx, 0}) || !world->occupied({cx, g.height() - 1})) {
      return invalidArgument("layout: the building is open at its edge (y)");
    }
  }
  for (int cy = 0; cy < g.height(); ++cy) {
    if (!world->occupied({0, cy}) || !world->occupied({g.width() - 1, cy})) {
      return invalidArgument("layout: the building is open at its edge (x)");
    }
  }
  cv::Mat dist;
  cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  cv::Mat room = dist > (robot_radius_m / g.resolution() + 0.5);
  cv::Mat labels;
  cv::connectedComponents(room, labels, 8, CV_32S);
  int component = -1;
  std::vector<RobotDisk> robots;
  for (std::size_t i = 0; i < layout.start_poses.size(); ++i) {
    const core::Pose2& p = layout.start_poses[i];
    if (world->diskCollides(p.x_m, p.y_m, robot_radius_m + 0.05)) {
      return invalidArgument("layout: robot start " + std::to_string(i) + " is not free");
    }
    const core::CellIndex c = g.worldToCell(p.x_m, p.y_m);
    const int label = labels.at<std::int32_t>(c.cy + 1, c.cx + 1);
    if (label == 0 || (component >= 0 && label != component)) {
      return invalidArgument("layout: the robots' starts are not in one free space");
    }
    component = label;
    robots.push_back({p.x_m, p.y_m});
  }
  // Every slot the fork-lift may change is reachable from its dock.
  ForkliftOptions options;
  options.mode = ForkliftMode::kBody;
  options.geometry = forklift;
  options.robot_radius_m = robot_radius_m;
  Forklift f(options, 1);
  Status prepared = f.prepare(*world, robots);
  if (!prepared) return prepared;
  const int home = f.planner()->component(f.dock().x_m, f.dock().y_m);
  for (int s = 0; s < world->slotCount(); ++s) {
    if (!world->slot(s).forklift_access) continue;
    const SlotLane& lane = f.planner()->lane(s);
    if (!lane.reachable || f.planner()->component(lane.approach.x_m, lane.approach.y_m) != home) {
      const RectM& a = world->slot(s).area;
      return invalidArgument("layout: the fork-lift cannot reach slot " + std::to_string(s) +
                             " at (" + std::to_string(a.x_m) + ", " + std::to_string(a.y_m) + ")");
    }
  }
  return Status::ok();
}

core::Result<Layout> generateLayout(const LayoutGeneratorOptions& options) {
  Status valid = options.validate();
  if (!valid) return valid;
  Draw draw(options.seed);
  Status last = invalidArgument("layout generator: no attempt made");
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt) {
    auto layout = drawLayout(options, &draw);
    if (!layout) {
      last = layout.status();
      continue;
    }
    Status ok = validateGeneratedLayout(*layout);
    if (ok) return layout;
    last = ok;
  }
  return invalidArgument("layout generator: seed " + std::to_string(options.seed) +
                         " gave no "
                         "valid layout in " +
                         std::to_string(kMaxAttempts) + " draws (last: " + last.message() + ")");
}

core::Result<LayoutGeneratorOptions> parseGeneratorOptions(const YAML::Node& node) {
  if (!node.IsMap()) return invalidArgument("layout.generate: expected a mapping");
  static const char* const kKeys[] = {"seed",
                                      "name",
                                      "width_m",
                                      "height_m",
                                      "resolution_m",
                                      "rack_depth_min",
                                      "rack_depth_max",
                                      "gap_min_m",
                                      "gap_max_m",
                                      "aisle_min_m",
                                      "aisle_max_m",
                                      "staging_fraction",
                                      "pillar_spacing_m",
                                      "partition_probability",
                                      "back_to_back_probability",
                                      "staging_block_probability",
                                      "fill_min",
                                      "fill_max"};
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    bool known = false;
    for (const char* k : kKeys) known = known || key == k;
    if (!known) return invalidArgument("layout.generate: unknown key '" + key + "'");
  }
  LayoutGeneratorOptions o;
  auto read = [&](const char* key, auto* out) {
    if (node[key]) *out = node[key].as<std::remove_pointer_t<decltype(out)>>();
  };
  read("seed", &o.seed);
  read("name", &o.name);
  read("width_m", &o.width_m);
  read("height_m", &o.height_m);
  read("resolution_m", &o.resolution_m);
  read("rack_depth_min", &o.rack_depth_min);
  read("rack_depth_max", &o.rack_depth_max);
  read("gap_min_m", &o.gap_min_m);
  read("gap_max_m", &o.gap_max_m);
  read("aisle_min_m", &o.aisle_min_m);
  read("aisle_max_m", &o.aisle_max_m);
  read("staging_fraction", &o.staging_fraction);
  read("pillar_spacing_m", &o.pillar_spacing_m);
  read("partition_probability", &o.partition_probability);
  read("back_to_back_probability", &o.back_to_back_probability);
  read("staging_block_probability", &o.staging_block_probability);
  read("fill_min", &o.fill_min);
  read("fill_max", &o.fill_max);
  Status v = o.validate();
  if (!v) return v;
  return o;
}

}  // namespace deltamap::sim
