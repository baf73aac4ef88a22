#include "core/slam/branch_and_bound_matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/common/check.h"

namespace deltamap::core {

Status BranchAndBoundMatcherOptions::validate() const {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive(resolution_m) || resolution_m > 1.0) {
    return invalidArgument("branch and bound: resolution must be in (0, 1] m");
  }
  if (!positive(kernel_sigma_m) || kernel_sigma_m > 5.0 * resolution_m) {
    return invalidArgument("branch and bound: kernel σ must be in (0, 5 cells]");
  }
  if (levels < 1 || levels > 12) return invalidArgument("branch and bound: levels in [1, 12]");
  if (!positive(max_grid_size_m) || max_grid_size_m / resolution_m > 8000.0) {
    return invalidArgument("branch and bound: grid at most 8000 cells wide");
  }
  if (!positive(min_angle_step_rad) || min_angle_step_rad > 0.2) {
    return invalidArgument("branch and bound: min angle step in (0, 0.2] rad");
  }
  if (!(exclusion_m >= 0.0) || !(exclusion_rad >= 0.0) ||
      !(runner_up_floor > 0.0 && runner_up_floor <= 1.0)) {
    return invalidArgument("branch and bound: exclusion zone >= 0, runner-up floor in (0, 1]");
  }
  if (chance_samples < 0 || chance_samples > 100000 || !(chance_min_m >= 0.0) ||
      !(chance_min_rad >= 0.0 && chance_min_rad <= M_PI)) {
    return invalidArgument(
        "branch and bound: chance samples in [0, 100000], chance region >= 0 (at most π)");
  }
  return Status::ok();
}

BranchAndBoundMatcher::BranchAndBoundMatcher(const BranchAndBoundMatcherOptions& options)
    : options_(options) {
  DELTAMAP_CHECK(options_.validate().isOk());
  levels_.resize(static_cast<std::size_t>(options_.levels));
}

Status BranchAndBoundMatcher::setReference(const double* x_m, const double* y_m, int count) {
  has_reference_ = false;
  if (count <= 0) return invalidArgument("branch and bound: no reference points");
  double x0 = std::numeric_limits<double>::max(), y0 = x0, x1 = -x0, y1 = -x0;
  for (int i = 0; i < count; ++i) {
    if (!std::isfinite(x_m[i]) || !std::isfinite(y_m[i])) {
      return invalidArgument("branch and bound: reference point is not finite");
    }
    x0 = std::min(x0, x_m[i]);
    x1 = std::max(x1, x_m[i]);
    y0 = std::min(y0, y_m[i]);
    y1 = std::max(y1, y_m[i]);
  }
  const double res = options_.resolution_m;
  const int kernel_cells = static_cast<int>(std::ceil(3.0 * options_.kernel_sigma_m / res));
  const double margin = (kernel_cells + 1) * res;
  if (x1 - x0 + 2.0 * margin > options_.max_grid_size_m ||
      y1 - y0 + 2.0 * margin > options_.max_grid_size_m) {
    return invalidArgument("branch and bound: reference spans more than max_grid_size_m");
  }
  const int pad = 1 << (options_.levels - 1);
  const int w = static_cast<int>(std::ceil((x1 - x0 + 2.0 * margin) / res));
  const int h = static_cast<int>(std::ceil((y1 - y0 + 2.0 * margin) / res));
  padded_w_ = w + pad;
  padded_h_ = h + pad;
  origin_x_ = x0 - margin - pad * res;
  origin_y_ = y0 - margin - pad * res;
  const std::size_t cells =
      static_cast<std::size_t>(padded_w_) * static_cast<std::size_t>(padded_h_);
  for (auto& level : levels_) level.assign(cells, 0.0f);
  // Level 0: kernel scores, max over points, from the distance of each cell centre to the point
  // (exp from a table over the squared distance in cells, 1/256 cell² apart).
  std::vector<float>& base = levels_[0];
  const double sigma_cells = options_.kernel_sigma_m / res;
  const double reach = kernel_cells + 1.0;
  constexpr double kTableStep = 1.0 / 256.0;
  if (kernel_table_.empty()) {
    const int entries = static_cast<int>(std::ceil(2.0 * reach * reach / kTableStep)) + 2;
    kernel_table_.resize(static_cast<std::size_t>(entries));
    for (int i = 0; i < entries; ++i) {
      kernel_table_[static_cast<std::size_t>(i)] =
          static_cast<float>(std::exp(-(i * kTableStep) / (2.0 * sigma_cells * sigma_cells)));
    }
  }
  const double inv_step = 1.0 / kTableStep;
  const std::size_t last_entry = kernel_table_.size() - 1;
  for (int i = 0; i < count; ++i) {
    const double gx = (x_m[i] - origin_x_) / res, gy = (y_m[i] - origin_y_) / res;
    const int cx = static_cast<int>(std::floor(gx)), cy = static_cast<int>(std::floor(gy));
    for (int dy = -kernel_cells; dy <= kernel_cells; ++dy) {
      const int y = cy + dy;
      if (y < 0 || y >= padded_h_) continue;
      const double ey = y + 0.5 - gy;
      float* row = &base[static_cast<std::size_t>(y) * static_cast<std::size_t>(padded_w_)];
      for (int dx = -kernel_cells; dx <= kernel_cells; ++dx) {
        const int x = cx + dx;
        if (x < 0 || x >= padded_w_) continue;
        const double ex = x + 0.5 - gx;
        const std::size_t entry =
            std::min(last_entry, static_cast<std::size_t>((ex * ex + ey * ey) * inv_step + 0.5));
        const float v = kernel_table_[entry];
        if (v > row[x]) row[x] = v;
      }
    }
  }
  // Level l: max over the 2^l × 2^l cells starting at (x, y), from two level l-1 blocks per axis.
  for (int l = 1; l < options_.levels; ++l) {
    const int s = 1 << (l - 1);
    const std::vector<float>& prev = levels_[static_cast<std::size_t>(l - 1)];
    std::vector<float>& cur = levels_[static_cast<std::size_t>(l)];
    for (int y = 0; y < padded_h_; ++y) {
      for (int x = 0; x < padded_w_; ++x) {
        const auto get = [&](int xx, int yy) {
          if (xx >= padded_w_ || yy >= padded_h_) return 0.0f;
          return prev[static_cast<std::size_t>(yy) * static_cast<std::size_t>(padded_w_) +
                      static_cast<std::size_t>(xx)];
        };
        cur[static_cast<std::size_t>(y) * static_cast<std::size_t>(padded_w_) +
            static_cast<std::size_t>(x)] = std::max(std::max(get(x, y), get(x + s, y)),
                                                    std::max(get(x, y + s), get(x + s, y + s)));
      }
    }
  }
  has_reference_ = true;
  return Status::ok();
}

double BranchAndBoundMatcher::score(const double* x_m, const double* y_m, int count,
                                    const Pose2& pose) const {
  if (!has_reference_ || count <= 0) return 0.0;
  double sum = 0.0;
  const double inv = 1.0 / options_.resolution_m;
  for (int i = 0; i < count; ++i) {
    double wx, wy;
    pose.transformPoint(x_m[i], y_m[i], &wx, &wy);
    sum += at(0, static_cast<int>(std::floor((wx - origin_x_) * inv)),
              static_cast<int>(std::floor((wy - origin_y_) * inv)));
  }
  return sum / count;
}

double BranchAndBoundMatcher::boundOf(const Candidate& c, int level) const {
  const Rotated& r = rotated_[static_cast<std::size_t>(c.angle)];
  const int n = static_cast<int>(cells_x_.size() / rotated_.size());
  double sum = 0.0;
  const int* xs = &cells_x_[static_cast<std::size_t>(r.first)];
  const int* ys = &cells_y_[static_cast<std::size_t>(r.first)];
  for (int i = 0; i < n; ++i) sum += at(level, xs[i] + c.tx, ys[i] + c.ty);
  return sum;
}

bool BranchAndBoundMatcher::excludedLeaf(const Candidate& c, const Candidate& excluded) const {
  const double dx = c.tx - excluded.tx, dy = c.ty - excluded.ty;
  const double da = std::abs(c.angle - excluded.angle);
  return std::sqrt(dx * dx + dy * dy) <= exclusion_cells_ && da <= exclusion_steps_;
}

void BranchAndBoundMatcher::search(const Candidate& c, int level, int wt, double* best,
                                   Candidate* best_leaf, bool exclude, const Candidate& excluded,
                                   std::int64_t* scored) const {
  if (level == 0) {
    if (c.bound > *best && !(exclude && excludedLeaf(c, excluded))) {
      *best = c.bound;
      *best_leaf = c;
    }
    return;
  }
  const int s = 1 << (level - 1);
  Candidate children[4];
  int n = 0;
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      Candidate ch = c;
      ch.tx = c.tx + dx * s;
      ch.ty = c.ty + dy * s;
      if (ch.tx > wt || ch.ty > wt) continue;
      ch.bound = boundOf(ch, level - 1);
      ++*scored;
      children[n++] = ch;
    }
  }
  // Highest bound first (insertion sort of at most 4).
  for (int i = 1; i < n; ++i) {
    for (int j = i; j > 0 && children[j].bound > children[j - 1].bound; --j) {
      std::swap(children[j], children[j - 1]);
    }
  }
  for (int i = 0; i < n; ++i) {
    if (children[i].bound <= *best) break;
    search(children[i], level - 1, wt, best, best_leaf, exclude, excluded, scored);
  }
}

Result<BranchAndBoundResult> BranchAndBoundMatcher::match(const double* x_m, const double* y_m,
                                                          int count, const SearchWindow& window,
                                                          double min_score) const {
  if (!has_reference_) {
    return Status(StatusCode::kFailedPrecondition, "branch and bound: no reference set");
  }
  if (count <= 0) return invalidArgument("branch and bound: no query points");
  if (!window.center.isFinite() || !(window.half_width_m >= 0.0) ||
      !(window.half_angle_rad >= 0.0) || window.half_angle_rad > M_PI + 1e-9) {
    return invalidArgument("branch and bound: bad search window");
  }
  const double res = options_.resolution_m, inv = 1.0 / res;
  double max_range = res;
  for (int i = 0; i < count; ++i) max_range = std::max(max_range, std::hypot(x_m[i], y_m[i]));
  const double step =
      std::max(options_.min_angle_step_rad,
               std::acos(std::max(-1.0, 1.0 - res * res / (2.0 * max_range * max_range))));
  const int na = static_cast<int>(std::ceil(window.half_angle_rad / step - 1e-9));
  const int wt = static_cast<int>(std::ceil(window.half_width_m / res - 1e-9));
  const int angles = 2 * na + 1;
  rotated_.resize(static_cast<std::size_t>(angles));
  cells_x_.resize(static_cast<std::size_t>(angles) * static_cast<std::size_t>(count));
  cells_y_.resize(cells_x_.size());
  for (int a = 0; a < angles; ++a) {
    Rotated& r = rotated_[static_cast<std::size_t>(a)];
    r.theta_rad = window.center.theta_rad + (a - na) * step;
    r.first = a * count;
    const double c = std::cos(r.theta_rad), s = std::sin(r.theta_rad);
    for (int i = 0; i < count; ++i) {
      const double wx = window.center.x_m + c * x_m[i] - s * y_m[i];
      const double wy = window.center.y_m + s * x_m[i] + c * y_m[i];
      cells_x_[static_cast<std::size_t>(r.first + i)] =
          static_cast<int>(std::floor((wx - origin_x_) * inv));
      cells_y_[static_cast<std::size_t>(r.first + i)] =
          static_cast<int>(std::floor((wy - origin_y_) * inv));
    }
  }
  const int top = options_.levels - 1;
  const int block = 1 << top;
  BranchAndBoundResult result;
  top_.clear();
  for (int a = 0; a < angles; ++a) {
    for (int ty = -wt; ty <= wt; ty += block) {
      for (int tx = -wt; tx <= wt; tx += block) {
        Candidate c;
        c.angle = a;
        c.tx = tx;
        c.ty = ty;
        c.bound = boundOf(c, top);
        ++result.nodes_scored;
        top_.push_back(c);
      }
    }
  }
  std::sort(top_.begin(), top_.end(),
            [](const Candidate& a, const Candidate& b) { return a.bound > b.bound; });
  const auto run = [&](double floor_sum, bool exclude, const Candidate& excluded, Candidate* leaf) {
    double best = floor_sum;
    for (const Candidate& c : top_) {
      if (c.bound <= best) break;
      search(c, top, wt, &best, leaf, exclude, excluded, &result.nodes_scored);
    }
    return best;
  };
  const auto poseOf = [&](const Candidate& c) {
    return Pose2{window.center.x_m + c.tx * res, window.center.y_m + c.ty * res,
                 normalizeAngle(rotated_[static_cast<std::size_t>(c.angle)].theta_rad)};
  };
  Candidate best_leaf;
  const double best_sum = run(std::max(0.0, min_score) * count, false, best_leaf, &best_leaf);
  if (best_sum > std::max(0.0, min_score) * count) {
    result.found = true;
    result.score = best_sum / count;
    result.T_reference_query = poseOf(best_leaf);
    result.on_border = std::abs(best_leaf.tx) >= wt || std::abs(best_leaf.ty) >= wt ||
                       ((best_leaf.angle == 0 || best_leaf.angle == angles - 1) && na > 0);
    exclusion_cells_ = options_.exclusion_m * inv;
    exclusion_steps_ = options_.exclusion_rad / step;
    Candidate runner_leaf;
    const double floor_sum = options_.runner_up_floor * best_sum;
    const double runner_sum = run(floor_sum, true, best_leaf, &runner_leaf);
    if (runner_sum > floor_sum) {
      result.runner_up_score = runner_sum / count;
      result.runner_up_pose = poseOf(runner_leaf);
    }
  }
  // Chance: a deterministic low-discrepancy sequence of poses over the window.
  if (options_.chance_samples > 0) {
    double sum = 0.0, sum_sq = 0.0;
    const int n = options_.chance_samples;
    const double chance_m = std::max(window.half_width_m, options_.chance_min_m);
    const double chance_rad = std::max(window.half_angle_rad, options_.chance_min_rad);
    for (int k = 0; k < n; ++k) {
      const double u = std::fmod(0.5 + k * 0.6180339887498949, 1.0);
      const double v = std::fmod(0.5 + k * 0.7548776662466927, 1.0);
      const double w = std::fmod(0.5 + k * 0.5698402909980532, 1.0);
      const Pose2 p{window.center.x_m + (2.0 * u - 1.0) * chance_m,
                    window.center.y_m + (2.0 * v - 1.0) * chance_m,
                    normalizeAngle(window.center.theta_rad + (2.0 * w - 1.0) * chance_rad)};
      const double sc = score(x_m, y_m, count, p);
      sum += sc;
      sum_sq += sc * sc;
    }
    result.chance_mean = sum / n;
    result.chance_sigma =
        std::sqrt(std::max(0.0, sum_sq / n - result.chance_mean * result.chance_mean));
  }
  return result;
}

}  // namespace deltamap::core
