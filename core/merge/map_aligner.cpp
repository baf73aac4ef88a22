#include "core/merge/map_aligner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "core/merge/hough_spectrum.h"

namespace deltamap::core {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr std::uint8_t kFreeCell = static_cast<std::uint8_t>(CellState::kFree);
constexpr std::uint8_t kOccupiedCell = static_cast<std::uint8_t>(CellState::kOccupied);
constexpr int kMaxRefinementPoints = 20000;
constexpr int kMaxCoarseRefinementPoints = 1500;
constexpr int kPolishedCandidates = 3;

// Grid-to-grid transform in cell units: a = R(psi) (p - centre_b) + m, where p is a continuous
// cell coordinate of the second grid and a one of the first grid.
struct CellTransform {
  double psi = 0.0;
  double mx = 0.0, my = 0.0;
};

struct Candidate {
  CellTransform t;
  double spectrum_correlation = 0.0;
  double field_score = 0.0;
  std::int64_t agree = 0, disagree = 0;
  double occupied_agreement = 0.0;
  std::int64_t wall_hits = 0;
  double score = 0.0;
};

bool knownCell(std::uint8_t v) { return v == kFreeCell || v == kOccupiedCell; }

Status checkGrid(const TriStateGrid& g, const char* name) {
  if (g.geometry.cellCount() <= 0) return invalidArgument(std::string(name) + ": empty geometry");
  if (static_cast<std::int64_t>(g.cells.size()) != g.geometry.cellCount()) {
    return invalidArgument(std::string(name) + ": " + std::to_string(g.cells.size()) +
                           " cells, geometry says " + std::to_string(g.geometry.cellCount()));
  }
  return Status::ok();
}

// Bounding window of the known cells (empty when none).
CellWindow knownWindow(const TriStateGrid& g) {
  const int w = g.geometry.width(), h = g.geometry.height();
  CellWindow win{w, h, 0, 0};
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* row = g.cells.data() + static_cast<std::int64_t>(y) * w;
    for (int x = 0; x < w; ++x) {
      if (knownCell(row[x])) {
        win.x0 = std::min(win.x0, x);
        win.x1 = std::max(win.x1, x + 1);
        win.y0 = std::min(win.y0, y);
        win.y1 = std::max(win.y1, y + 1);
      }
    }
  }
  if (win.empty()) return {0, 0, 0, 0};
  return win;
}

double wrapAngle(double a) { return normalizeAngle(a); }

// Agreement counts of the second grid's known cells in `window_b`, mapped by `t`, against the
// first grid (nearest neighbour: the first-grid cell containing the mapped cell centre).
void countAgreement(const TriStateGrid& a, const TriStateGrid& b, const CellWindow& window_b,
                    double cbx, double cby, const CellTransform& t, std::int64_t* agree,
                    std::int64_t* disagree) {
  const double c = std::cos(t.psi), s = std::sin(t.psi);
  const int wa = a.geometry.width(), ha = a.geometry.height(), wb = b.geometry.width();
  std::int64_t ag = 0, dis = 0;
  for (int y = window_b.y0; y < window_b.y1; ++y) {
    const std::uint8_t* row = b.cells.data() + static_cast<std::int64_t>(y) * wb;
    const double py = y + 0.5 - cby;
    double px = window_b.x0 + 0.5 - cbx;
    double ax = c * px - s * py + t.mx;
    double ay = s * px + c * py + t.my;
    for (int x = window_b.x0; x < window_b.x1; ++x, ax += c, ay += s) {
      const std::uint8_t vb = row[x];
      if (!knownCell(vb)) continue;
      if (ax < 0.0 || ay < 0.0) continue;
      const int ix = static_cast<int>(ax), iy = static_cast<int>(ay);
      if (ix >= wa || iy >= ha) continue;
      const std::uint8_t va = a.cells[static_cast<std::int64_t>(iy) * wa + ix];
      if (!knownCell(va)) continue;
      if (va == vb) {
        ++ag;
      } else {
        ++dis;
      }
    }
  }
  *agree = ag;
  *disagree = dis;
}

// Bilinear sample of a CV_32F image at continuous pixel-centre coordinates (0 outside).
float sampleBilinear(const cv::Mat& img, double x, double y) {
  const double fx = x - 0.5, fy = y - 0.5;
  if (fx < 0.0 || fy < 0.0) return 0.0f;
  const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
  if (x0 + 1 >= img.cols || y0 + 1 >= img.rows) return 0.0f;
  const float ax = static_cast<float>(fx - x0), ay = static_cast<float>(fy - y0);
  const float* r0 = img.ptr<float>(y0);
  const float* r1 = img.ptr<float>(y0 + 1);
  const float top = r0[x0] + ax * (r0[x0 + 1] - r0[x0]);
  const float bottom = r1[x0] + ax * (r1[x0 + 1] - r1[x0]);
  return top + ay * (bottom - top);
}

// Scene data shared by every candidate of one alignment.
struct Scene {
  const TriStateGrid* a = nullptr;
  const TriStateGrid* b = nullptr;
  CellWindow window_b;          // known cells of b
  double cbx = 0.0, cby = 0.0;  // centre of window_b (cells)
  CellWindow region_a;          // part of a searched
  cv::Mat field;                // likelihood field of a's occupied cells over region_a
  cv::Mat distance;             // distance (cells) to a's nearest occupied cell over region_a
  std::vector<std::uint8_t> structure_b;  // per window_b cell: 1 = occupied structure cell
  std::vector<cv::Point2f> occupied_b;    // structure cell centres of b minus centre (subsampled)
  std::vector<cv::Point2f> occupied_b_coarse;  // a sparser subsample for the first refinement
  bool local = false;
  CellTransform prior;
  double radius_cells = 0.0;
  double angle_rad = 0.0;
};

bool insidePrior(const Scene& sc, const CellTransform& t) {
  if (!sc.local) return true;
  if (std::abs(wrapAngle(t.psi - sc.prior.psi)) > sc.angle_rad + 1e-12) return false;
  return std::hypot(t.mx - sc.prior.mx, t.my - sc.prior.my) <= sc.radius_cells + 1e-9;
}

double fieldScore(const Scene& sc, const std::vector<cv::Point2f>& points, const CellTransform& t) {
  const double c = std::cos(t.psi), s = std::sin(t.psi);
  const double ox = t.mx - sc.region_a.x0, oy = t.my - sc.region_a.y0;
  double sum = 0.0;
  for (const cv::Point2f& p : points) {
    sum += sampleBilinear(sc.field, c * p.x - s * p.y + ox, s * p.x + c * p.y + oy);
  }
  return points.empty() ? 0.0 : sum / static_cast<double>(points.size());
}

// Wall agreement above chance, in the spirit of Cohen's kappa: p1 is the fraction of the
// second map's structure cells (landing on known first-map cells) within kWallToleranceCells of
// a first-map occupied cell, p0 the same fraction over all known cells of the overlap (what a
// random placement would score); returns (p1 − p0) / (1 − p0), 0 without overlap. Also counts
// the acceptance index's agree / disagree cells over the same overlap.
double occupiedAgreement(const Scene& sc, const CellTransform& t, std::int64_t* agree,
                         std::int64_t* disagree, std::int64_t* wall_hits) {
  constexpr float kWallToleranceCells = 1.0f;
  const double c = std::cos(t.psi), s = std::sin(t.psi);
  const TriStateGrid& a = *sc.a;
  const TriStateGrid& b = *sc.b;
  const int wa = a.geometry.width(), ha = a.geometry.height(), wb = b.geometry.width();
  std::int64_t counts[2][2] = {{0, 0}, {0, 0}};  // [b occupied][near a wall]
  std::int64_t same = 0, different = 0;
  for (int y = sc.window_b.y0; y < sc.window_b.y1; ++y) {
    const std::uint8_t* row = b.cells.data() + static_cast<std::int64_t>(y) * wb;
    const double py = y + 0.5 - sc.cby;
    const double px0 = sc.window_b.x0 + 0.5 - sc.cbx;
    double ax = c * px0 - s * py + t.mx;
    double ay = s * px0 + c * py + t.my;
    for (int x = sc.window_b.x0; x < sc.window_b.x1; ++x, ax += c, ay += s) {
      const std::uint8_t vb = row[x];
      if (!knownCell(vb) || ax < 0.0 || ay < 0.0) continue;
      const int ix = static_cast<int>(ax), iy = static_cast<int>(ay);
      if (ix >= wa || iy >= ha) continue;
      const std::uint8_t va = a.cells[static_cast<std::int64_t>(iy) * wa + ix];
      if (!knownCell(va)) continue;
      if (va == vb) {
        ++same;
      } else {
        ++different;
      }
      const int rx = ix - sc.region_a.x0, ry = iy - sc.region_a.y0;
      if (rx < 0 || ry < 0 || rx >= sc.distance.cols || ry >= sc.distance.rows) continue;
      const bool near_wall = sc.distance.at<float>(ry, rx) <= kWallToleranceCells;
      const bool structure =
          sc.structure_b[static_cast<std::size_t>(y - sc.window_b.y0) * sc.window_b.width() +
                         (x - sc.window_b.x0)] != 0;
      ++counts[structure][near_wall];
    }
  }
  *agree = same;
  *disagree = different;
  *wall_hits = counts[1][1];
  const std::int64_t occupied = counts[1][0] + counts[1][1];
  const std::int64_t all = occupied + counts[0][0] + counts[0][1];
  if (occupied == 0 || all == 0) return 0.0;
  const double p1 = static_cast<double>(counts[1][1]) / static_cast<double>(occupied);
  const double p0 = static_cast<double>(counts[1][1] + counts[0][1]) / static_cast<double>(all);
  if (p0 >= 1.0) return 0.0;
  return (p1 - p0) / (1.0 - p0);
}

// Hill climbing on the likelihood field from a start transform: a sweep of ±1° first (the
// spectrum's bins are coarse), then coordinate moves with halving steps.
CellTransform refine(const Scene& sc, const std::vector<cv::Point2f>& points,
                     const MapAlignerOptions& opt, CellTransform t, double sweep_deg,
                     double first_rotation_step_deg, double first_translation_step_cells,
                     double* score_out) {
  auto evaluate = [&](const CellTransform& x) { return fieldScore(sc, points, x); };
  double best = evaluate(t);
  const double sweep_step = first_rotation_step_deg * kDegToRad;
  const int sweep_n = static_cast<int>(std::ceil(sweep_deg / first_rotation_step_deg));
  const CellTransform start = t;
  for (int i = -sweep_n; i <= sweep_n; ++i) {
    CellTransform c = start;
    c.psi = start.psi + i * sweep_step;
    if (i == 0 || !insidePrior(sc, c)) continue;
    const double v = evaluate(c);
    if (v > best) {
      best = v;
      t = c;
    }
  }
  double rot_step = sweep_step;
  double trans_step = first_translation_step_cells;
  int iterations = 0;
  while (iterations < opt.refine_iterations && trans_step >= 1.0 / 32.0) {
    ++iterations;
    const CellTransform moves[6] = {
        {t.psi + rot_step, t.mx, t.my},   {t.psi - rot_step, t.mx, t.my},
        {t.psi, t.mx + trans_step, t.my}, {t.psi, t.mx - trans_step, t.my},
        {t.psi, t.mx, t.my + trans_step}, {t.psi, t.mx, t.my - trans_step}};
    double move_best = best;
    int move_index = -1;
    for (int i = 0; i < 6; ++i) {
      if (!insidePrior(sc, moves[i])) continue;
      const double v = evaluate(moves[i]);
      if (v > move_best) {
        move_best = v;
        move_index = i;
      }
    }
    if (move_index >= 0) {
      t = moves[move_index];
      best = move_best;
    } else {
      rot_step *= 0.5;
      trans_step *= 0.5;
    }
  }
  *score_out = best;
  return t;
}

// Renders the occupied cells of b, rotated by psi about its window centre, into a square
// canvas of side `side` centred on the canvas centre (nearest neighbour, inverse mapping).
void renderRotated(const Scene& sc, double psi, int side, cv::Mat* canvas) {
  canvas->create(side, side, CV_32F);
  canvas->setTo(0.0f);
  const double c = std::cos(psi), s = std::sin(psi);
  const double cc = 0.5 * side;
  const TriStateGrid& b = *sc.b;
  const int wb = b.geometry.width();
  const CellWindow& w = sc.window_b;
  for (int v = 0; v < side; ++v) {
    float* row = canvas->ptr<float>(v);
    const double qy = v + 0.5 - cc;
    double qx = 0.5 - cc;
    // p = R(-psi) q + centre.
    double px = c * qx + s * qy + sc.cbx;
    double py = -s * qx + c * qy + sc.cby;
    for (int u = 0; u < side; ++u, px += c, py -= s) {
      if (px < w.x0 || py < w.y0) continue;
      const int ix = static_cast<int>(px), iy = static_cast<int>(py);
      if (ix >= w.x1 || iy >= w.y1) continue;
      if (b.cells[static_cast<std::int64_t>(iy) * wb + ix] == kOccupiedCell) row[u] = 1.0f;
    }
  }
}

// Parabolic sub-cell offset of a peak from its two neighbours.
double parabolicOffset(double left, double mid, double right) {
  if (left < -1e30 || right < -1e30) return 0.0;  // a neighbour was suppressed
  const double denom = left - 2.0 * mid + right;
  if (denom >= 0.0) return 0.0;
  return std::clamp(0.5 * (left - right) / denom, -0.5, 0.5);
}

Pose2 toWorld(const Scene& sc, const CellTransform& t) {
  const double res = sc.a->geometry.resolution();
  const double c = std::cos(t.psi), s = std::sin(t.psi);
  // a = R p + (m - R centre_b), in cells; scale to metres.
  const Pose2 g{(t.mx - (c * sc.cbx - s * sc.cby)) * res, (t.my - (s * sc.cbx + c * sc.cby)) * res,
                wrapAngle(t.psi)};
  return sc.a->geometry.origin().compose(g).compose(sc.b->geometry.origin().inverse());
}

CellTransform fromWorld(const Scene& sc, const Pose2& T_first_second) {
  const double res = sc.a->geometry.resolution();
  const Pose2 g =
      sc.a->geometry.origin().inverse().compose(T_first_second).compose(sc.b->geometry.origin());
  CellTransform t;
  t.psi = g.theta_rad;
  const double c = std::cos(t.psi), s = std::sin(t.psi);
  t.mx = g.x_m / res + c * sc.cbx - s * sc.cby;
  t.my = g.y_m / res + s * sc.cbx + c * sc.cby;
  return t;
}

}  // namespace

Status MapAlignerOptions::validate() const {
  if (!(angle_resolution_deg >= 0.05 && angle_resolution_deg <= 10.0)) {
    return invalidArgument("MapAligner: angle_resolution_deg must be in [0.05, 10]");
  }
  if (max_rotation_hypotheses < 1 || max_rotation_hypotheses > 64) {
    return invalidArgument("MapAligner: max_rotation_hypotheses must be in [1, 64]");
  }
  if (translation_peaks < 1 || translation_peaks > 32) {
    return invalidArgument("MapAligner: translation_peaks must be in [1, 32]");
  }
  if (!(field_sigma_cells > 0.1 && field_sigma_cells <= 20.0)) {
    return invalidArgument("MapAligner: field_sigma_cells must be in (0.1, 20]");
  }
  if (refine_iterations < 0 || refine_iterations > 10000) {
    return invalidArgument("MapAligner: refine_iterations must be in [0, 10000]");
  }
  if (!(refine_rotation_step_deg > 0.0 && refine_rotation_step_deg <= 1.0)) {
    return invalidArgument("MapAligner: refine_rotation_step_deg must be in (0, 1]");
  }
  if (!(refine_translation_step_cells > 0.0 && refine_translation_step_cells <= 4.0)) {
    return invalidArgument("MapAligner: refine_translation_step_cells must be in (0, 4]");
  }
  if (!(disagreement_weight >= 0.0 && disagreement_weight <= 1000.0)) {
    return invalidArgument("MapAligner: disagreement_weight must be in [0, 1000]");
  }
  if (!(min_acceptance >= 0.0 && min_acceptance <= 1.0)) {
    return invalidArgument("MapAligner: min_acceptance must be in [0, 1]");
  }
  if (!(min_occupied_agreement >= 0.0 && min_occupied_agreement <= 1.0)) {
    return invalidArgument("MapAligner: min_occupied_agreement must be in [0, 1]");
  }
  if (max_correlation_cells < 1024) {
    return invalidArgument("MapAligner: max_correlation_cells must be >= 1024");
  }
  if (min_wall_cells < 0) return invalidArgument("MapAligner: min_wall_cells must be >= 0");
  if (min_overlap_cells < 0) return invalidArgument("MapAligner: min_overlap_cells must be >= 0");
  if (!(max_ambiguity_ratio > 0.0) || std::isnan(max_ambiguity_ratio)) {
    return invalidArgument("MapAligner: max_ambiguity_ratio must be > 0");
  }
  return Status::ok();
}

MapAligner::MapAligner(const MapAlignerOptions& options) : options_(options) {}

Result<AlignmentResult> MapAligner::align(const TriStateGrid& map,
                                          const TriStateGrid& second) const {
  return run(map, second, nullptr);
}

Result<AlignmentResult> MapAligner::alignLocal(const TriStateGrid& map, const TriStateGrid& second,
                                               const AlignmentPrior& prior) const {
  if (!prior.T_first_second.isFinite()) return invalidArgument("MapAligner: prior not finite");
  if (!(prior.search_radius_m >= 0.0) || !std::isfinite(prior.search_radius_m)) {
    return invalidArgument("MapAligner: search_radius_m must be finite and >= 0");
  }
  if (!(prior.search_angle_rad >= 0.0 && prior.search_angle_rad <= kPi)) {
    return invalidArgument("MapAligner: search_angle_rad must be in [0, pi]");
  }
  if (!(prior.prior_margin >= 0.0 && prior.prior_margin <= 10.0)) {
    return invalidArgument("MapAligner: prior_margin must be in [0, 10]");
  }
  return run(map, second, &prior);
}

Result<AlignmentResult> MapAligner::run(const TriStateGrid& map, const TriStateGrid& second,
                                        const AlignmentPrior* prior) const {
  const MapAlignerOptions& opt = options_;
  if (Status st = opt.validate(); !st) return st;
  if (Status st = checkGrid(map, "first map"); !st) return st;
  if (Status st = checkGrid(second, "second map"); !st) return st;
  const double res = map.geometry.resolution();
  if (std::abs(res - second.geometry.resolution()) > 1e-9 * res) {
    return invalidArgument("MapAligner: resolution mismatch: first map " + std::to_string(res) +
                           " m, second map " + std::to_string(second.geometry.resolution()) +
                           " m (resample one of them first)");
  }

  Scene sc;
  sc.a = &map;
  sc.b = &second;
  sc.window_b = knownWindow(second);
  if (sc.window_b.empty()) {
    return Status(StatusCode::kFailedPrecondition, "MapAligner: second map has no known cell");
  }
  sc.cbx = 0.5 * (sc.window_b.x0 + sc.window_b.x1);
  sc.cby = 0.5 * (sc.window_b.y0 + sc.window_b.y1);
  const double half_diagonal_b = 0.5 * std::hypot(sc.window_b.width(), sc.window_b.height());

  if (prior != nullptr) {
    sc.local = true;
    sc.prior = fromWorld(sc, prior->T_first_second);
    sc.radius_cells = prior->search_radius_m / res;
    sc.angle_rad = prior->search_angle_rad;
    const double reach = half_diagonal_b + sc.radius_cells + 2.0;
    sc.region_a = {
        std::max(0, static_cast<int>(std::floor(sc.prior.mx - reach))),
        std::max(0, static_cast<int>(std::floor(sc.prior.my - reach))),
        std::min(map.geometry.width(), static_cast<int>(std::ceil(sc.prior.mx + reach))),
        std::min(map.geometry.height(), static_cast<int>(std::ceil(sc.prior.my + reach)))};
  } else {
    sc.region_a = knownWindow(map);
  }
  AlignmentResult result;
  if (sc.region_a.empty()) {
    if (prior == nullptr) {
      return Status(StatusCode::kFailedPrecondition, "MapAligner: first map has no known cell");
    }
    result.reason = "refused: the prior places the second map outside the first map";
    return result;
  }

  const int bins = std::max(4, static_cast<int>(std::lround(180.0 / opt.angle_resolution_deg)));
  std::vector<std::pair<double, double>> rotations;  // (psi, spectrum correlation)
  const double bin_rad = kPi / bins;
  if (prior != nullptr && sc.angle_rad <= 3.0 * bin_rad) {
    // A search this narrow is the refinement's job: the spectra (the costliest part on solid
    // maps) could only re-propose the prior's rotation. Its spectrum correlation is not computed.
    rotations.emplace_back(wrapAngle(sc.prior.psi), 0.0);
  } else {
    Result<HoughSpectrum> spectrum_b = HoughSpectrum::compute(second, sc.window_b, bins);
    if (!spectrum_b) {
      return Status(spectrum_b.status().code(), "second map: " + spectrum_b.status().message());
    }
    Result<HoughSpectrum> spectrum_a = HoughSpectrum::compute(map, sc.region_a, bins);
    if (!spectrum_a) {
      if (prior != nullptr && spectrum_a.status().code() == StatusCode::kFailedPrecondition) {
        result.reason = "refused: no occupied cell of the first map within the search region";
        return result;
      }
      return Status(spectrum_a.status().code(), "first map: " + spectrum_a.status().message());
    }

    // Rotation hypotheses from the spectrum correlation (HS_a(θ) = HS_b(θ − ψ)).
    std::vector<double> cc = circularCrossCorrelation(spectrum_b->values(), spectrum_a->values());
    double norm_a = 0.0, norm_b = 0.0;
    for (double v : spectrum_a->values()) norm_a += v * v;
    for (double v : spectrum_b->values()) norm_b += v * v;
    const double cc_norm = std::sqrt(norm_a * norm_b);
    for (double& v : cc) v /= cc_norm;
    auto addRotation = [&](double psi, double corr) {
      psi = wrapAngle(psi);
      for (const auto& r : rotations) {
        if (std::abs(wrapAngle(r.first - psi)) < 0.5 * bin_rad) return;
      }
      rotations.emplace_back(psi, corr);
    };
    const std::vector<CircularPeak> peaks = circularLocalMaxima(cc, 0);
    if (prior == nullptr) {
      int kept = 0;
      for (const CircularPeak& p : peaks) {
        if (kept >= opt.max_rotation_hypotheses) break;
        const double psi = p.position * bin_rad;
        addRotation(psi, p.value);
        addRotation(psi + kPi, p.value);
        ++kept;
      }
    } else {
      const double k_prior = std::fmod(sc.prior.psi + 2.0 * kPi, kPi) / bin_rad;
      const int n = static_cast<int>(cc.size());
      const double prior_corr = cc[static_cast<int>(std::lround(k_prior)) % n];
      addRotation(sc.prior.psi, prior_corr);
      int kept = 1;
      for (const CircularPeak& p : peaks) {
        if (kept >= opt.max_rotation_hypotheses) break;
        for (int turn = 0; turn < 2; ++turn) {
          const double psi = p.position * bin_rad + turn * kPi;
          if (std::abs(wrapAngle(psi - sc.prior.psi)) <= sc.angle_rad) {
            addRotation(psi, p.value);
            ++kept;
          }
        }
      }
    }
  }

  // Likelihood field of the first map's occupied cells over the region.
  const int wr = sc.region_a.width(), hr = sc.region_a.height();
  {
    cv::Mat not_occupied(hr, wr, CV_8U);
    for (int y = 0; y < hr; ++y) {
      const std::uint8_t* src =
          map.cells.data() + static_cast<std::int64_t>(y + sc.region_a.y0) * map.geometry.width() +
          sc.region_a.x0;
      std::uint8_t* dst = not_occupied.ptr<std::uint8_t>(y);
      for (int x = 0; x < wr; ++x) dst[x] = src[x] == kOccupiedCell ? 0 : 255;
    }
    cv::distanceTransform(not_occupied, sc.distance, cv::DIST_L2, cv::DIST_MASK_5);
    const float k = static_cast<float>(-0.5 / (opt.field_sigma_cells * opt.field_sigma_cells));
    cv::Mat distance;
    cv::multiply(sc.distance, sc.distance, distance);
    distance *= k;
    cv::exp(distance, sc.field);
  }

  // Structure cells of the second map: occupied cells with an occupied 8-neighbour. Isolated
  // occupied cells are mostly sensor speckle; when there is enough structure only it is used
  // for refinement and for the wall agreement.
  {
    const int wb = second.geometry.width();
    const CellWindow& w = sc.window_b;
    auto occupiedAt = [&](int x, int y) {
      return x >= w.x0 && y >= w.y0 && x < w.x1 && y < w.y1 &&
             second.cells[static_cast<std::int64_t>(y) * wb + x] == kOccupiedCell;
    };
    sc.structure_b.assign(static_cast<std::size_t>(w.width()) * w.height(), 0);
    std::int64_t occupied = 0, structure = 0;
    for (int y = w.y0; y < w.y1; ++y) {
      for (int x = w.x0; x < w.x1; ++x) {
        if (!occupiedAt(x, y)) continue;
        ++occupied;
        bool neighbour = false;
        for (int dy = -1; dy <= 1 && !neighbour; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            if ((dx != 0 || dy != 0) && occupiedAt(x + dx, y + dy)) {
              neighbour = true;
              break;
            }
          }
        }
        if (neighbour) {
          sc.structure_b[static_cast<std::size_t>(y - w.y0) * w.width() + (x - w.x0)] = 1;
          ++structure;
        }
      }
    }
    constexpr std::int64_t kMinStructureCells = 20;
    const bool use_structure = structure >= kMinStructureCells;
    if (!use_structure) {
      for (int y = w.y0; y < w.y1; ++y) {
        for (int x = w.x0; x < w.x1; ++x) {
          if (occupiedAt(x, y)) {
            sc.structure_b[static_cast<std::size_t>(y - w.y0) * w.width() + (x - w.x0)] = 1;
          }
        }
      }
    }
    const std::int64_t total = use_structure ? structure : occupied;
    // Their centres relative to the window centre (subsampled for refinement).
    const std::int64_t stride = std::max<std::int64_t>(1, total / kMaxRefinementPoints + 1);
    const std::int64_t coarse_stride =
        std::max<std::int64_t>(1, total / kMaxCoarseRefinementPoints + 1);
    std::int64_t i = 0;
    for (int y = w.y0; y < w.y1; ++y) {
      for (int x = w.x0; x < w.x1; ++x) {
        if (!sc.structure_b[static_cast<std::size_t>(y - w.y0) * w.width() + (x - w.x0)]) continue;
        const cv::Point2f p(static_cast<float>(x + 0.5 - sc.cbx),
                            static_cast<float>(y + 0.5 - sc.cby));
        if (i % stride == 0) sc.occupied_b.push_back(p);
        if (i % coarse_stride == 0) sc.occupied_b_coarse.push_back(p);
        ++i;
      }
    }
  }

  // Translation search. A small local search region correlates directly over the shifts
  // (bounded work); otherwise by FFT over the whole region.
  std::vector<Candidate> candidates;
  const int side = static_cast<int>(std::ceil(2.0 * half_diagonal_b)) + 2;
  const int pw = cv::getOptimalDFTSize(wr + side - 1);
  const int ph = cv::getOptimalDFTSize(hr + side - 1);
  const int reach = static_cast<int>(std::ceil(sc.radius_cells));
  const double direct_cost =
      static_cast<double>(sc.occupied_b.size()) * (2 * reach + 1) * (2 * reach + 1);
  const double fft_cost = 4.0 * pw * ph * std::log2(static_cast<double>(pw) * ph);
  const bool direct = sc.local && direct_cost < fft_cost;
  if (!direct && static_cast<std::int64_t>(pw) * ph > opt.max_correlation_cells) {
    return Status(StatusCode::kOutOfRange, "MapAligner: correlation of " + std::to_string(pw) +
                                               "x" + std::to_string(ph) +
                                               " cells exceeds max_correlation_cells " +
                                               std::to_string(opt.max_correlation_cells) +
                                               " (align a smaller window or give a prior)");
  }
  if (direct) {
    const int n = 2 * reach + 1;
    cv::Mat correlation(n, n, CV_32F);
    std::vector<cv::Point> pixels(sc.occupied_b.size());
    for (const auto& [psi, corr] : rotations) {
      const double c = std::cos(psi), s = std::sin(psi);
      for (std::size_t i = 0; i < pixels.size(); ++i) {
        const cv::Point2f& p = sc.occupied_b[i];
        pixels[i] = {
            static_cast<int>(std::floor(c * p.x - s * p.y + sc.prior.mx - sc.region_a.x0)),
            static_cast<int>(std::floor(s * p.x + c * p.y + sc.prior.my - sc.region_a.y0))};
      }
      correlation.setTo(0.0f);
      for (const cv::Point& px : pixels) {
        const int dx_lo = std::max(-reach, -px.x), dx_hi = std::min(reach, wr - 1 - px.x);
        if (dx_lo > dx_hi) continue;
        for (int dy = -reach; dy <= reach; ++dy) {
          const int row = px.y + dy;
          if (row < 0 || row >= hr) continue;
          const float* f = sc.field.ptr<float>(row) + px.x;
          float* out = correlation.ptr<float>(dy + reach) + reach;
          for (int dx = dx_lo; dx <= dx_hi; ++dx) out[dx] += f[dx];
        }
      }
      for (int dy = -reach; dy <= reach; ++dy) {
        for (int dx = -reach; dx <= reach; ++dx) {
          if (std::hypot(dx, dy) > sc.radius_cells) {
            correlation.at<float>(dy + reach, dx + reach) = -std::numeric_limits<float>::max();
          }
        }
      }
      auto at = [&](int dx, int dy) {
        if (std::abs(dx) > reach || std::abs(dy) > reach) return -std::numeric_limits<float>::max();
        return correlation.at<float>(dy + reach, dx + reach);
      };
      for (int k = 0; k < opt.translation_peaks; ++k) {
        double best_value = 0.0;
        cv::Point best_at;
        cv::minMaxLoc(correlation, nullptr, &best_value, nullptr, &best_at);
        if (!(best_value > 0.0)) break;
        const int dx = best_at.x - reach, dy = best_at.y - reach;
        const float best = static_cast<float>(best_value);
        Candidate cand;
        cand.t.psi = psi;
        cand.t.mx = sc.prior.mx + dx + parabolicOffset(at(dx - 1, dy), best, at(dx + 1, dy));
        cand.t.my = sc.prior.my + dy + parabolicOffset(at(dx, dy - 1), best, at(dx, dy + 1));
        cand.spectrum_correlation = corr;
        candidates.push_back(cand);
        for (int sy = std::max(-reach, dy - 3); sy <= std::min(reach, dy + 3); ++sy) {
          for (int sx = std::max(-reach, dx - 3); sx <= std::min(reach, dx + 3); ++sx) {
            correlation.at<float>(sy + reach, sx + reach) = -std::numeric_limits<float>::max();
          }
        }
      }
    }
  } else {
    // FFT of the field, padded so the correlation is linear (no wrap-around).
    cv::Mat padded_a = cv::Mat::zeros(ph, pw, CV_32F);
    sc.field.copyTo(padded_a(cv::Rect(0, 0, wr, hr)));
    cv::Mat spectrum_field;
    cv::dft(padded_a, spectrum_field, 0, hr);

    cv::Mat canvas, padded_b, spectrum_canvas, product, correlation;
    padded_b = cv::Mat::zeros(ph, pw, CV_32F);
    const double cc_side = 0.5 * side;
    // Local mode: shifts that move the second map's centre beyond the search radius are masked.
    cv::Mat search_mask;
    if (sc.local) {
      search_mask = cv::Mat::zeros(ph, pw, CV_8U);
      for (int row = 0; row < ph; ++row) {
        const int dy = row < hr ? row : row - ph;
        const double my = cc_side + dy + sc.region_a.y0;
        for (int col = 0; col < pw; ++col) {
          const int dx = col < wr ? col : col - pw;
          const double mx = cc_side + dx + sc.region_a.x0;
          if (std::hypot(mx - sc.prior.mx, my - sc.prior.my) > sc.radius_cells) {
            search_mask.at<std::uint8_t>(row, col) = 255;
          }
        }
      }
    }
    for (const auto& [psi, corr] : rotations) {
      renderRotated(sc, psi, side, &canvas);
      padded_b.setTo(0.0f);
      canvas.copyTo(padded_b(cv::Rect(0, 0, side, side)));
      cv::dft(padded_b, spectrum_canvas, 0, side);
      cv::mulSpectrums(spectrum_field, spectrum_canvas, product, 0, /*conjB=*/true);
      cv::idft(product, correlation, cv::DFT_REAL_OUTPUT);
      // Shift d in [-(side-1), wr-1] × [-(side-1), hr-1] lives at (d mod pw, d mod ph).
      auto at = [&](int dx, int dy) {
        return correlation.at<float>((dy + ph) % ph, (dx + pw) % pw);
      };
      auto centreOf = [&](double dx, double dy, double* mx, double* my) {
        *mx = cc_side + dx + sc.region_a.x0;
        *my = cc_side + dy + sc.region_a.y0;
      };
      // Pixels outside the search region (local mode) are masked once, below.
      if (!search_mask.empty()) correlation.setTo(-std::numeric_limits<float>::max(), search_mask);
      for (int k = 0; k < opt.translation_peaks; ++k) {
        double best_value = 0.0;
        cv::Point best_at;
        cv::minMaxLoc(correlation, nullptr, &best_value, nullptr, &best_at);
        if (!(best_value > 0.0)) break;
        const int dx = best_at.x < wr ? best_at.x : best_at.x - pw;
        const int dy = best_at.y < hr ? best_at.y : best_at.y - ph;
        const float best = static_cast<float>(best_value);
        const double ox = parabolicOffset(at(dx - 1, dy), best, at(dx + 1, dy));
        const double oy = parabolicOffset(at(dx, dy - 1), best, at(dx, dy + 1));
        Candidate cand;
        cand.t.psi = psi;
        centreOf(dx + ox, dy + oy, &cand.t.mx, &cand.t.my);
        cand.spectrum_correlation = corr;
        candidates.push_back(cand);
        for (int sy = -3; sy <= 3; ++sy) {
          for (int sx = -3; sx <= 3; ++sx) {
            correlation.at<float>((dy + sy + 2 * ph) % ph, (dx + sx + 2 * pw) % pw) =
                -std::numeric_limits<float>::max();
          }
        }
      }
    }
  }

  // Refine on a sparse subsample, score by agreement, polish the best few on every point,
  // drop duplicates, rank.
  // Ranking score: net agreement (agree − w · disagree) scaled by the wall agreement above
  // chance. Net agreement alone favours candidates that overlap more free space, which any
  // two warehouses share; the scale keeps the walls in charge.
  auto scoreCandidate = [&](Candidate* cand) {
    cand->occupied_agreement =
        occupiedAgreement(sc, cand->t, &cand->agree, &cand->disagree, &cand->wall_hits);
    const double net = static_cast<double>(cand->agree) -
                       opt.disagreement_weight * static_cast<double>(cand->disagree);
    cand->score = net * std::max(0.0, cand->occupied_agreement);
  };

  auto byScore = [](const Candidate& p, const Candidate& q) { return p.score > q.score; };
  for (Candidate& cand : candidates) {
    cand.t = refine(sc, sc.occupied_b_coarse, opt, cand.t, 1.0, opt.refine_rotation_step_deg,
                    opt.refine_translation_step_cells, &cand.field_score);
    scoreCandidate(&cand);
  }
  std::sort(candidates.begin(), candidates.end(), byScore);
  const int polished = std::min<int>(kPolishedCandidates, static_cast<int>(candidates.size()));
  for (int i = 0; i < polished; ++i) {
    Candidate& cand = candidates[i];
    cand.t = refine(sc, sc.occupied_b, opt, cand.t, 0.0, 0.5 * opt.refine_rotation_step_deg,
                    0.5 * opt.refine_translation_step_cells, &cand.field_score);
    scoreCandidate(&cand);
  }
  std::sort(candidates.begin(), candidates.end(), byScore);
  auto distinct = [&](const CellTransform& p, const CellTransform& q, double angle_rad,
                      double cells) {
    return std::abs(wrapAngle(p.psi - q.psi)) >= angle_rad ||
           std::hypot(p.mx - q.mx, p.my - q.my) >= cells;
  };
  // The prior as a candidate of its own, preferred unless clearly beaten.
  bool prior_kept = false;
  if (prior != nullptr && prior->prior_margin > 0.0) {
    Candidate at_prior;
    at_prior.t = sc.prior;
    scoreCandidate(&at_prior);
    const bool beaten =
        !candidates.empty() && distinct(candidates.front().t, at_prior.t, 0.5 * kDegToRad, 1.0) &&
        candidates.front().score > 0.0 &&
        candidates.front().score > (1.0 + prior->prior_margin) * std::max(0.0, at_prior.score);
    if (!beaten && at_prior.score > 0.0) {
      candidates.insert(candidates.begin(), at_prior);
      prior_kept = true;
    }
  }
  std::vector<Candidate> unique;
  for (const Candidate& cand : candidates) {
    bool duplicate = false;
    for (const Candidate& u : unique) {
      if (!distinct(cand.t, u.t, 0.5 * kDegToRad, 1.0)) {
        duplicate = true;
        break;
      }
    }
    if (!duplicate) unique.push_back(cand);
  }

  for (const Candidate& cand : unique) {
    Hypothesis h;
    const Pose2 T = toWorld(sc, cand.t);
    h.x_m = T.x_m;
    h.y_m = T.y_m;
    h.theta_rad = T.theta_rad;
    h.spectrum_correlation = cand.spectrum_correlation;
    h.overlap_cells = cand.agree + cand.disagree;
    h.acceptance = h.overlap_cells == 0
                       ? 0.0
                       : static_cast<double>(cand.agree) / static_cast<double>(h.overlap_cells);
    h.score = cand.score;
    h.occupied_agreement = cand.occupied_agreement;
    h.wall_cells = cand.wall_hits;
    result.hypotheses.push_back(h);
  }
  if (rotations.empty()) {
    result.reason = "refused: the Hough spectra give no rotation hypothesis (flat spectrum)";
    return result;
  }
  if (unique.empty()) {
    result.reason = "refused: no translation candidate (no occupied overlap in the search region)";
    return result;
  }
  const Hypothesis& best = result.hypotheses.front();
  result.x_m = best.x_m;
  result.y_m = best.y_m;
  result.theta_rad = best.theta_rad;
  result.acceptance = best.acceptance;
  result.overlap_cells = best.overlap_cells;
  result.occupied_agreement = best.occupied_agreement;

  const Candidate* rival = nullptr;
  for (std::size_t i = 1; i < unique.size() && !prior_kept; ++i) {
    if (distinct(unique[i].t, unique[0].t, 2.0 * kDegToRad, 3.0)) {
      rival = &unique[i];
      break;
    }
  }
  char buffer[256];
  if (best.overlap_cells < opt.min_overlap_cells) {
    std::snprintf(buffer, sizeof(buffer), "refused: overlap %lld cells < minimum %lld",
                  static_cast<long long>(best.overlap_cells),
                  static_cast<long long>(opt.min_overlap_cells));
  } else if (best.acceptance < opt.min_acceptance) {
    std::snprintf(buffer, sizeof(buffer), "refused: acceptance %.4f < minimum %.4f",
                  best.acceptance, opt.min_acceptance);
  } else if (best.wall_cells < opt.min_wall_cells) {
    std::snprintf(buffer, sizeof(buffer),
                  "refused: only %lld wall cells support the alignment < minimum %lld",
                  static_cast<long long>(best.wall_cells),
                  static_cast<long long>(opt.min_wall_cells));
  } else if (best.occupied_agreement < opt.min_occupied_agreement) {
    std::snprintf(buffer, sizeof(buffer),
                  "refused: occupied-cell agreement %.3f < minimum %.3f (acceptance %.4f)",
                  best.occupied_agreement, opt.min_occupied_agreement, best.acceptance);
  } else if (rival != nullptr && unique[0].score > 0.0 &&
             rival->score >= opt.max_ambiguity_ratio * unique[0].score) {
    std::snprintf(buffer, sizeof(buffer),
                  "refused: ambiguous, a distinct candidate scores %.3f of the best",
                  rival->score / unique[0].score);
  } else {
    std::snprintf(buffer, sizeof(buffer), "accepted: acceptance %.4f over %lld cells%s",
                  best.acceptance, static_cast<long long>(best.overlap_cells),
                  prior_kept ? " (at the prior)" : "");
    result.accepted = true;
  }
  result.reason = buffer;
  return result;
}

Result<TransformedAgreement> transformedAgreement(const TriStateGrid& map,
                                                  const TriStateGrid& second,
                                                  const Pose2& T_first_second) {
  if (Status st = checkGrid(map, "first map"); !st) return st;
  if (Status st = checkGrid(second, "second map"); !st) return st;
  const double res = map.geometry.resolution();
  if (std::abs(res - second.geometry.resolution()) > 1e-9 * res) {
    return invalidArgument("transformedAgreement: resolution mismatch");
  }
  if (!T_first_second.isFinite()) return invalidArgument("transformedAgreement: not finite");
  Scene sc;
  sc.a = &map;
  sc.b = &second;
  sc.window_b = second.geometry.fullWindow();
  const CellTransform t = fromWorld(sc, T_first_second);
  TransformedAgreement out;
  countAgreement(map, second, sc.window_b, 0.0, 0.0, t, &out.agree, &out.disagree);
  return out;
}

}  // namespace deltamap::core
