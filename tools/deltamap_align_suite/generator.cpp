#include "tools/deltamap_align_suite/generator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <utility>

#include "core/grid/ray_tracer.h"
#include "hal/files/file_io.h"
#include "hal/files/pgm_codec.h"
#include "hal/files/ros_map.h"
#include "tools/deltamap_align_suite/carmen_map.h"

namespace deltamap::tools::align_suite {
namespace {

using core::CellIndex;
using core::CellWindow;
using core::GridGeometry;
using core::Pose2;
using core::TriStateGrid;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr std::uint8_t kFree = static_cast<std::uint8_t>(core::CellState::kFree);
constexpr std::uint8_t kOcc = static_cast<std::uint8_t>(core::CellState::kOccupied);
constexpr std::uint8_t kUnk = static_cast<std::uint8_t>(core::CellState::kUnknown);

using Rng = std::mt19937_64;

double uniform(Rng* rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(*rng);
}
int uniformInt(Rng* rng, int lo, int hi) {
  return std::uniform_int_distribution<int>(lo, hi)(*rng);
}

TriStateGrid makeGrid(const GridGeometry& g, std::uint8_t fill) {
  TriStateGrid out;
  out.geometry = g;
  out.cells.assign(static_cast<std::size_t>(g.cellCount()), fill);
  return out;
}

std::uint8_t at(const TriStateGrid& g, int x, int y) {
  if (x < 0 || y < 0 || x >= g.geometry.width() || y >= g.geometry.height()) return kUnk;
  return g.cells[static_cast<std::size_t>(y) * g.geometry.width() + x];
}

void set(TriStateGrid* g, int x, int y, std::uint8_t v) {
  if (x < 0 || y < 0 || x >= g->geometry.width() || y >= g->geometry.height()) return;
  g->cells[static_cast<std::size_t>(y) * g->geometry.width() + x] = v;
}

CellWindow knownWindow(const TriStateGrid& g) {
  const int w = g.geometry.width(), h = g.geometry.height();
  CellWindow win{w, h, 0, 0};
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (g.cells[static_cast<std::size_t>(y) * w + x] == kUnk) continue;
      win.x0 = std::min(win.x0, x);
      win.x1 = std::max(win.x1, x + 1);
      win.y0 = std::min(win.y0, y);
      win.y1 = std::max(win.y1, y + 1);
    }
  }
  if (win.empty()) return {0, 0, 0, 0};
  return win;
}

// The grid's cells inside `window` grown by margin cells (clipped to nothing outside: unknown).
TriStateGrid crop(const TriStateGrid& g, const CellWindow& window, int margin) {
  const int x0 = window.x0 - margin, y0 = window.y0 - margin;
  const int w = window.width() + 2 * margin, h = window.height() + 2 * margin;
  double ox, oy;
  g.geometry.gridToWorld(x0, y0, &ox, &oy);
  TriStateGrid out = makeGrid(
      GridGeometry::create({ox, oy, g.geometry.origin().theta_rad}, g.geometry.resolution(), w, h)
          .value(),
      kUnk);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) set(&out, x, y, at(g, x + x0, y + y0));
  }
  return out;
}

// Cells of `geometry` whose centres, mapped by T_src_out into src's world frame, fall in src
// cells (nearest neighbour); outside src unknown.
TriStateGrid resample(const TriStateGrid& src, const GridGeometry& geometry,
                      const Pose2& T_src_out) {
  TriStateGrid out = makeGrid(geometry, kUnk);
  for (int y = 0; y < geometry.height(); ++y) {
    for (int x = 0; x < geometry.width(); ++x) {
      double wx, wy, sx, sy;
      geometry.cellCenter({x, y}, &wx, &wy);
      T_src_out.transformPoint(wx, wy, &sx, &sy);
      const CellIndex c = src.geometry.worldToCell(sx, sy);
      out.cells[static_cast<std::size_t>(y) * geometry.width() + x] = at(src, c.cx, c.cy);
    }
  }
  return out;
}

// Euclidean distance (cells) from every cell to the nearest occupied cell.
cv::Mat distanceToOccupied(const TriStateGrid& g) {
  cv::Mat not_occupied(g.geometry.height(), g.geometry.width(), CV_8U);
  for (int y = 0; y < g.geometry.height(); ++y) {
    std::uint8_t* row = not_occupied.ptr<std::uint8_t>(y);
    for (int x = 0; x < g.geometry.width(); ++x) row[x] = at(g, x, y) == kOcc ? 0 : 255;
  }
  cv::Mat distance;
  cv::distanceTransform(not_occupied, distance, cv::DIST_L2, cv::DIST_MASK_5);
  return distance;
}

// Free cells at least clearance_cells from every occupied cell.
std::vector<CellIndex> clearFreeCells(const TriStateGrid& g, double clearance_cells) {
  const cv::Mat d = distanceToOccupied(g);
  std::vector<CellIndex> cells;
  for (int y = 0; y < g.geometry.height(); ++y) {
    for (int x = 0; x < g.geometry.width(); ++x) {
      if (at(g, x, y) == kFree && d.at<float>(y, x) >= clearance_cells) cells.push_back({x, y});
    }
  }
  return cells;
}

// Keeps the known cells on one side of a random line so that `fraction` of them remain.
void partialView(TriStateGrid* g, double fraction, Rng* rng) {
  if (fraction >= 1.0) return;
  const double a = uniform(rng, -kPi, kPi);
  const double c = std::cos(a), s = std::sin(a);
  std::vector<double> projections;
  const int w = g->geometry.width(), h = g->geometry.height();
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (at(*g, x, y) != kUnk) projections.push_back(c * x + s * y);
    }
  }
  if (projections.empty()) return;
  const std::size_t k =
      std::min(projections.size() - 1, static_cast<std::size_t>(fraction * projections.size()));
  std::nth_element(projections.begin(), projections.begin() + static_cast<std::ptrdiff_t>(k),
                   projections.end());
  const double cut = projections[k];
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (c * x + s * y > cut) set(g, x, y, kUnk);
    }
  }
}

// Small connected components of occupied cells (furniture, goods): at most max_cells cells and
// max_extent cells across, with their cells.
std::vector<std::vector<CellIndex>> smallComponents(const TriStateGrid& g, int max_cells,
                                                    int max_extent) {
  cv::Mat occupied(g.geometry.height(), g.geometry.width(), CV_8U);
  for (int y = 0; y < g.geometry.height(); ++y) {
    for (int x = 0; x < g.geometry.width(); ++x) {
      occupied.at<std::uint8_t>(y, x) = at(g, x, y) == kOcc ? 1 : 0;
    }
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(occupied, labels, stats, centroids, 8, CV_32S);
  std::vector<int> keep(static_cast<std::size_t>(n), -1);
  std::vector<std::vector<CellIndex>> components;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) <= max_cells &&
        stats.at<int>(i, cv::CC_STAT_WIDTH) <= max_extent &&
        stats.at<int>(i, cv::CC_STAT_HEIGHT) <= max_extent) {
      keep[static_cast<std::size_t>(i)] = static_cast<int>(components.size());
      components.emplace_back();
    }
  }
  for (int y = 0; y < labels.rows; ++y) {
    for (int x = 0; x < labels.cols; ++x) {
      const int k = keep[static_cast<std::size_t>(labels.at<int>(y, x))];
      if (k >= 0) components[static_cast<std::size_t>(k)].push_back({x, y});
    }
  }
  return components;
}

bool near(const CellIndex& c, double cx, double cy, double radius) {
  return std::hypot(c.cx - cx, c.cy - cy) <= radius;
}

// Moved goods: removes up to `removals` small occupied components (the floor is seen free
// where they stood) and puts down `additions` boxes 0.4-1.2 m (occupied outline, unknown
// inside) in clear free space, all within `radius` cells of (cx, cy). Returns (removed, added).
std::pair<int, int> moveGoods(TriStateGrid* g, Rng* rng, int removals, int additions, double cx,
                              double cy, double radius) {
  const double res = g->geometry.resolution();
  std::vector<std::vector<CellIndex>> components =
      smallComponents(*g, static_cast<int>(1.5 / res * 4), static_cast<int>(1.2 / res));
  std::vector<int> candidates;
  for (std::size_t i = 0; i < components.size(); ++i) {
    if (near(components[i].front(), cx, cy, radius)) candidates.push_back(static_cast<int>(i));
  }
  std::shuffle(candidates.begin(), candidates.end(), *rng);
  int removed = 0;
  for (int i : candidates) {
    if (removed >= removals) break;
    for (const CellIndex& c : components[static_cast<std::size_t>(i)]) set(g, c.cx, c.cy, kFree);
    ++removed;
  }
  std::vector<CellIndex> clear = clearFreeCells(*g, 0.3 / res + 12.0);
  std::vector<CellIndex> inside;
  for (const CellIndex& c : clear) {
    if (near(c, cx, cy, radius)) inside.push_back(c);
  }
  int added = 0;
  for (int attempt = 0; attempt < 20 * additions && added < additions && !inside.empty();
       ++attempt) {
    const CellIndex c =
        inside[static_cast<std::size_t>(uniformInt(rng, 0, static_cast<int>(inside.size()) - 1))];
    const int w = static_cast<int>(std::lround(uniform(rng, 0.4, 1.2) / res));
    const int h = static_cast<int>(std::lround(uniform(rng, 0.4, 1.2) / res));
    const int x0 = c.cx - w / 2, y0 = c.cy - h / 2;
    bool free_here = true;
    for (int y = y0 - 2; y < y0 + h + 2 && free_here; ++y) {
      for (int x = x0 - 2; x < x0 + w + 2; ++x) {
        if (at(*g, x, y) != kFree) {
          free_here = false;
          break;
        }
      }
    }
    if (!free_here) continue;
    for (int y = y0; y < y0 + h; ++y) {
      for (int x = x0; x < x0 + w; ++x) {
        const bool edge = x == x0 || y == y0 || x == x0 + w - 1 || y == y0 + h - 1;
        set(g, x, y, edge ? kOcc : kUnk);
      }
    }
    ++added;
  }
  return {removed, added};
}

// Small clutter (chair legs, bins, people): 1-4 cell blobs in free space, `per_m2` per square
// metre of free space within `radius` cells of (cx, cy). Returns how many were placed.
int addClutter(TriStateGrid* g, Rng* rng, double per_m2, double cx, double cy, double radius) {
  const double res = g->geometry.resolution();
  std::vector<CellIndex> clear = clearFreeCells(*g, 3.0);
  std::vector<CellIndex> inside;
  for (const CellIndex& c : clear) {
    if (near(c, cx, cy, radius)) inside.push_back(c);
  }
  if (inside.empty()) return 0;
  const int count = static_cast<int>(std::lround(per_m2 * inside.size() * res * res));
  for (int i = 0; i < count; ++i) {
    const CellIndex c =
        inside[static_cast<std::size_t>(uniformInt(rng, 0, static_cast<int>(inside.size()) - 1))];
    const int shape = uniformInt(rng, 0, 3);
    set(g, c.cx, c.cy, kOcc);
    if (shape >= 1) set(g, c.cx + 1, c.cy, kOcc);
    if (shape >= 2) set(g, c.cx, c.cy + 1, kOcc);
    if (shape >= 3) set(g, c.cx + 1, c.cy + 1, kOcc);
  }
  return count;
}

// Furniture (chairs, tables, bins): boxes 0.3-0.6 m with an occupied outline, `per_m2` per
// square metre of clear free space within `radius` cells of (cx, cy). Returns how many.
int addFurniture(TriStateGrid* g, Rng* rng, double per_m2, double cx, double cy, double radius) {
  const double res = g->geometry.resolution();
  std::vector<CellIndex> clear = clearFreeCells(*g, 0.4 / res);
  std::vector<CellIndex> inside;
  for (const CellIndex& c : clear) {
    if (near(c, cx, cy, radius)) inside.push_back(c);
  }
  if (inside.empty()) return 0;
  const int count = static_cast<int>(std::lround(per_m2 * inside.size() * res * res));
  for (int i = 0; i < count; ++i) {
    const CellIndex c =
        inside[static_cast<std::size_t>(uniformInt(rng, 0, static_cast<int>(inside.size()) - 1))];
    const int w = static_cast<int>(std::lround(uniform(rng, 0.3, 0.6) / res));
    const int h = static_cast<int>(std::lround(uniform(rng, 0.3, 0.6) / res));
    const int x0 = c.cx - w / 2, y0 = c.cy - h / 2;
    for (int y = y0; y < y0 + h; ++y) {
      for (int x = x0; x < x0 + w; ++x) {
        if (x == x0 || y == y0 || x == x0 + w - 1 || y == y0 + h - 1) set(g, x, y, kOcc);
      }
    }
  }
  return count;
}

// Another mapper's surfaces: each occupied cell grows into a random free 4-neighbour with
// probability p, and one with an occupied 4-neighbour is thinned away with probability p / 2.
void wallNoise(TriStateGrid* g, Rng* rng, double p) {
  const TriStateGrid before = *g;
  std::bernoulli_distribution grow(p), thin(0.5 * p);
  const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
  for (int y = 0; y < g->geometry.height(); ++y) {
    for (int x = 0; x < g->geometry.width(); ++x) {
      if (at(before, x, y) != kOcc) continue;
      if (grow(*rng)) {
        const int k = uniformInt(rng, 0, 3);
        if (at(before, x + dx[k], y + dy[k]) == kFree) set(g, x + dx[k], y + dy[k], kOcc);
      }
      if (thin(*rng)) {
        bool neighbour = false;
        for (int k = 0; k < 4; ++k) neighbour |= at(before, x + dx[k], y + dy[k]) == kOcc;
        if (neighbour) set(g, x, y, kFree);
      }
    }
  }
}

// Flips each known cell with probability p (sensor speckle, missing wall cells).
void speckle(TriStateGrid* g, Rng* rng, double p) {
  std::bernoulli_distribution flip(p);
  for (std::uint8_t& v : g->cells) {
    if (v == kUnk) continue;
    if (flip(*rng)) v = v == kFree ? kOcc : kFree;
  }
}

// What a laser at `poses` (cells of g, continuous) sees of g within range_m: every ray (0.25°
// apart) marks the free cells it crosses and the first occupied cell; an unknown cell ends it.
TriStateGrid laserView(const TriStateGrid& g, const std::vector<std::pair<double, double>>& poses,
                       double range_m) {
  TriStateGrid seen = makeGrid(g.geometry, kUnk);
  const int rays = 1440;
  for (const auto& [gx, gy] : poses) {
    double wx, wy;
    g.geometry.gridToWorld(gx, gy, &wx, &wy);
    for (int i = 0; i < rays; ++i) {
      const double a = 2.0 * kPi * i / rays;
      core::traverseRay(g.geometry, wx, wy, wx + range_m * std::cos(a), wy + range_m * std::sin(a),
                        [&](int cx, int cy) {
                          const std::uint8_t v = at(g, cx, cy);
                          if (v == kUnk) return false;
                          set(&seen, cx, cy, v);
                          return v != kOcc;
                        });
    }
  }
  return seen;
}

// Mirrors the grid's cells left-right (x -> width - 1 - x), keeping the geometry.
void mirror(TriStateGrid* g) {
  const int w = g->geometry.width();
  for (int y = 0; y < g->geometry.height(); ++y) {
    auto row = g->cells.begin() + static_cast<std::ptrdiff_t>(y) * w;
    std::reverse(row, row + w);
  }
}

std::int64_t structureCells(const TriStateGrid& g) {
  std::int64_t n = 0;
  for (int y = 0; y < g.geometry.height(); ++y) {
    for (int x = 0; x < g.geometry.width(); ++x) {
      if (at(g, x, y) != kOcc) continue;
      bool neighbour = false;
      for (int dy = -1; dy <= 1 && !neighbour; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if ((dx || dy) && at(g, x + dx, y + dy) == kOcc) {
            neighbour = true;
            break;
          }
        }
      }
      n += neighbour;
    }
  }
  return n;
}

double knownFraction(const TriStateGrid& g) {
  std::int64_t known = 0;
  for (std::uint8_t v : g.cells) known += v != kUnk;
  return static_cast<double>(known) / static_cast<double>(g.cells.size());
}

// A frame for a second map: an origin within ±20 m, yaw 0 (as map_saver writes them).
GridGeometry secondGeometry(Rng* rng, double width_m, double height_m, double res) {
  const Pose2 origin{uniform(rng, -20.0, 20.0), uniform(rng, -20.0, 20.0), 0.0};
  return GridGeometry::create(origin, res, static_cast<int>(std::ceil(width_m / res)),
                              static_cast<int>(std::ceil(height_m / res)))
      .value();
}

// T_first_second that puts the second grid's centre at world point (px, py) of the first map,
// rotated by psi.
Pose2 placeCentre(const GridGeometry& second, double px, double py, double psi) {
  double hx, hy;
  second.gridToWorld(0.5 * second.width(), 0.5 * second.height(), &hx, &hy);
  return Pose2{px, py, psi}.compose(Pose2{-hx, -hy, 0.0});
}

struct WholeSecond {
  TriStateGrid grid;
  Pose2 truth;
  std::string detail;
};

// A team mate's map of `building`: a partial view (60-100 % of the known cells), goods moved,
// its own clutter, rotated and shifted, speckled; mirrored left-right first when asked.
WholeSecond makeWholeSecond(const Building& building, Rng* rng, const GeneratorOptions& o,
                            bool mirrored, double clutter_level) {
  TriStateGrid source = building.map;
  const double res = source.geometry.resolution();
  const double cx = 0.5 * source.geometry.width(), cy = 0.5 * source.geometry.height();
  const double everywhere = 1e9;
  const int removals = uniformInt(rng, 2, 8), additions = uniformInt(rng, 2, 8);
  const auto goods = moveGoods(&source, rng, removals, additions, cx, cy, everywhere);
  const double clutter = clutter_level * o.max_clutter_per_m2;
  addClutter(&source, rng, clutter, cx, cy, everywhere);
  const double furniture = clutter_level * o.max_furniture_per_m2;
  addFurniture(&source, rng, furniture, cx, cy, everywhere);
  const double fraction = uniform(rng, o.min_view_fraction, 1.0);
  partialView(&source, fraction, rng);
  if (mirrored) mirror(&source);
  const CellWindow w = knownWindow(source);
  double kx, ky;
  source.geometry.gridToWorld(0.5 * (w.x0 + w.x1), 0.5 * (w.y0 + w.y1), &kx, &ky);
  const double phi = uniform(rng, -o.max_rotation_deg, o.max_rotation_deg) * kDegToRad;
  const double sx = uniform(rng, -o.max_shift_m, o.max_shift_m);
  const double sy = uniform(rng, -o.max_shift_m, o.max_shift_m);
  const double wm = w.width() * res, hm = w.height() * res;
  const double margin = 2.0 * o.max_shift_m + 1.0;
  const GridGeometry g =
      secondGeometry(rng, std::abs(wm * std::cos(phi)) + std::abs(hm * std::sin(phi)) + margin,
                     std::abs(wm * std::sin(phi)) + std::abs(hm * std::cos(phi)) + margin, res);
  WholeSecond out;
  out.truth = placeCentre(g, kx + sx, ky + sy, phi);
  out.grid = resample(source, g, out.truth);
  const double noise = uniform(rng, 0.0, o.max_wall_noise);
  wallNoise(&out.grid, rng, noise);
  const double p = uniform(rng, o.min_speckle, o.max_speckle);
  speckle(&out.grid, rng, p);
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer),
                "%s%s view %.2f, rotation %.1f deg, shift (%.2f, %.2f) m, speckle %.3f, wall "
                "noise %.2f, goods -%d/+%d, clutter %.2f/m2, furniture %.2f/m2",
                mirrored ? "mirrored " : "", building.name.c_str(), fraction, phi / kDegToRad, sx,
                sy, p, noise, goods.first, goods.second, clutter, furniture);
  out.detail = buffer;
  return out;
}

struct Patch {
  TriStateGrid grid;
  Pose2 truth;
  double px = 0.0, py = 0.0;  // the robot's place (world, first map)
  double side_m = 0.0;
  std::string detail;
};

// A Δ-map-sized patch of `building`: a square of 8-12 m around a free place, what a laser sees
// from 1-3 poses there after goods were moved and clutter put down, in a frame of its own
// (rotated anywhere), speckled. Places whose view holds too little structure are redrawn.
core::Result<Patch> makePatch(const Building& building, Rng* rng, const GeneratorOptions& o,
                              bool laser_view, double clutter_level) {
  const TriStateGrid& map = building.map;
  const double res = map.geometry.resolution();
  const std::vector<CellIndex>& places = building.robot_places;
  if (places.empty()) return core::invalidArgument(building.name + ": no free place for a patch");
  for (int attempt = 0; attempt < 200; ++attempt) {
    const CellIndex c =
        places[static_cast<std::size_t>(uniformInt(rng, 0, static_cast<int>(places.size()) - 1))];
    const double side_m = uniform(rng, o.min_patch_m, o.max_patch_m);
    const double radius = 0.5 * side_m / res * std::sqrt(2.0);
    // Work on the neighbourhood only: the patch's square and the laser's reach.
    const int reach = static_cast<int>(std::ceil(std::max(radius, o.laser_range_m / res))) + 4;
    const CellWindow around{c.cx - reach, c.cy - reach, c.cx + reach + 1, c.cy + reach + 1};
    TriStateGrid source = crop(map, around, 0);
    const double cx = c.cx - around.x0, cy = c.cy - around.y0;
    const auto goods =
        moveGoods(&source, rng, uniformInt(rng, 0, 2), uniformInt(rng, 1, 3), cx, cy, radius);
    const double clutter = clutter_level * o.max_clutter_per_m2;
    addClutter(&source, rng, clutter, cx, cy, radius);
    const double furniture = clutter_level * o.max_furniture_per_m2;
    addFurniture(&source, rng, furniture, cx, cy, radius);
    std::vector<std::pair<double, double>> poses = {{cx + 0.5, cy + 0.5}};
    const int extra = uniformInt(rng, 0, 2);
    for (int k = 0, tries = 0; k < extra && tries < 200; ++tries) {
      const double qx = cx + uniform(rng, -2.0, 2.0) / res, qy = cy + uniform(rng, -2.0, 2.0) / res;
      if (at(source, static_cast<int>(qx), static_cast<int>(qy)) != kFree) continue;
      poses.emplace_back(std::floor(qx) + 0.5, std::floor(qy) + 0.5);
      ++k;
    }
    const TriStateGrid seen = laser_view ? laserView(source, poses, o.laser_range_m) : source;
    double px, py;
    map.geometry.gridToWorld(c.cx + 0.5, c.cy + 0.5, &px, &py);
    const GridGeometry g = secondGeometry(rng, side_m, side_m, res);
    const double psi = uniform(rng, -kPi, kPi);
    Patch patch;
    patch.truth = placeCentre(g, px, py, psi);
    patch.grid = resample(seen, g, patch.truth);
    // Enough to align on: a fifth of the square seen, 5 m of wall-like structure.
    if (knownFraction(patch.grid) < 0.2 || structureCells(patch.grid) < 100) continue;
    const double noise = uniform(rng, 0.0, o.max_wall_noise);
    wallNoise(&patch.grid, rng, noise);
    const double p = uniform(rng, o.min_speckle, o.max_speckle);
    speckle(&patch.grid, rng, p);
    patch.px = px;
    patch.py = py;
    patch.side_m = side_m;
    char buffer[256];
    std::snprintf(buffer, sizeof(buffer),
                  "%s %s %.1f m at (%.2f, %.2f) m, %zu poses, rotation %.1f deg, speckle "
                  "%.3f, wall noise %.2f, goods -%d/+%d, clutter %.2f/m2, furniture %.2f/m2",
                  building.name.c_str(), laser_view ? "laser-view patch" : "square patch", side_m,
                  px, py, laser_view ? poses.size() : 0, psi / kDegToRad, p, noise, goods.first,
                  goods.second, clutter, furniture);
    patch.detail = buffer;
    return patch;
  }
  return core::invalidArgument(building.name + ": no place gives a patch with enough structure");
}

// Random walls (axis-parallel in a random frame half of the time, as rectilinear buildings)
// over free space, unknown beyond a random rectangle, speckled.
TriStateGrid makeNoise(Rng* rng, double res, std::string* detail) {
  const double side_m = uniform(rng, 10.0, 40.0);
  TriStateGrid g = makeGrid(secondGeometry(rng, side_m, side_m, res), kUnk);
  const int n = g.geometry.width();
  const int m = static_cast<int>(0.1 * n);
  for (int y = m; y < n - m; ++y) {
    for (int x = m; x < n - m; ++x) set(&g, x, y, kFree);
  }
  const bool rectilinear = uniformInt(rng, 0, 1) == 1;
  const double frame = uniform(rng, 0.0, kPi);
  const int segments = static_cast<int>(side_m * side_m / 4.0);
  for (int i = 0; i < segments; ++i) {
    const double a =
        rectilinear ? frame + 0.5 * kPi * uniformInt(rng, 0, 1) : uniform(rng, 0.0, kPi);
    const double len = uniform(rng, 0.5, 4.0) / res;
    const double x0 = uniform(rng, m, n - m), y0 = uniform(rng, m, n - m);
    for (double t = 0.0; t <= len; t += 0.5) {
      set(&g, static_cast<int>(x0 + t * std::cos(a)), static_cast<int>(y0 + t * std::sin(a)), kOcc);
    }
  }
  const double p = uniform(rng, 0.01, 0.03);
  speckle(&g, rng, p);
  char buffer[160];
  std::snprintf(buffer, sizeof(buffer), "noise %.1f m, %d %s walls, speckle %.3f", side_m, segments,
                rectilinear ? "rectilinear" : "random", p);
  *detail = buffer;
  return g;
}

// The first map of a trial: the building with clutter of its own.
TriStateGrid firstMap(const Building& building, Rng* rng, const GeneratorOptions& o,
                      double clutter_level) {
  TriStateGrid map = building.map;
  addClutter(&map, rng, clutter_level * o.max_clutter_per_m2, 0.0, 0.0, 1e9);
  addFurniture(&map, rng, clutter_level * o.max_furniture_per_m2, 0.0, 0.0, 1e9);
  return map;
}

// A free place of `map` at least min_distance_m from (px, py) (world), or false.
bool otherPlace(const Building& building, Rng* rng, double px, double py, double min_distance_m,
                double* qx, double* qy) {
  const TriStateGrid& map = building.map;
  const std::vector<CellIndex>& places = building.robot_places;
  for (int attempt = 0; attempt < 500 && !places.empty(); ++attempt) {
    const CellIndex c =
        places[static_cast<std::size_t>(uniformInt(rng, 0, static_cast<int>(places.size()) - 1))];
    map.geometry.gridToWorld(c.cx + 0.5, c.cy + 0.5, qx, qy);
    if (std::hypot(*qx - px, *qy - py) >= min_distance_m) return true;
  }
  return false;
}

core::AlignmentPrior priorAround(const Pose2& T, const GeneratorOptions& o) {
  core::AlignmentPrior prior;
  prior.T_first_second = T;
  prior.search_radius_m = o.prior_search_radius_m;
  prior.search_angle_rad = o.prior_search_angle_deg * kDegToRad;
  return prior;
}

}  // namespace

BuildingSources BuildingSources::fromSharedDir(const std::string& shared_dir) {
  BuildingSources s;
  s.willow_yaml = shared_dir + "/data/maps/willow-full-0.05/willow-full-0.05.yaml";
  s.warehouse_yaml = shared_dir + "/data/maps/aws-small-warehouse-002/map.yaml";
  s.intel_log = shared_dir + "/data/carmen/intel.gfs.log";
  s.aces_log = shared_dir + "/data/carmen/aces-corrected.log.gz";
  return s;
}

TriStateGrid resampleToResolution(const TriStateGrid& grid, double resolution_m) {
  const GridGeometry& g = grid.geometry;
  const double scale = g.resolution() / resolution_m;
  const int w = std::max(1, static_cast<int>(std::ceil(g.width() * scale)));
  const int h = std::max(1, static_cast<int>(std::ceil(g.height() * scale)));
  TriStateGrid out = makeGrid(GridGeometry::create(g.origin(), resolution_m, w, h).value(), kUnk);
  std::vector<std::int32_t> occupied(out.cells.size(), 0), free(out.cells.size(), 0),
      unknown(out.cells.size(), 0);
  for (int y = 0; y < g.height(); ++y) {
    const int ty = std::min(h - 1, static_cast<int>((y + 0.5) * scale));
    for (int x = 0; x < g.width(); ++x) {
      const int tx = std::min(w - 1, static_cast<int>((x + 0.5) * scale));
      const std::size_t k = static_cast<std::size_t>(ty) * w + tx;
      const std::uint8_t v = at(grid, x, y);
      occupied[k] += v == kOcc;
      free[k] += v == kFree;
      unknown[k] += v == kUnk;
    }
  }
  for (std::size_t k = 0; k < out.cells.size(); ++k) {
    out.cells[k] = occupied[k] > 0 ? kOcc : free[k] > unknown[k] ? kFree : kUnk;
  }
  return out;
}

namespace {

core::Result<TriStateGrid> suiteTriState(const std::string& name,
                                         const core::ProbabilityGrid& grid) {
  core::OccupancyGrid occupancy(grid.geometry, core::OccupancyGridOptions{});
  if (core::Status s = occupancy.fromProbability(grid); !s.isOk()) {
    return core::Status(s.code(), name + ": " + s.message());
  }
  TriStateGrid tri;
  occupancy.toTriState(&tri);
  if (std::abs(tri.geometry.resolution() - kSuiteResolutionM) > 1e-9) {
    tri = resampleToResolution(tri, kSuiteResolutionM);
  }
  return tri;
}

}  // namespace

core::Result<core::ProbabilityGrid> loadSuiteRosMap(const std::string& yaml) {
  core::Result<hal::RosMapMetadata> metadata = hal::loadRosMapMetadata(yaml);
  if (!metadata.isOk()) return metadata.status();
  hal::RosMapMetadata md = *metadata;
  md.occupied_thresh = std::min(md.occupied_thresh, md.free_thresh + 0.05);
  core::Result<std::string> bytes =
      hal::readFile(md.image, 4 * core::GridGeometry::kDefaultMaxCells);
  if (!bytes.isOk()) return bytes.status();
  core::Result<hal::RasterImage> image =
      hal::decodePgm(*bytes, core::GridGeometry::kDefaultMaxCells);
  if (!image.isOk()) {
    return core::Status(image.status().code(), md.image + ": " + image.status().message());
  }
  return hal::rosMapFromImage(*image, md, core::GridGeometry::kDefaultMaxCells);
}

namespace {}  // namespace

core::Result<Building> makeBuilding(const std::string& name, const core::ProbabilityGrid& grid) {
  core::Result<TriStateGrid> tri = suiteTriState(name, grid);
  if (!tri.isOk()) return tri.status();
  const CellWindow w = knownWindow(*tri);
  if (w.empty()) return core::invalidArgument(name + ": the map has no known cell");
  Building b;
  b.name = name;
  b.map = crop(*tri, w, static_cast<int>(std::lround(1.0 / kSuiteResolutionM)));
  b.robot_places = clearFreeCells(b.map, 0.3 / kSuiteResolutionM);
  return b;
}

core::Result<std::vector<Building>> loadBuildings(
    const BuildingSources& sources, const std::vector<std::string>& names,
    const std::function<void(const std::string&)>& progress) {
  std::vector<Building> out;
  for (const std::string& name : names) {
    core::Result<core::ProbabilityGrid> grid = core::Status(core::StatusCode::kNotFound, "");
    if (name == "willow" || name == "warehouse") {
      const std::string& yaml = name == "willow" ? sources.willow_yaml : sources.warehouse_yaml;
      grid = loadSuiteRosMap(yaml);
      if (progress) progress(name + ": " + yaml);
    } else if (name == "intel" || name == "aces") {
      const std::string& log = name == "intel" ? sources.intel_log : sources.aces_log;
      if (sources.cache_dir.empty()) {
        return core::invalidArgument(name + ": a cache folder is needed for the built map");
      }
      const std::string cached = sources.cache_dir + "/" + name + "/map.yaml";
      std::error_code ec;
      if (std::filesystem::exists(cached, ec)) {
        if (progress) progress(name + ": " + cached + " (built earlier from " + log + ")");
      } else {
        if (progress) progress(name + ": building the map from " + log + " ...");
        core::Result<core::ProbabilityGrid> built = buildMapFromCarmenLog(log, kSuiteResolutionM);
        if (!built.isOk()) return built.status();
        std::filesystem::create_directories(sources.cache_dir + "/" + name, ec);
        if (core::Status s = hal::saveRosMap(cached, *built); !s.isOk()) return s;
      }
      // Always the saved map, so a cached and a fresh run see the same cells (and the same
      // map a user gets from deltamap-replay --build-map).
      grid = hal::loadRosMap(cached);
    } else {
      return core::invalidArgument("unknown building '" + name +
                                   "' (willow, warehouse, intel, aces)");
    }
    if (!grid.isOk()) return grid.status();
    core::Result<Building> b = makeBuilding(name, *grid);
    if (!b.isOk()) return b.status();
    out.push_back(std::move(b).value());
  }
  return out;
}

const char* caseKindName(CaseKind kind) {
  switch (kind) {
    case CaseKind::kWholeMap:
      return "whole maps";
    case CaseKind::kPatchWithPrior:
      return "patches, prior within +-0.5 m / +-5 deg";
    case CaseKind::kPatchNoPrior:
      return "patches, no prior";
    case CaseKind::kNegative:
      return "negatives";
    case CaseKind::kViewWithPrior:
      return "laser-view patches, prior within +-0.5 m / +-5 deg";
    case CaseKind::kViewNoPrior:
      return "laser-view patches, no prior";
  }
  return "?";
}

const char* negativeKindName(NegativeKind kind) {
  switch (kind) {
    case NegativeKind::kNoise:
      return "noise";
    case NegativeKind::kOtherBuilding:
      return "another building (whole map)";
    case NegativeKind::kOtherBuildingPatch:
      return "another building (patch, prior)";
    case NegativeKind::kMirrored:
      return "mirrored map";
    case NegativeKind::kElsewhereGlobal:
      return "patch from elsewhere (place erased)";
    case NegativeKind::kElsewherePrior:
      return "patch from elsewhere (prior >= 6 m off)";
  }
  return "?";
}

core::Result<Trial> generateTrial(const std::vector<Building>& buildings, int index,
                                  std::uint64_t base_seed, const GeneratorOptions& options) {
  if (buildings.empty()) return core::invalidArgument("alignment suite: no building");
  const int nb = static_cast<int>(buildings.size());
  const CaseKind kind = static_cast<CaseKind>(index % kCaseKinds);
  const int building = (index / kCaseKinds) % nb;
  const NegativeKind negative =
      static_cast<NegativeKind>((index / (kCaseKinds * nb)) % kNegativeKinds);
  return generateTrialOfKind(buildings, building, kind, negative, index,
                             base_seed + static_cast<std::uint64_t>(index), options);
}

core::Result<Trial> generateTrialOfKind(const std::vector<Building>& buildings, int building_index,
                                        CaseKind kind, NegativeKind negative, int index,
                                        std::uint64_t seed, const GeneratorOptions& options) {
  if (building_index < 0 || building_index >= static_cast<int>(buildings.size())) {
    return core::invalidArgument("alignment suite: no building " + std::to_string(building_index));
  }
  const Building& b = buildings[static_cast<std::size_t>(building_index)];
  Rng rng(seed);
  Trial t;
  t.index = index;
  t.seed = seed;
  t.kind = kind;
  t.negative = negative;
  t.building = b.name;
  t.source = b.name;
  // How cluttered this trial's building is (0: bare, 1: a cluttered office): both maps get
  // clutter and furniture at this level, each its own.
  const double clutter_level = uniform(&rng, 0.0, 1.0);
  t.map = firstMap(b, &rng, options, clutter_level);
  const int nb = static_cast<int>(buildings.size());
  auto other = [&]() -> const Building& {
    const int k = (building_index + 1 + uniformInt(&rng, 0, std::max(0, nb - 2))) % nb;
    return buildings[static_cast<std::size_t>(k)];
  };
  switch (kind) {
    case CaseKind::kWholeMap: {
      WholeSecond s = makeWholeSecond(b, &rng, options, false, clutter_level);
      t.second = std::move(s.grid);
      t.has_truth = true;
      t.truth = s.truth;
      t.detail = s.detail;
      break;
    }
    case CaseKind::kPatchWithPrior:
    case CaseKind::kPatchNoPrior:
    case CaseKind::kViewWithPrior:
    case CaseKind::kViewNoPrior: {
      const bool view = kind == CaseKind::kViewWithPrior || kind == CaseKind::kViewNoPrior;
      core::Result<Patch> p = makePatch(b, &rng, options, view, clutter_level);
      if (!p.isOk()) return p.status();
      t.second = std::move(p->grid);
      t.has_truth = true;
      t.truth = p->truth;
      t.detail = p->detail;
      if (kind == CaseKind::kPatchWithPrior || kind == CaseKind::kViewWithPrior) {
        const double ex = uniform(&rng, -options.prior_error_m, options.prior_error_m);
        const double ey = uniform(&rng, -options.prior_error_m, options.prior_error_m);
        const double et =
            uniform(&rng, -options.prior_error_deg, options.prior_error_deg) * kDegToRad;
        t.has_prior = true;
        t.prior = priorAround(
            placeCentre(t.second.geometry, p->px + ex, p->py + ey, p->truth.theta_rad + et),
            options);
        char buffer[96];
        std::snprintf(buffer, sizeof(buffer), ", prior off (%.2f, %.2f) m %.1f deg", ex, ey,
                      et / kDegToRad);
        t.detail += buffer;
      }
      break;
    }
    case CaseKind::kNegative: {
      // Negatives that need a second building fall back to noise when there is only one.
      NegativeKind n = negative;
      if (nb < 2 && (n == NegativeKind::kOtherBuilding || n == NegativeKind::kOtherBuildingPatch)) {
        n = NegativeKind::kNoise;
      }
      t.negative = n;
      switch (n) {
        case NegativeKind::kNoise:
          t.second = makeNoise(&rng, kSuiteResolutionM, &t.detail);
          t.source = "noise";
          break;
        case NegativeKind::kOtherBuilding: {
          const Building& o = other();
          WholeSecond s = makeWholeSecond(o, &rng, options, false, clutter_level);
          t.second = std::move(s.grid);
          t.source = o.name;
          t.detail = s.detail;
          break;
        }
        case NegativeKind::kOtherBuildingPatch: {
          const Building& o = other();
          core::Result<Patch> p = makePatch(o, &rng, options, false, clutter_level);
          if (!p.isOk()) return p.status();
          double qx, qy;
          if (!otherPlace(b, &rng, 1e9, 1e9, 0.0, &qx, &qy)) {
            return core::invalidArgument(b.name + ": no free place for a prior");
          }
          t.second = std::move(p->grid);
          t.source = o.name;
          t.has_prior = true;
          t.prior = priorAround(placeCentre(t.second.geometry, qx, qy, uniform(&rng, -kPi, kPi)),
                                options);
          t.detail = p->detail + ", prior in " + b.name;
          break;
        }
        case NegativeKind::kMirrored: {
          WholeSecond s = makeWholeSecond(b, &rng, options, true, clutter_level);
          t.second = std::move(s.grid);
          t.detail = s.detail;
          break;
        }
        case NegativeKind::kElsewhereGlobal: {
          core::Result<Patch> p = makePatch(b, &rng, options, false, clutter_level);
          if (!p.isOk()) return p.status();
          // Erase the patch's place from the first map (its footprint + 1 m).
          const double res = t.map.geometry.resolution();
          const double r = (0.5 * p->side_m * std::sqrt(2.0) + 1.0) / res;
          const CellIndex c = t.map.geometry.worldToCell(p->px, p->py);
          for (int y = c.cy - static_cast<int>(r); y <= c.cy + static_cast<int>(r); ++y) {
            for (int x = c.cx - static_cast<int>(r); x <= c.cx + static_cast<int>(r); ++x) {
              if (std::hypot(x - c.cx, y - c.cy) <= r) set(&t.map, x, y, kUnk);
            }
          }
          t.second = std::move(p->grid);
          t.detail = p->detail + ", its place erased from the map";
          break;
        }
        case NegativeKind::kElsewherePrior: {
          core::Result<Patch> p = makePatch(b, &rng, options, false, clutter_level);
          if (!p.isOk()) return p.status();
          double qx, qy;
          if (!otherPlace(b, &rng, p->px, p->py, 6.0, &qx, &qy)) {
            return core::invalidArgument(b.name + ": no place 6 m from the patch");
          }
          t.second = std::move(p->grid);
          t.has_prior = true;
          t.prior = priorAround(placeCentre(t.second.geometry, qx, qy, uniform(&rng, -kPi, kPi)),
                                options);
          char buffer[96];
          std::snprintf(buffer, sizeof(buffer), ", prior at (%.2f, %.2f) m", qx, qy);
          t.detail = p->detail + buffer;
          break;
        }
      }
      break;
    }
  }
  return t;
}

}  // namespace deltamap::tools::align_suite
