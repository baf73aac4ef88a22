#include "core/scan/change_detector.h"

#include <cmath>

#include "core/grid/ray_tracer.h"

namespace deltamap::core {

Status ChangeDetectorOptions::validate() const {
  auto finiteNonNeg = [](double v) { return std::isfinite(v) && v >= 0.0; };
  if (!finiteNonNeg(abs_tolerance_m) || !finiteNonNeg(rel_tolerance)) {
    return invalidArgument("change_detector tolerances must be finite and >= 0");
  }
  if (beam_stride < 1 || beam_stride > 16) {
    return invalidArgument("change_detector.beam_stride must be in [1, 16]");
  }
  if (min_run_beams < 1 || min_run_beams > kMaxBeams) {
    return invalidArgument("change_detector.min_run_beams must be in [1, 401]");
  }
  if (!std::isfinite(max_compare_range_m) || max_compare_range_m <= 0.0) {
    return invalidArgument("change_detector.max_compare_range_m must be > 0");
  }
  if (!std::isfinite(alpha) || alpha <= 0.0 || alpha > 1.0) {
    return invalidArgument("change_detector.alpha must be in (0, 1]");
  }
  if (!std::isfinite(q_on) || !std::isfinite(q_off) || q_off < 0.0 || q_on <= q_off || q_on > 1.0) {
    return invalidArgument("change_detector needs 0 <= q_off < q_on <= 1");
  }
  if (min_compared_beams < 1) return invalidArgument("change_detector.min_compared_beams >= 1");
  if (!std::isfinite(max_incidence_rad) || max_incidence_rad <= 0.0 ||
      max_incidence_rad >= 1.5708) {
    return invalidArgument("change_detector.max_incidence_rad must be in (0, pi/2)");
  }
  if (!finiteNonNeg(unambiguous_margin_m) || !finiteNonNeg(removal_depth_m) ||
      !finiteNonNeg(addition_clearance_m) || !finiteNonNeg(max_removal_walk_m) ||
      removal_depth_m > 2.0 || addition_clearance_m > 2.0 || max_removal_walk_m > 20.0) {
    return invalidArgument(
        "change_detector unambiguous_margin_m, removal_depth_m (<= 2), addition_clearance_m "
        "(<= 2) and max_removal_walk_m (<= 20) must be finite and >= 0");
  }
  if (min_unambiguous_run_beams < 1 || min_unambiguous_run_beams > kMaxBeams) {
    return invalidArgument("change_detector.min_unambiguous_run_beams must be in [1, 401]");
  }
  if (strong_window < 1 || strong_window > 32 || strong_scans_on < 0 ||
      strong_scans_on > strong_window) {
    return invalidArgument(
        "change_detector needs 1 <= strong_window <= 32 and 0 <= strong_scans_on <= "
        "strong_window");
  }
  if (!(persistence_cell_m >= 0.01 && persistence_cell_m <= 5.0) ||
      !(persistence_time_s > 0.0 && persistence_time_s <= 600.0) ||
      !(persistence_min_votes >= 0.0 && persistence_min_votes <= 1000.0)) {
    return invalidArgument(
        "change_detector needs persistence_cell_m in [0.01, 5], persistence_time_s in (0, 600] "
        "and persistence_min_votes in [0, 1000]");
  }
  return Status::ok();
}

ChangeDetector::ChangeDetector(const ChangeDetectorOptions& options) : options_(options) {}

ChangeDetector::ChangeDetector(const ChangeDetectorOptions& options, const GridGeometry& geometry)
    : options_(options), geometry_(geometry) {
  if (options.persistence_min_votes <= 0.0) return;
  cell_factor_ = std::max(
      1, static_cast<int>(std::lround(options.persistence_cell_m / geometry.resolution())));
  cells_x_ = (geometry.width() + cell_factor_ - 1) / cell_factor_;
  cells_y_ = (geometry.height() + cell_factor_ - 1) / cell_factor_;
  votes_.assign(static_cast<std::size_t>(cells_x_) * static_cast<std::size_t>(cells_y_), Votes());
  persistence_ = true;
}

std::int32_t ChangeDetector::voteCell(double x_m, double y_m) const {
  const CellIndex c = geometry_.worldToCell(x_m, y_m);
  if (!geometry_.contains(c)) return -1;
  return (c.cy / cell_factor_) * cells_x_ + c.cx / cell_factor_;
}

void ChangeDetector::vote(std::int32_t cell, TimestampUs now_us) {
  Votes& v = votes_[static_cast<std::size_t>(cell)];
  if (v.scan == scan_seq_ && v.count > 0.0f) return;  // once per scan
  const double age_s = usToSeconds(now_us - v.last_us);
  const double kept = age_s <= 0.0 ? 1.0 : std::exp(-age_s / options_.persistence_time_s);
  v.count = static_cast<float>(v.count * kept + 1.0);
  v.last_us = now_us;
  v.scan = scan_seq_;
}

double ChangeDetector::votesAround(std::int32_t cell, TimestampUs now_us) const {
  const int cx = cell % cells_x_, cy = cell / cells_x_;
  double sum = 0.0;
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      const int x = cx + dx, y = cy + dy;
      if (x < 0 || y < 0 || x >= cells_x_ || y >= cells_y_) continue;
      const Votes& v = votes_[static_cast<std::size_t>(y * cells_x_ + x)];
      if (v.count <= 0.0f) continue;
      const double age_s = usToSeconds(now_us - v.last_us);
      sum += v.count * (age_s <= 0.0 ? 1.0 : std::exp(-age_s / options_.persistence_time_s));
    }
  }
  return sum;
}

void ChangeDetector::reset() {
  average_ = 0.0;
  changing_ = false;
  last_ = ScanDiscrepancy();
  verdicts_.fill(0);
  strong_history_ = 0;
  std::fill(votes_.begin(), votes_.end(), Votes());
}

namespace {

// True when every cell within r (Chebyshev) of (cx, cy), itself included, is in the grid and
// its state satisfies ok.
template <typename Ok>
bool allWithin(const OccupancyGrid& map, int cx, int cy, int r, Ok ok) {
  const GridGeometry& g = map.geometry();
  for (int dy = -r; dy <= r; ++dy) {
    for (int dx = -r; dx <= r; ++dx) {
      const CellIndex n{cx + dx, cy + dy};
      if (!g.contains(n) || !ok(map.state(g.linear(n)))) return false;
    }
  }
  return true;
}

}  // namespace

bool ChangeDetector::deepInside(const OccupancyGrid& map, int cx, int cy, int r) const {
  return allWithin(map, cx, cy, r, [](CellState s) { return s == CellState::kOccupied; });
}

bool ChangeDetector::clearOfStructure(const OccupancyGrid& map, int cx, int cy, int r) const {
  const GridGeometry& g = map.geometry();
  return g.contains({cx, cy}) && map.state(g.linear({cx, cy})) == CellState::kFree &&
         allWithin(map, cx, cy, r, [](CellState s) { return s != CellState::kOccupied; });
}

std::uint8_t ChangeDetector::unambiguousVerdict(const OccupancyGrid& map,
                                                const Pose2& T_world_laser, const Scan& scan,
                                                int i) const {
  if (expected_state_[i] == 0) return 0;
  const double expected = expected_m_[i];
  const bool measured_return = scan.hasReturn(i);
  const double measured = measured_return ? scan.ranges_m[i] : scan.range_max_m;
  const double margin = options_.unambiguous_margin_m;
  const double res = map.geometry().resolution();
  const double angle = T_world_laser.theta_rad + scan.angle(i);
  const double c = std::cos(angle), s = std::sin(angle);
  const GridGeometry& g = map.geometry();
  if (measured_return && measured < expected - margin) {
    // Something appeared: the return lies in free space well clear of any mapped surface.
    const CellIndex e =
        g.worldToCell(T_world_laser.x_m + measured * c, T_world_laser.y_m + measured * s);
    const int r = std::max(1, static_cast<int>(std::ceil(options_.addition_clearance_m / res)));
    return clearOfStructure(map, e.cx, e.cy, r) ? 1 : 0;
  }
  if (expected_state_[i] == 1 && measured > expected + margin) {
    // Something left: the beam ran through what the map holds as solid, well inside it. The
    // walk stops a cell short of the measured return (the surface it hit).
    const double from = expected;
    const double to = std::min(measured - 2.0 * res, expected + options_.max_removal_walk_m);
    if (to <= from) return 0;
    const int r = std::max(1, static_cast<int>(std::ceil(options_.removal_depth_m / res)));
    bool deep = false;
    traverseRay(g, T_world_laser.x_m + from * c, T_world_laser.y_m + from * s,
                T_world_laser.x_m + to * c, T_world_laser.y_m + to * s, [&](int cx, int cy) {
                  deep = deepInside(map, cx, cy, r);
                  return !deep;
                });
    return deep ? 2 : 0;
  }
  return 0;
}

template <typename Fn>
void ChangeDetector::forEachRun(const std::array<std::uint8_t, kMaxBeams>& marks, int beam_count,
                                int stride, Fn&& fn) {
  int i = 0;
  while (i < beam_count) {
    if (marks[static_cast<std::size_t>(i)] == 0) {
      i += stride;
      continue;
    }
    int j = i;
    while (j < beam_count && marks[static_cast<std::size_t>(j)] != 0) j += stride;
    fn(i, j);
    i = j;
  }
}

void ChangeDetector::count(int beam, std::uint8_t verdict) {
  verdicts_[static_cast<std::size_t>(beam)] = verdict;
  if (verdict == 1)
    ++last_.shorter;
  else
    ++last_.longer;
}

bool ChangeDetector::update(const OccupancyGrid& map, const Pose2& T_world_laser,
                            const Scan& scan) {
  verdicts_.fill(0);
  raw_.fill(0);
  last_ = ScanDiscrepancy();
  if (!T_world_laser.isFinite() || scan.beam_count <= 0 || scan.beam_count > kMaxBeams) {
    return changing_;
  }
  const double max_range = std::min(options_.max_compare_range_m, scan.range_max_m);
  const int stride = options_.beam_stride;
  // Expected ranges first (the grazing test needs the neighbours').
  for (int i = 0; i < scan.beam_count; i += stride) {
    const double angle = T_world_laser.theta_rad + scan.angle(i);
    const RayCastResult r = castRay(map, T_world_laser.x_m, T_world_laser.y_m, angle, max_range);
    expected_m_[i] = static_cast<float>(r.range_m);
    expected_state_[i] = !r.all_known ? 0 : (r.hit ? 1 : 2);
  }
  const double tan_max_incidence = std::tan(options_.max_incidence_rad);
  unambiguous_.fill(0);
  compared_.fill(0);
  for (int i = 0; i < scan.beam_count; i += stride) {
    if (scan.flags[i] & (kBeamInvalid | kBeamDazzle)) continue;  // no information
    if (options_.strong_scans_on > 0) {
      unambiguous_[i] = unambiguousVerdict(map, T_world_laser, scan, i);
    }
    if (expected_state_[i] == 0) {  // expected range unknown: not compared
      ++last_.unknown;
      continue;
    }
    RayCastResult expected;
    expected.hit = expected_state_[i] == 1;
    expected.range_m = expected_m_[i];
    // A beam at the edge of an object in the map (a neighbour's expected ray misses it, or
    // runs into unknown) grazes a corner: a small pose error flips its expected range.
    if (i >= stride && i + stride < scan.beam_count &&
        (expected_state_[i - stride] != expected_state_[i] ||
         expected_state_[i + stride] != expected_state_[i])) {
      ++last_.edges;
      continue;
    }
    if (expected.hit && i >= stride && i + stride < scan.beam_count) {
      // tan(incidence) = |dr/dθ| / r on a straight surface.
      const double slope =
          std::abs(double(expected_m_[i + stride]) - double(expected_m_[i - stride])) /
          (2.0 * stride * std::abs(scan.angle_increment_rad) * expected.range_m);
      if (slope > tan_max_incidence) {
        ++last_.grazing;
        continue;
      }
    }
    const bool measured_return = scan.hasReturn(i);
    const double measured = measured_return ? scan.ranges_m[i] : scan.range_max_m;
    ++last_.compared;
    compared_[i] = 1;
    if (!expected.hit) {
      // Free up to max_range in the map: only a return well inside it disagrees.
      const double tol = options_.abs_tolerance_m + options_.rel_tolerance * max_range;
      if (measured_return && measured < max_range - tol) raw_[i] = 1;
      continue;
    }
    const double tol = options_.abs_tolerance_m + options_.rel_tolerance * expected.range_m;
    if (measured < expected.range_m - tol) {
      raw_[i] = 1;
    } else if (measured > expected.range_m + tol) {
      raw_[i] = 2;
    }
  }
  // Every disagreeing compared beam votes for the place it disagrees about.
  ++scan_seq_;
  if (persistence_) {
    for (int k = 0; k < scan.beam_count; k += stride) {
      vote_cell_[k] = -1;
      if (raw_[k] == 0) continue;
      const double a = T_world_laser.theta_rad + scan.angle(k);
      const double r = raw_[k] == 1 ? double(scan.ranges_m[k]) : double(expected_m_[k]);
      vote_cell_[k] =
          voteCell(T_world_laser.x_m + r * std::cos(a), T_world_laser.y_m + r * std::sin(a));
      if (vote_cell_[k] >= 0) vote(vote_cell_[k], scan.stamp_us);
    }
  }
  // Keep only runs of adjacent disagreeing beams (either kind) of at least min_run_beams.
  forEachRun(raw_, scan.beam_count, stride, [&](int i, int j) {
    const bool run = (j - i) / stride >= options_.min_run_beams;
    for (int k = i; k < j; k += stride) {
      // Outside a run, a beam whose place has kept disagreeing is a glimpse, not noise.
      const bool persistent =
          !run && persistence_ && vote_cell_[k] >= 0 &&
          votesAround(vote_cell_[k], scan.stamp_us) >= options_.persistence_min_votes;
      if (run || persistent) {
        count(k, raw_[k]);
        if (persistent) ++last_.persistent;
      } else {
        ++last_.isolated;
      }
    }
  });
  // Runs of unambiguous beams count whatever the ordinary tests said (grazing, edges, runs).
  forEachRun(unambiguous_, scan.beam_count, stride, [&](int i, int j) {
    if ((j - i) / stride < options_.min_unambiguous_run_beams) return;
    for (int k = i; k < j; k += stride) {
      ++last_.unambiguous;
      if (verdicts_[k] != 0) continue;  // already counted
      if (!compared_[k]) ++last_.compared;
      if (raw_[k] != 0) --last_.isolated;
      count(k, unambiguous_[k]);
    }
  });
  strong_history_ = (strong_history_ << 1) | (last_.unambiguous + last_.persistent > 0 ? 1u : 0u);
  const std::uint32_t window_mask =
      options_.strong_window >= 32 ? 0xffffffffu : ((1u << options_.strong_window) - 1u);
  const int strong_recent = __builtin_popcount(strong_history_ & window_mask);
  const bool strong_on = options_.strong_scans_on > 0 && strong_recent >= options_.strong_scans_on;
  const bool strong_any = options_.strong_scans_on > 0 && strong_recent > 0;
  if (last_.compared < options_.min_compared_beams && !strong_on) return changing_;
  if (last_.compared >= options_.min_compared_beams) {
    average_ += options_.alpha * (last_.ratio() - average_);
  }
  if (!changing_ && (average_ >= options_.q_on || strong_on))
    changing_ = true;
  else if (changing_ && average_ <= options_.q_off && !strong_any)
    changing_ = false;
  return changing_;
}

}  // namespace deltamap::core
