#include "core/merge/map_aligner.h"

#include <algorithm>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <utility>

#include "core/merge/hough_spectrum.h"

namespace deltamap::core {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr std::uint8_t kFreeCell = static_cast<std::uint8_t>(CellState::kFree);
constexpr std::uint8_t kOccupiedCell = static_cast<std::uint8_t>(CellState::kOccupied);
// Wall-like points of the second map used for the evidence and the final polish, and the
// sparser subsample that moves candidates through the pyramid.
constexpr std::size_t kMaxEvidencePoints = 30000;
constexpr std::size_t kMaxCoarsePoints = 500;
constexpr std::size_t kMaxRefinementPoints = 1500;
constexpr std::size_t kMaxPolishPoints = 8000;
// Candidates refined on the fine field, and of them those whose evidence is computed (the best
// by field score, distinct).
constexpr std::size_t kFineCandidates = 8;
constexpr std::size_t kScoredCandidates = 6;
// Known cells of the second map sampled for the chance level and the conflicts: every
// kSampleStride-th cell in x and y.
constexpr int kSampleStride = 2;
constexpr int kPolishedCandidates = 3;
// Coarse-field penalty where the first map is known free away from walls: a wall of the
// second map landing there counts against the placement.
constexpr float kFreePenalty = 0.3f;
constexpr float kWallToleranceCells = 1.0f;
// A local window this many coarse cells in radius (or less) is searched directly.
constexpr double kLocalCoarseReach = 5.0;
// The largest padded FFT of a global search at a level finer than coarse_factor (cells).
constexpr double kGlobalFftBudgetCells = 512.0 * 1024.0;
// Regions of the consistency test: kRegionBlocks² evidence blocks, at least kMinRegionBlocks of
// them holding evidence; a region contradicts a transform when its own z is below
// kContradictedZ.
constexpr int kRegionBlocks = 5;
constexpr int kMinRegionBlocks = 4;
constexpr double kContradictedZ = -2.0;

// Grid-to-grid transform in cell units: a = R(psi) (p - centre_b) + m, where p is a continuous
// cell coordinate of the second grid and a one of the first grid.
// With mirror, the second grid is reflected first (x − centre → centre − x): the hypothesis
// that its axes are flipped, which no rigid transform undoes.
struct CellTransform {
  double psi = 0.0;
  double mx = 0.0, my = 0.0;
  bool mirror = false;
};

// The linear part of a CellTransform: a = L (p − centre_b) + m.
struct Linear {
  double xx = 1.0, xy = 0.0, yx = 0.0, yy = 1.0;  // a.x = xx p.x + xy p.y, a.y = yx p.x + yy p.y
  explicit Linear(const CellTransform& t) {
    const double c = std::cos(t.psi), s = std::sin(t.psi), m = t.mirror ? -1.0 : 1.0;
    xx = m * c;
    xy = -s;
    yx = m * s;
    yy = c;
  }
};

// A wall-like cell of the second map (centre relative to its known window's centre) and its
// evidence block.
struct EvidencePoint {
  float x = 0.0f, y = 0.0f;
  int block = 0;
};

// A sampled known cell of the second map; free_clear: free with no occupied cell within 1.
struct Sample {
  float x = 0.0f, y = 0.0f;
  int block = 0;
  bool free_clear = false;
};

struct Evidence {
  double score = 0.0;    // Σ_blocks excess
  double z = 0.0;        // Σ e / √Σ e²
  int regions = 0;       // regions of the second map (5 × 5 blocks) holding evidence
  int contradicted = 0;  // of them, those whose own z is below kContradictedZ
  double kappa = 0.0;    // wall agreement above chance
  std::int64_t wall_hits = 0;
  std::int64_t agree = 0, disagree = 0;  // exact acceptance counts (when computed)
  bool has_acceptance = false;
};

struct Candidate {
  CellTransform t;
  double spectrum_correlation = 0.0;
  double coarse_value = 0.0;
  double field_score = 0.0;  // mean fine-field value of the refinement points
  Evidence ev;
  std::vector<float> blocks;  // per-block excess over chance (evidence)
  std::vector<float> raw;     // per-block hits minus conflicts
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
  const Linear l(t);
  const int wa = a.geometry.width(), ha = a.geometry.height(), wb = b.geometry.width();
  std::int64_t ag = 0, dis = 0;
  for (int y = window_b.y0; y < window_b.y1; ++y) {
    const std::uint8_t* row = b.cells.data() + static_cast<std::int64_t>(y) * wb;
    const double py = y + 0.5 - cby;
    double px = window_b.x0 + 0.5 - cbx;
    double ax = l.xx * px + l.xy * py + t.mx;
    double ay = l.yx * px + l.yy * py + t.my;
    for (int x = window_b.x0; x < window_b.x1; ++x, ax += l.xx, ay += l.yx) {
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
  CellWindow window_b;                // known cells of b
  double cbx = 0.0, cby = 0.0;        // centre of window_b (cells)
  double radius_b = 0.0;              // half diagonal of window_b (cells)
  double evidence_radius = 1.0;       // 90th percentile of the wall-like cells' distance to centre
  CellWindow region_a;                // part of a searched
  cv::Mat distance;                   // distance (cells) to a's nearest occupied cell over region_a
  cv::Mat eligible;                   // 1 where a is known or within 1 cell of a wall
  cv::Mat field_narrow;               // likelihood field, sigma field_sigma_cells
  cv::Mat field_wide;                 // the same, wider, for candidates coming from a coarse level
  std::vector<EvidencePoint> points;  // wall-like cells of b (≤ kMaxEvidencePoints)
  std::vector<cv::Point2f> points_all;     // the same, for refinement
  std::vector<cv::Point2f> points_refine;  // a sparser subsample
  std::vector<cv::Point2f> points_coarse;  // sparser still, for the wide field
  std::vector<cv::Point2f> points_polish;  // a denser one, for the final polish
  std::vector<Sample> samples;             // known cells of b, strided
  int blocks_x = 0, blocks = 0;
  bool local = false;
  CellTransform prior;
  double radius_cells = 0.0;
  double angle_rad = 0.0;
};

// Moves a transform into the prior's search region (nearest point of the disc and angle window).
CellTransform clampToPrior(const Scene& sc, CellTransform t) {
  if (!sc.local) return t;
  const double d = wrapAngle(t.psi - sc.prior.psi);
  if (std::abs(d) > sc.angle_rad) t.psi = sc.prior.psi + std::copysign(sc.angle_rad, d);
  const double dx = t.mx - sc.prior.mx, dy = t.my - sc.prior.my, r = std::hypot(dx, dy);
  if (r > sc.radius_cells) {
    const double k = r > 0.0 ? sc.radius_cells / r : 0.0;
    t.mx = sc.prior.mx + k * dx;
    t.my = sc.prior.my + k * dy;
  }
  return t;
}

bool insidePrior(const Scene& sc, const CellTransform& t) {
  if (!sc.local) return true;
  if (std::abs(wrapAngle(t.psi - sc.prior.psi)) > sc.angle_rad + 1e-12) return false;
  return std::hypot(t.mx - sc.prior.mx, t.my - sc.prior.my) <= sc.radius_cells + 1e-9;
}

double fieldScore(const Scene& sc, const cv::Mat& field, const std::vector<cv::Point2f>& points,
                  const CellTransform& t) {
  const Linear l(t);
  const double ox = t.mx - sc.region_a.x0, oy = t.my - sc.region_a.y0;
  double sum = 0.0;
  for (const cv::Point2f& p : points) {
    sum += sampleBilinear(field, l.xx * p.x + l.xy * p.y + ox, l.yx * p.x + l.yy * p.y + oy);
  }
  return points.empty() ? 0.0 : sum / static_cast<double>(points.size());
}

// How far apart (cells) two transforms put the second map's wall-like cells: the translation
// of its centre plus the rotation's sweep at the evidence radius (a bound on the displacement
// of every wall-like cell within that radius).
double displacementCells(const Scene& sc, const CellTransform& p, const CellTransform& q) {
  if (p.mirror != q.mirror) return std::numeric_limits<double>::infinity();
  return std::hypot(p.mx - q.mx, p.my - q.my) +
         2.0 * std::abs(std::sin(0.5 * wrapAngle(p.psi - q.psi))) * sc.evidence_radius;
}

// The evidence of a transform (see MapAlignerOptions): per block of the second map, wall hits
// above the overlap's chance level plus conflicts below theirs (`blocks`, size sc.blocks), and
// the raw hits minus conflicts (`raw`); per region of kRegionBlocks² blocks, whether its own
// evidence contradicts the transform.
Evidence computeEvidence(const Scene& sc, const CellTransform& t, std::vector<float>* blocks,
                         std::vector<float>* raw) {
  const Linear l(t);
  const double ox = t.mx - sc.region_a.x0, oy = t.my - sc.region_a.y0;
  const int wr = sc.region_a.width(), hr = sc.region_a.height();
  std::vector<float> hits(static_cast<std::size_t>(sc.blocks), 0.0f);
  std::vector<float> points(static_cast<std::size_t>(sc.blocks), 0.0f);
  std::vector<float> clear(static_cast<std::size_t>(sc.blocks), 0.0f);
  std::vector<float> conflicts(static_cast<std::size_t>(sc.blocks), 0.0f);
  Evidence ev;
  std::int64_t n_points = 0, n_hits = 0;
  for (const EvidencePoint& p : sc.points) {
    const double ax = l.xx * p.x + l.xy * p.y + ox, ay = l.yx * p.x + l.yy * p.y + oy;
    if (ax < 0.0 || ay < 0.0) continue;
    const int ix = static_cast<int>(ax), iy = static_cast<int>(ay);
    if (ix >= wr || iy >= hr || !sc.eligible.at<std::uint8_t>(iy, ix)) continue;
    ++points[static_cast<std::size_t>(p.block)];
    ++n_points;
    if (sc.distance.at<float>(iy, ix) <= kWallToleranceCells) {
      ++hits[static_cast<std::size_t>(p.block)];
      ++n_hits;
    }
  }
  std::int64_t n_samples = 0, n_near = 0, n_occupied = 0;
  for (const Sample& q : sc.samples) {
    const double ax = l.xx * q.x + l.xy * q.y + ox, ay = l.yx * q.x + l.yy * q.y + oy;
    if (ax < 0.0 || ay < 0.0) continue;
    const int ix = static_cast<int>(ax), iy = static_cast<int>(ay);
    if (ix >= wr || iy >= hr || !sc.eligible.at<std::uint8_t>(iy, ix)) continue;
    ++n_samples;
    const float d = sc.distance.at<float>(iy, ix);
    n_near += d <= kWallToleranceCells;
    const bool occupied = d < 0.5f;
    n_occupied += occupied;
    if (q.free_clear) {
      ++clear[static_cast<std::size_t>(q.block)];
      if (occupied) ++conflicts[static_cast<std::size_t>(q.block)];
    }
  }
  ev.wall_hits = n_hits;
  blocks->assign(static_cast<std::size_t>(sc.blocks), 0.0f);
  raw->assign(static_cast<std::size_t>(sc.blocks), 0.0f);
  for (int j = 0; j < sc.blocks; ++j) {
    const std::size_t k = static_cast<std::size_t>(j);
    (*raw)[k] = hits[k] - conflicts[k];
  }
  if (n_samples == 0) return ev;
  const double p0 = static_cast<double>(n_near) / static_cast<double>(n_samples);
  const double q0 = static_cast<double>(n_occupied) / static_cast<double>(n_samples);
  double sum = 0.0, sum_sq = 0.0;
  const int regions_x = (sc.blocks_x + kRegionBlocks - 1) / kRegionBlocks;
  const int blocks_y = sc.blocks / sc.blocks_x;
  const int regions_y = (blocks_y + kRegionBlocks - 1) / kRegionBlocks;
  std::vector<double> region_sum(static_cast<std::size_t>(regions_x) * regions_y, 0.0);
  std::vector<double> region_sq(region_sum.size(), 0.0);
  std::vector<int> region_blocks(region_sum.size(), 0);
  for (int j = 0; j < sc.blocks; ++j) {
    const std::size_t k = static_cast<std::size_t>(j);
    if (points[k] == 0.0f && clear[k] == 0.0f) continue;
    const double e = (hits[k] - points[k] * p0) + (clear[k] * q0 - conflicts[k]);
    (*blocks)[k] = static_cast<float>(e);
    sum += e;
    sum_sq += e * e;
    const std::size_t r = static_cast<std::size_t>((j / sc.blocks_x) / kRegionBlocks) * regions_x +
                          (j % sc.blocks_x) / kRegionBlocks;
    region_sum[r] += e;
    region_sq[r] += e * e;
    ++region_blocks[r];
  }
  for (std::size_t r = 0; r < region_sum.size(); ++r) {
    if (region_blocks[r] < kMinRegionBlocks || region_sq[r] <= 0.0) continue;
    ++ev.regions;
    if (region_sum[r] / std::sqrt(region_sq[r]) < kContradictedZ) ++ev.contradicted;
  }
  ev.score = sum;
  ev.z = sum_sq > 0.0 ? sum / std::sqrt(sum_sq) : 0.0;
  if (n_points > 0 && p0 < 1.0) {
    const double p1 = static_cast<double>(n_hits) / static_cast<double>(n_points);
    ev.kappa = (p1 - p0) / (1.0 - p0);
  }
  return ev;
}

// The most contradicted regions a right transform may have: with a region contradicting it
// with probability at most Φ(kContradictedZ) (its evidence then has a positive mean), the
// binomial count over `regions` stays below this bound with probability 1 − alpha.
double allowedContradictions(int regions, double alpha) {
  const double p = 0.5 * std::erfc(-kContradictedZ / std::sqrt(2.0));
  const double n = regions;
  return n * p + normalUpperQuantile(alpha) * std::sqrt(n * p * (1.0 - p)) + 0.5;
}

// Wilcoxon signed-rank test of a over b over blocks: the blocks where the two explain a
// different number of cells (hits minus conflicts, by more than half a cell) vote for the one
// that explains more, weighted by the rank of the difference (ties share their mean rank);
// W / √(n (n + 1) (2n + 1) / 6), standard normal when neither explains more. 0 without votes.
double pairedZ(const std::vector<float>& a, const std::vector<float>& b) {
  std::vector<float> d;
  for (std::size_t k = 0; k < a.size() && k < b.size(); ++k) {
    const float diff = a[k] - b[k];
    if (std::abs(diff) > 0.5f) d.push_back(diff);
  }
  const std::size_t n = d.size();
  if (n == 0) return 0.0;
  std::sort(d.begin(), d.end(), [](float p, float q) { return std::abs(p) < std::abs(q); });
  double w = 0.0;
  for (std::size_t i = 0; i < n;) {
    std::size_t j = i;
    while (j < n && std::abs(d[j]) == std::abs(d[i])) ++j;
    const double rank = 0.5 * static_cast<double>(i + 1 + j);  // mean of ranks i+1 .. j
    for (std::size_t k = i; k < j; ++k) w += d[k] > 0.0f ? rank : -rank;
    i = j;
  }
  const double nn = static_cast<double>(n);
  return w / std::sqrt(nn * (nn + 1.0) * (2.0 * nn + 1.0) / 6.0);
}

// Hill climbing on a likelihood field from a start transform: a sweep of ±sweep_deg first (the
// rotation hypotheses are coarse), then coordinate moves with halving steps.
CellTransform refine(const Scene& sc, const cv::Mat& field, const std::vector<cv::Point2f>& points,
                     int iterations_max, CellTransform t, double sweep_deg,
                     double first_rotation_step_deg, double first_translation_step_cells,
                     double min_translation_step_cells, double* score_out = nullptr) {
  auto evaluate = [&](const CellTransform& x) { return fieldScore(sc, field, points, x); };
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
  while (iterations < iterations_max && trans_step >= min_translation_step_cells) {
    ++iterations;
    const CellTransform moves[6] = {
        {t.psi + rot_step, t.mx, t.my, t.mirror},   {t.psi - rot_step, t.mx, t.my, t.mirror},
        {t.psi, t.mx + trans_step, t.my, t.mirror}, {t.psi, t.mx - trans_step, t.my, t.mirror},
        {t.psi, t.mx, t.my + trans_step, t.mirror}, {t.psi, t.mx, t.my - trans_step, t.mirror}};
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
  if (score_out != nullptr) *score_out = best;
  return t;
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

// A coarse pyramid level of the first map over region_a: factor cells per coarse cell; the
// field is exp(−d²/2) of the distance d (coarse cells) to a coarse cell holding an occupied
// cell, lowered by kFreePenalty where the coarse cell is known free away from walls.
struct CoarseLevel {
  int factor = 1;
  int width = 0, height = 0;
  cv::Mat field;
};

CoarseLevel makeCoarseLevel(const Scene& sc, int factor) {
  CoarseLevel level;
  level.factor = factor;
  const TriStateGrid& a = *sc.a;
  const int wr = sc.region_a.width(), hr = sc.region_a.height();
  level.width = (wr + factor - 1) / factor;
  level.height = (hr + factor - 1) / factor;
  cv::Mat not_occupied(level.height, level.width, CV_8U, cv::Scalar(255));
  cv::Mat free_count = cv::Mat::zeros(level.height, level.width, CV_32S);
  cv::Mat unknown_count = cv::Mat::zeros(level.height, level.width, CV_32S);
  for (int y = 0; y < hr; ++y) {
    const std::uint8_t* src = a.cells.data() +
                              static_cast<std::int64_t>(y + sc.region_a.y0) * a.geometry.width() +
                              sc.region_a.x0;
    const int cy = y / factor;
    std::uint8_t* occ = not_occupied.ptr<std::uint8_t>(cy);
    int* fr = free_count.ptr<int>(cy);
    int* un = unknown_count.ptr<int>(cy);
    for (int x = 0; x < wr; ++x) {
      const int cx = x / factor;
      if (src[x] == kOccupiedCell) {
        occ[cx] = 0;
      } else if (src[x] == kFreeCell) {
        ++fr[cx];
      } else {
        ++un[cx];
      }
    }
  }
  cv::Mat distance;
  cv::distanceTransform(not_occupied, distance, cv::DIST_L2, cv::DIST_MASK_5);
  level.field.create(level.height, level.width, CV_32F);
  for (int y = 0; y < level.height; ++y) {
    const float* d = distance.ptr<float>(y);
    const int* fr = free_count.ptr<int>(y);
    const int* un = unknown_count.ptr<int>(y);
    float* f = level.field.ptr<float>(y);
    for (int x = 0; x < level.width; ++x) {
      f[x] = std::exp(-0.5f * d[x] * d[x]);
      if (d[x] > 1.5f && fr[x] > un[x]) f[x] -= kFreePenalty;
    }
  }
  return level;
}

// Keeps the best `count` local maxima of a correlation image (values > 0), suppressing ±2
// cells around each; wrap: indices wrap around (FFT layout). Returns (col, row, value).
struct Peak {
  int col = 0, row = 0;
  float value = 0.0f;
};
std::vector<Peak> topPeaks(cv::Mat* correlation, int count) {
  std::vector<Peak> peaks;
  for (int k = 0; k < count; ++k) {
    double best_value = 0.0;
    cv::Point best_at;
    cv::minMaxLoc(*correlation, nullptr, &best_value, nullptr, &best_at);
    if (!(best_value > 0.0)) break;
    peaks.push_back({best_at.x, best_at.y, static_cast<float>(best_value)});
    // Suppress after reading the neighbours (the caller reads them from a copy).
    for (int sy = -2; sy <= 2; ++sy) {
      for (int sx = -2; sx <= 2; ++sx) {
        const int row = (best_at.y + sy + correlation->rows) % correlation->rows;
        const int col = (best_at.x + sx + correlation->cols) % correlation->cols;
        correlation->at<float>(row, col) = -std::numeric_limits<float>::max();
      }
    }
  }
  return peaks;
}

std::string formatReason(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string formatReason(const char* format, ...) {
  char buffer[512];
  va_list args;
  va_start(args, format);
  std::vsnprintf(buffer, sizeof(buffer), format, args);
  va_end(args);
  return buffer;
}

}  // namespace

double normalUpperQuantile(double p) {
  p = std::clamp(p, 1e-300, 0.5);
  // Bisection on the upper tail 0.5 erfc(z / √2), monotone in z.
  double lo = 0.0, hi = 40.0;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (0.5 * std::erfc(mid / std::sqrt(2.0)) > p) {
      lo = mid;
    } else {
      hi = mid;
    }
  }
  return 0.5 * (lo + hi);
}

Status MapAlignerOptions::validate() const {
  if (!(angle_resolution_deg >= 0.05 && angle_resolution_deg <= 10.0)) {
    return invalidArgument("MapAligner: angle_resolution_deg must be in [0.05, 10]");
  }
  if (max_rotation_hypotheses < 1 || max_rotation_hypotheses > 64) {
    return invalidArgument("MapAligner: max_rotation_hypotheses must be in [1, 64]");
  }
  if (translation_peaks < 1 || translation_peaks > 64) {
    return invalidArgument("MapAligner: translation_peaks must be in [1, 64]");
  }
  if (verified_candidates < 1 || verified_candidates > 1024) {
    return invalidArgument("MapAligner: verified_candidates must be in [1, 1024]");
  }
  if (coarse_factor < 1 || coarse_factor > 16) {
    return invalidArgument("MapAligner: coarse_factor must be in [1, 16]");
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
  if (!(false_accept_probability > 0.0 && false_accept_probability <= 0.5)) {
    return invalidArgument("MapAligner: false_accept_probability must be in (0, 0.5]");
  }
  if (evidence_block_cells < 1 || evidence_block_cells > 256) {
    return invalidArgument("MapAligner: evidence_block_cells must be in [1, 256]");
  }
  if (!(distinct_cells >= 1.0 && distinct_cells <= 100.0)) {
    return invalidArgument("MapAligner: distinct_cells must be in [1, 100]");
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
  sc.radius_b = 0.5 * std::hypot(sc.window_b.width(), sc.window_b.height());

  if (prior != nullptr) {
    sc.local = true;
    sc.prior = fromWorld(sc, prior->T_first_second);
    sc.radius_cells = prior->search_radius_m / res;
    sc.angle_rad = prior->search_angle_rad;
    const double reach = sc.radius_b + sc.radius_cells + 2.0;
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
  const int wr = sc.region_a.width(), hr = sc.region_a.height();

  // Wall-like cells of the second map: occupied with at least two occupied 8-neighbours (a
  // wall, a corner, an object); isolated cells and pairs are mostly sensor speckle. With too
  // few of them, any occupied cell with a neighbour, then any occupied cell.
  {
    const int wb = second.geometry.width();
    const CellWindow& w = sc.window_b;
    auto occupiedAt = [&](int x, int y) {
      return x >= w.x0 && y >= w.y0 && x < w.x1 && y < w.y1 &&
             second.cells[static_cast<std::int64_t>(y) * wb + x] == kOccupiedCell;
    };
    std::vector<std::uint8_t> neighbours(static_cast<std::size_t>(w.width()) * w.height(), 0);
    std::int64_t counts[3] = {0, 0, 0};  // occupied with >= 0, >= 1, >= 2 neighbours
    for (int y = w.y0; y < w.y1; ++y) {
      for (int x = w.x0; x < w.x1; ++x) {
        if (!occupiedAt(x, y)) continue;
        int n = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) n += (dx != 0 || dy != 0) && occupiedAt(x + dx, y + dy);
        }
        const std::size_t k = static_cast<std::size_t>(y - w.y0) * w.width() + (x - w.x0);
        neighbours[k] = static_cast<std::uint8_t>(1 + std::min(n, 2));
        for (int level = 0; level <= std::min(n, 2); ++level) ++counts[level];
      }
    }
    constexpr std::int64_t kMinStructureCells = 20;
    int level = 2;
    while (level > 0 && counts[level] < kMinStructureCells) --level;
    const std::int64_t total = counts[level];
    const int bs = opt.evidence_block_cells;
    sc.blocks_x = (w.width() + bs - 1) / bs;
    sc.blocks = sc.blocks_x * ((w.height() + bs - 1) / bs);
    const std::int64_t stride =
        std::max<std::int64_t>(1, total / static_cast<std::int64_t>(kMaxEvidencePoints) + 1);
    const std::int64_t refine_stride =
        std::max<std::int64_t>(1, total / static_cast<std::int64_t>(kMaxRefinementPoints) + 1);
    const std::int64_t coarse_stride =
        std::max<std::int64_t>(1, total / static_cast<std::int64_t>(kMaxCoarsePoints) + 1);
    const std::int64_t polish_stride =
        std::max<std::int64_t>(1, total / static_cast<std::int64_t>(kMaxPolishPoints) + 1);
    std::int64_t i = 0;
    for (int y = w.y0; y < w.y1; ++y) {
      for (int x = w.x0; x < w.x1; ++x) {
        const std::size_t k = static_cast<std::size_t>(y - w.y0) * w.width() + (x - w.x0);
        if (neighbours[k] < level + 1) continue;
        const float px = static_cast<float>(x + 0.5 - sc.cbx);
        const float py = static_cast<float>(y + 0.5 - sc.cby);
        if (i % stride == 0) {
          sc.points.push_back({px, py, ((y - w.y0) / bs) * sc.blocks_x + (x - w.x0) / bs});
          sc.points_all.emplace_back(px, py);
        }
        if (i % refine_stride == 0) sc.points_refine.emplace_back(px, py);
        if (i % coarse_stride == 0) sc.points_coarse.emplace_back(px, py);
        if (i % polish_stride == 0) sc.points_polish.emplace_back(px, py);
        ++i;
      }
    }
    // Known cells, strided, for the chance level and the conflicts.
    for (int y = w.y0; y < w.y1; y += kSampleStride) {
      for (int x = w.x0; x < w.x1; x += kSampleStride) {
        const std::uint8_t v = second.cells[static_cast<std::int64_t>(y) * wb + x];
        if (!knownCell(v)) continue;
        bool free_clear = v == kFreeCell;
        for (int dy = -1; dy <= 1 && free_clear; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            if (occupiedAt(x + dx, y + dy)) {
              free_clear = false;
              break;
            }
          }
        }
        sc.samples.push_back({static_cast<float>(x + 0.5 - sc.cbx),
                              static_cast<float>(y + 0.5 - sc.cby),
                              ((y - w.y0) / bs) * sc.blocks_x + (x - w.x0) / bs, free_clear});
      }
    }
  }
  if (sc.points.empty()) {
    return Status(StatusCode::kFailedPrecondition, "MapAligner: second map has no occupied cell");
  }
  {
    std::vector<float> radii;
    radii.reserve(sc.points.size());
    for (const EvidencePoint& p : sc.points) radii.push_back(std::hypot(p.x, p.y));
    const std::size_t k = radii.size() * 9 / 10;
    std::nth_element(radii.begin(), radii.begin() + static_cast<std::ptrdiff_t>(k), radii.end());
    sc.evidence_radius = std::max<double>(opt.distinct_cells, radii[k]);
  }

  // Rotation hypotheses (for both handednesses of the second map in a global search).
  struct Rotation {
    double psi = 0.0;
    double corr = 0.0;  // spectrum correlation
    bool mirror = false;
  };
  const int bins = std::max(4, static_cast<int>(std::lround(180.0 / opt.angle_resolution_deg)));
  const double bin_rad = kPi / bins;
  std::vector<Rotation> rotations;
  double rotation_step_rad = bin_rad;  // spacing of the hypotheses (the refinement sweeps it)
  if (prior != nullptr) {
    // A local search sweeps its window: at most one bin apart, finer when the second map is
    // large enough for a bin to move its far cells by more than a cell. A window of three bins
    // or less is the refinement's job (its sweep covers it). The prior fixes the handedness.
    const double step = std::min(bin_rad, std::max(0.1 * kDegToRad, 1.0 / sc.evidence_radius));
    const int n = sc.angle_rad <= 3.0 * bin_rad
                      ? 0
                      : static_cast<int>(std::floor(sc.angle_rad / step + 1e-9));
    rotations.push_back({wrapAngle(sc.prior.psi), 0.0, false});
    for (int k = 1; k <= n; ++k) {
      rotations.push_back({wrapAngle(sc.prior.psi + k * step), 0.0, false});
      rotations.push_back({wrapAngle(sc.prior.psi - k * step), 0.0, false});
    }
    rotation_step_rad = n > 0 ? step : 2.0 * sc.angle_rad;
  } else {
    Result<HoughSpectrum> spectrum_a = HoughSpectrum::compute(map, sc.region_a, bins);
    if (!spectrum_a) {
      return Status(spectrum_a.status().code(), "first map: " + spectrum_a.status().message());
    }
    double norm_a = 0.0;
    for (double v : spectrum_a->values()) norm_a += v * v;
    // The second map as it is and mirrored: a map whose axes are flipped (an image saved
    // upside down) fits better mirrored, and a mirrored fit is never a merge.
    for (const bool mirror : {false, true}) {
      std::vector<float> xs, ys;
      xs.reserve(sc.points.size());
      ys.reserve(sc.points.size());
      for (const EvidencePoint& p : sc.points) {
        xs.push_back(mirror ? -p.x : p.x);
        ys.push_back(p.y);
      }
      Result<HoughSpectrum> spectrum_b = HoughSpectrum::fromPoints(xs, ys, sc.radius_b, bins);
      if (!spectrum_b) {
        return Status(spectrum_b.status().code(), "second map: " + spectrum_b.status().message());
      }
      // Rotation hypotheses from the spectrum correlation (HS_a(θ) = HS_b(θ − ψ)).
      std::vector<double> cc = circularCrossCorrelation(spectrum_b->values(), spectrum_a->values());
      double norm_b = 0.0;
      for (double v : spectrum_b->values()) norm_b += v * v;
      const double cc_norm = std::sqrt(norm_a * norm_b);
      for (double& v : cc) v /= cc_norm;
      const std::vector<CircularPeak> peaks = circularLocalMaxima(cc, opt.max_rotation_hypotheses);
      for (const CircularPeak& p : peaks) {
        for (int turn = 0; turn < 2; ++turn) {
          const double psi = wrapAngle(p.position * bin_rad + turn * kPi);
          bool duplicate = false;
          for (const Rotation& r : rotations) {
            duplicate |= r.mirror == mirror && std::abs(wrapAngle(r.psi - psi)) < 0.5 * bin_rad;
          }
          if (!duplicate) rotations.push_back({psi, p.value, mirror});
        }
      }
    }
  }
  if (rotations.empty()) {
    result.reason = "refused: the Hough spectra give no rotation hypothesis (flat spectrum)";
    return result;
  }

  // Fields of the first map over the region (fine level).
  {
    cv::Mat not_occupied(hr, wr, CV_8U);
    sc.eligible.create(hr, wr, CV_8U);
    for (int y = 0; y < hr; ++y) {
      const std::uint8_t* src =
          map.cells.data() + static_cast<std::int64_t>(y + sc.region_a.y0) * map.geometry.width() +
          sc.region_a.x0;
      std::uint8_t* dst = not_occupied.ptr<std::uint8_t>(y);
      std::uint8_t* known = sc.eligible.ptr<std::uint8_t>(y);
      for (int x = 0; x < wr; ++x) {
        dst[x] = src[x] == kOccupiedCell ? 0 : 255;
        known[x] = knownCell(src[x]) ? 1 : 0;
      }
    }
    cv::distanceTransform(not_occupied, sc.distance, cv::DIST_L2, cv::DIST_MASK_5);
    for (int y = 0; y < hr; ++y) {
      const float* d = sc.distance.ptr<float>(y);
      std::uint8_t* known = sc.eligible.ptr<std::uint8_t>(y);
      for (int x = 0; x < wr; ++x) known[x] |= d[x] <= kWallToleranceCells ? 1 : 0;
    }
    cv::Mat d2;
    cv::multiply(sc.distance, sc.distance, d2);
    const double sigma = opt.field_sigma_cells;
    cv::exp(d2 * static_cast<float>(-0.5 / (sigma * sigma)), sc.field_narrow);
    const double wide = std::max(sigma, 0.6 * opt.coarse_factor);
    cv::exp(d2 * static_cast<float>(-0.5 / (wide * wide)), sc.field_wide);
  }

  // Coarse translation search. Global: FFT correlation at coarse_factor over the whole region.
  // Local: the smallest factor that keeps the window within kLocalCoarseReach coarse cells,
  // correlated directly.
  int factor = opt.coarse_factor;
  if (sc.local) {
    factor = std::clamp(static_cast<int>(std::floor(sc.radius_cells / kLocalCoarseReach)), 1,
                        opt.coarse_factor);
  } else {
    // A global search correlates as finely as its FFT budget allows: a Δ-map-sized patch
    // against a building at half coarse_factor (clutter blurs a 4-cell level), a whole map at
    // coarse_factor.
    while (factor > 1) {
      const int half = factor / 2;
      const int side_half = static_cast<int>(std::ceil(2.0 * sc.radius_b / half)) + 2;
      const double cells =
          static_cast<double>(cv::getOptimalDFTSize((wr + half - 1) / half + side_half - 1)) *
          cv::getOptimalDFTSize((hr + half - 1) / half + side_half - 1);
      if (cells > kGlobalFftBudgetCells || half < opt.coarse_factor / 2) break;
      factor = half;
    }
  }
  const CoarseLevel level = makeCoarseLevel(sc, factor);
  const int f = level.factor;
  std::vector<Candidate> candidates;
  const int side = static_cast<int>(std::ceil(2.0 * sc.radius_b / f)) + 2;
  const double canvas_centre = 0.5 * side;
  const int pw = cv::getOptimalDFTSize(level.width + side - 1);
  const int ph = cv::getOptimalDFTSize(level.height + side - 1);
  const int reach = static_cast<int>(std::ceil(sc.radius_cells / f));
  const double direct_cost =
      static_cast<double>(sc.points.size()) * (2 * reach + 1) * (2 * reach + 1);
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
    // Every point's coarse cell at the prior's centre, accumulated; the correlation adds the
    // field under each for every shift of the window.
    const int n = 2 * reach + 1;
    cv::Mat correlation(n, n, CV_32F);
    const double pcx = (sc.prior.mx - sc.region_a.x0) / f, pcy = (sc.prior.my - sc.region_a.y0) / f;
    std::vector<std::pair<cv::Point, float>> cells;
    for (const Rotation& rotation : rotations) {
      const Linear l(CellTransform{rotation.psi, 0.0, 0.0, rotation.mirror});
      cells.clear();
      cv::Mat splat = cv::Mat::zeros(level.height + 2 * n, level.width + 2 * n, CV_32F);
      for (const EvidencePoint& p : sc.points) {
        const int u = static_cast<int>(std::floor((l.xx * p.x + l.xy * p.y) / f + pcx)) + n;
        const int v = static_cast<int>(std::floor((l.yx * p.x + l.yy * p.y) / f + pcy)) + n;
        if (u < 0 || v < 0 || u >= splat.cols || v >= splat.rows) continue;
        float& w = splat.at<float>(v, u);
        if (w == 0.0f) cells.push_back({{u - n, v - n}, 0.0f});
        w += 1.0f;
      }
      for (auto& [px, w] : cells) w = splat.at<float>(px.y + n, px.x + n);
      correlation.setTo(0.0f);
      for (const auto& [px, w] : cells) {
        const int dx_lo = std::max(-reach, -px.x), dx_hi = std::min(reach, level.width - 1 - px.x);
        if (dx_lo > dx_hi) continue;
        for (int dy = -reach; dy <= reach; ++dy) {
          const int row = px.y + dy;
          if (row < 0 || row >= level.height) continue;
          const float* fr = level.field.ptr<float>(row) + px.x;
          float* out = correlation.ptr<float>(dy + reach) + reach;
          for (int dx = dx_lo; dx <= dx_hi; ++dx) out[dx] += w * fr[dx];
        }
      }
      for (int dy = -reach; dy <= reach; ++dy) {
        for (int dx = -reach; dx <= reach; ++dx) {
          if (std::hypot(dx * f, dy * f) > sc.radius_cells + 0.5 * f) {
            correlation.at<float>(dy + reach, dx + reach) = -std::numeric_limits<float>::max();
          }
        }
      }
      const cv::Mat values = correlation.clone();
      auto at = [&](int dx, int dy) {
        if (std::abs(dx) > reach || std::abs(dy) > reach) return -std::numeric_limits<float>::max();
        return values.at<float>(dy + reach, dx + reach);
      };
      for (const Peak& pk : topPeaks(&correlation, opt.translation_peaks)) {
        const int dx = pk.col - reach, dy = pk.row - reach;
        Candidate cand;
        cand.t.psi = rotation.psi;
        cand.t.mirror = rotation.mirror;
        cand.t.mx =
            sc.prior.mx + f * (dx + parabolicOffset(at(dx - 1, dy), pk.value, at(dx + 1, dy)));
        cand.t.my =
            sc.prior.my + f * (dy + parabolicOffset(at(dx, dy - 1), pk.value, at(dx, dy + 1)));
        cand.spectrum_correlation = rotation.corr;
        cand.coarse_value = pk.value;
        candidates.push_back(cand);
      }
    }
  } else {
    // FFT of the coarse field, padded so the correlation is linear (no wrap-around).
    cv::Mat padded_a = cv::Mat::zeros(ph, pw, CV_32F);
    level.field.copyTo(padded_a(cv::Rect(0, 0, level.width, level.height)));
    cv::Mat spectrum_field;
    cv::dft(padded_a, spectrum_field, 0, level.height);
    cv::Mat padded_b(ph, pw, CV_32F), spectrum_canvas, product, correlation;
    cv::Mat search_mask;
    if (sc.local) {
      search_mask = cv::Mat::zeros(ph, pw, CV_8U);
      for (int row = 0; row < ph; ++row) {
        const int dy = row < level.height ? row : row - ph;
        const double my = f * (canvas_centre + dy) + sc.region_a.y0;
        for (int col = 0; col < pw; ++col) {
          const int dx = col < level.width ? col : col - pw;
          const double mx = f * (canvas_centre + dx) + sc.region_a.x0;
          if (std::hypot(mx - sc.prior.mx, my - sc.prior.my) > sc.radius_cells + 0.5 * f) {
            search_mask.at<std::uint8_t>(row, col) = 255;
          }
        }
      }
    }
    for (const Rotation& rotation : rotations) {
      const Linear l(CellTransform{rotation.psi, 0.0, 0.0, rotation.mirror});
      padded_b.setTo(0.0f);
      for (const EvidencePoint& p : sc.points) {
        const int u = static_cast<int>(std::floor((l.xx * p.x + l.xy * p.y) / f + canvas_centre));
        const int v = static_cast<int>(std::floor((l.yx * p.x + l.yy * p.y) / f + canvas_centre));
        if (u < 0 || v < 0 || u >= side || v >= side) continue;
        padded_b.at<float>(v, u) += 1.0f;
      }
      cv::dft(padded_b, spectrum_canvas, 0, side);
      cv::mulSpectrums(spectrum_field, spectrum_canvas, product, 0, /*conjB=*/true);
      cv::idft(product, correlation, cv::DFT_REAL_OUTPUT);
      // Shift d in [-(side-1), width-1] × [-(side-1), height-1] lives at (d mod pw, d mod ph).
      if (!search_mask.empty()) correlation.setTo(-std::numeric_limits<float>::max(), search_mask);
      const cv::Mat values = correlation.clone();
      auto at = [&](int dx, int dy) { return values.at<float>((dy + ph) % ph, (dx + pw) % pw); };
      for (const Peak& pk : topPeaks(&correlation, opt.translation_peaks)) {
        const int dx = pk.col < level.width ? pk.col : pk.col - pw;
        const int dy = pk.row < level.height ? pk.row : pk.row - ph;
        const double ox = parabolicOffset(at(dx - 1, dy), pk.value, at(dx + 1, dy));
        const double oy = parabolicOffset(at(dx, dy - 1), pk.value, at(dx, dy + 1));
        Candidate cand;
        cand.t.psi = rotation.psi;
        cand.t.mirror = rotation.mirror;
        cand.t.mx = f * (canvas_centre + dx + ox) + sc.region_a.x0;
        cand.t.my = f * (canvas_centre + dy + oy) + sc.region_a.y0;
        cand.spectrum_correlation = rotation.corr;
        cand.coarse_value = pk.value;
        candidates.push_back(cand);
      }
    }
  }

  // The best coarse candidates through the pyramid (wide field, then the fine one), scored by
  // their evidence; the best few polished on every point.
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& p, const Candidate& q) { return p.coarse_value > q.coarse_value; });
  {
    // Peaks of neighbouring rotations at the same place are one candidate: keep the best of
    // those less than a coarse cell (or distinct_cells) apart.
    const double apart = std::max(opt.distinct_cells, 1.5 * f);
    std::vector<Candidate> kept;
    for (Candidate& cand : candidates) {
      if (static_cast<int>(kept.size()) >= opt.verified_candidates) break;
      bool duplicate = false;
      for (const Candidate& k : kept) {
        if (displacementCells(sc, cand.t, k.t) < apart) {
          duplicate = true;
          break;
        }
      }
      if (!duplicate) kept.push_back(std::move(cand));
    }
    candidates = std::move(kept);
  }
  const double sweep_deg = 0.5 * rotation_step_rad / kDegToRad + opt.refine_rotation_step_deg;
  auto distinct = [&](const CellTransform& p, const CellTransform& q) {
    return displacementCells(sc, p, q) >= opt.distinct_cells;
  };
  // Keeps the first of every group of candidates less than distinct_cells apart.
  auto keepDistinct = [&](std::vector<Candidate>* list, std::size_t limit) {
    std::vector<Candidate> kept;
    for (Candidate& cand : *list) {
      if (kept.size() >= limit) break;
      bool duplicate = false;
      for (const Candidate& k : kept) {
        if (!distinct(cand.t, k.t)) {
          duplicate = true;
          break;
        }
      }
      if (!duplicate) kept.push_back(std::move(cand));
    }
    *list = std::move(kept);
  };
  auto byField = [](const Candidate& p, const Candidate& q) {
    return p.field_score > q.field_score;
  };
  // Through the pyramid: every verified candidate on the wide field (a sparse sample), the best
  // distinct ones on the fine field.
  for (Candidate& cand : candidates) {
    cand.t = clampToPrior(sc, cand.t);
    if (f > 1) {
      cand.t = refine(sc, sc.field_wide, sc.points_coarse, opt.refine_iterations, cand.t, sweep_deg,
                      opt.refine_rotation_step_deg, 0.5 * f, 0.5, &cand.field_score);
    } else {
      cand.field_score = cand.coarse_value;
    }
  }
  std::sort(candidates.begin(), candidates.end(), byField);
  keepDistinct(&candidates, kFineCandidates);
  for (Candidate& cand : candidates) {
    cand.t = refine(sc, sc.field_narrow, sc.points_refine, opt.refine_iterations, cand.t,
                    f > 1 ? 0.0 : sweep_deg, opt.refine_rotation_step_deg,
                    opt.refine_translation_step_cells, 1.0 / 16.0, &cand.field_score);
  }
  // The best distinct ones by field score are polished (the first few on a denser sample) and
  // their evidence computed; the evidence ranks them.
  std::sort(candidates.begin(), candidates.end(), byField);
  keepDistinct(&candidates, kScoredCandidates);
  const int polished = std::min<int>(kPolishedCandidates, static_cast<int>(candidates.size()));
  for (int i = 0; i < polished; ++i) {
    Candidate& cand = candidates[static_cast<std::size_t>(i)];
    cand.t = refine(sc, sc.field_narrow, sc.points_polish, opt.refine_iterations, cand.t, 0.0,
                    0.5 * opt.refine_rotation_step_deg, 0.5 * opt.refine_translation_step_cells,
                    1.0 / 32.0);
  }
  for (Candidate& cand : candidates) cand.ev = computeEvidence(sc, cand.t, &cand.blocks, &cand.raw);
  auto byScore = [](const Candidate& p, const Candidate& q) { return p.ev.score > q.ev.score; };
  std::sort(candidates.begin(), candidates.end(), byScore);
  // The prior as a candidate of its own, preferred unless clearly beaten.
  bool prior_kept = false;
  if (prior != nullptr && prior->prior_margin > 0.0) {
    Candidate at_prior;
    at_prior.t = sc.prior;
    at_prior.ev = computeEvidence(sc, at_prior.t, &at_prior.blocks, &at_prior.raw);
    // Beaten only by a distinct candidate that scores prior_margin more and explains more
    // blocks than the prior by the separation test's signed-rank test: a few cells of changed
    // structure falling on other walls do not move a well-localised Δ-map.
    const bool beaten = !candidates.empty() &&
                        displacementCells(sc, candidates.front().t, at_prior.t) >= 1.0 &&
                        candidates.front().ev.score > 0.0 &&
                        candidates.front().ev.score >
                            (1.0 + prior->prior_margin) * std::max(0.0, at_prior.ev.score) &&
                        pairedZ(candidates.front().raw, at_prior.raw) >=
                            normalUpperQuantile(0.5 * opt.false_accept_probability);
    if (!beaten && at_prior.ev.score > 0.0) {
      candidates.insert(candidates.begin(), std::move(at_prior));
      prior_kept = true;
    }
  }
  std::vector<Candidate> unique = std::move(candidates);
  keepDistinct(&unique, unique.size());
  if (unique.empty()) {
    result.reason = "refused: no translation candidate (no occupied overlap in the search region)";
    return result;
  }
  // The answer is the best rigid (unmirrored) candidate, first; mirrored ones only compete
  // through the handedness test below (a symmetric map fits both ways equally well).
  std::stable_partition(unique.begin(), unique.end(),
                        [](const Candidate& c) { return !c.t.mirror; });
  const Candidate* mirrored_best = nullptr;
  for (const Candidate& c : unique) {
    if (c.t.mirror && (mirrored_best == nullptr || c.ev.score > mirrored_best->ev.score)) {
      mirrored_best = &c;
    }
  }
  if (unique.front().t.mirror) {
    result.hypotheses.clear();
    result.reason =
        "refused: the second map fits only mirrored (are its axes flipped, e.g. "
        "image rows saved bottom-up?)";
    return result;
  }

  auto toHypothesis = [&](Candidate* cand) {
    if (!cand->ev.has_acceptance) {
      countAgreement(map, second, sc.window_b, sc.cbx, sc.cby, cand->t, &cand->ev.agree,
                     &cand->ev.disagree);
      cand->ev.has_acceptance = true;
    }
    Hypothesis h;
    const Pose2 T = toWorld(sc, cand->t);
    h.x_m = T.x_m;
    h.y_m = T.y_m;
    h.theta_rad = T.theta_rad;
    h.spectrum_correlation = cand->spectrum_correlation;
    h.overlap_cells = cand->ev.agree + cand->ev.disagree;
    h.acceptance = h.overlap_cells == 0
                       ? 0.0
                       : static_cast<double>(cand->ev.agree) / static_cast<double>(h.overlap_cells);
    h.score = cand->ev.score;
    h.significance = cand->ev.z;
    h.occupied_agreement = cand->ev.kappa;
    h.wall_cells = cand->ev.wall_hits;
    h.mirrored = cand->t.mirror;
    return h;
  };
  constexpr std::size_t kReportedHypotheses = 8;
  for (std::size_t i = 0; i < unique.size() && i < kReportedHypotheses; ++i) {
    result.hypotheses.push_back(toHypothesis(&unique[i]));
  }
  const Hypothesis& best = result.hypotheses.front();
  result.x_m = best.x_m;
  result.y_m = best.y_m;
  result.theta_rad = best.theta_rad;
  result.acceptance = best.acceptance;
  result.overlap_cells = best.overlap_cells;
  result.occupied_agreement = best.occupied_agreement;
  result.significance = best.significance;

  const double distinct_rad = opt.distinct_cells / sc.evidence_radius;
  result.required_significance = normalUpperQuantile(opt.false_accept_probability);
  result.required_separation = normalUpperQuantile(0.5 * opt.false_accept_probability);
  result.regions = unique.front().ev.regions;
  result.contradicted_regions = unique.front().ev.contradicted;
  result.allowed_contradictions =
      allowedContradictions(result.regions, opt.false_accept_probability);

  // Rivals of the best: the other distinct rigid candidates, and the best moved by
  // distinct_cells in 8 directions and turned both ways by as much at the evidence radius.
  const Candidate& top = unique.front();
  double worst_z = std::numeric_limits<double>::infinity();
  int worst_index = -1;
  CellTransform worst_t;
  Evidence worst_ev;
  std::vector<float> blocks, raw;
  auto consider = [&](const CellTransform& t, const Evidence& ev, const std::vector<float>& b,
                      int index) {
    ++result.rivals_tested;
    const double z = pairedZ(top.raw, b);
    if (z < worst_z) {
      worst_z = z;
      worst_index = index;
      worst_t = t;
      worst_ev = ev;
    }
  };
  const bool test_separation = !prior_kept;
  if (test_separation) {
    for (std::size_t i = 1; i < unique.size(); ++i) {
      if (!unique[i].t.mirror)
        consider(unique[i].t, unique[i].ev, unique[i].raw, static_cast<int>(i));
    }
    for (int k = 0; k < 10; ++k) {
      CellTransform t = top.t;
      if (k < 8) {
        t.mx += opt.distinct_cells * std::cos(k * 0.25 * kPi);
        t.my += opt.distinct_cells * std::sin(k * 0.25 * kPi);
      } else {
        t.psi += (k == 8 ? 1.0 : -1.0) * distinct_rad;
      }
      const Evidence ev = computeEvidence(sc, t, &blocks, &raw);
      consider(t, ev, raw, -1);
    }
  }
  if (std::isfinite(worst_z)) {
    result.separation_tested = true;
    result.separation = worst_z;
    result.has_runner_up = true;
    if (worst_index > 0 && static_cast<std::size_t>(worst_index) < result.hypotheses.size()) {
      result.runner_up = result.hypotheses[static_cast<std::size_t>(worst_index)];
    } else {
      Candidate rival;
      rival.t = worst_t;
      rival.ev = worst_ev;
      result.runner_up = toHypothesis(&rival);
    }
  }

  // Handedness: the best mirrored candidate against the best rigid one, by their evidence
  // (z of the difference of the two block sums); a map that fits clearly better mirrored has
  // its axes flipped, or is another building.
  double handedness_z = 0.0;
  if (mirrored_best != nullptr) {
    double q = 0.0;
    for (const float e : top.blocks) q += static_cast<double>(e) * e;
    for (const float e : mirrored_best->blocks) q += static_cast<double>(e) * e;
    if (q > 0.0) handedness_z = (mirrored_best->ev.score - top.ev.score) / std::sqrt(q);
  }
  if (best.overlap_cells < opt.min_overlap_cells) {
    result.reason = formatReason("refused: overlap %lld cells < minimum %lld",
                                 static_cast<long long>(best.overlap_cells),
                                 static_cast<long long>(opt.min_overlap_cells));
  } else if (best.wall_cells < opt.min_wall_cells) {
    result.reason = formatReason(
        "refused: only %lld wall cells support the alignment < minimum %lld",
        static_cast<long long>(best.wall_cells), static_cast<long long>(opt.min_wall_cells));
  } else if (best.acceptance < opt.min_acceptance) {
    result.reason = formatReason("refused: acceptance %.4f < minimum %.4f", best.acceptance,
                                 opt.min_acceptance);
  } else if (best.occupied_agreement < opt.min_occupied_agreement) {
    result.reason =
        formatReason("refused: occupied-cell agreement %.3f < minimum %.3f (acceptance %.4f)",
                     best.occupied_agreement, opt.min_occupied_agreement, best.acceptance);
  } else if (best.significance < result.required_significance) {
    result.reason = formatReason("refused: not above chance, significance %.1f < %.1f",
                                 best.significance, result.required_significance);
  } else if (handedness_z >= result.required_separation) {
    result.reason = formatReason(
        "refused: the second map fits better mirrored (by %.1f sigma), which no rigid transform "
        "does (are its axes flipped, e.g. image rows saved bottom-up?)",
        handedness_z);
  } else if (result.contradicted_regions > result.allowed_contradictions) {
    result.reason = formatReason(
        "refused: inconsistent, %d of %d regions contradict the overlay (at most %.1f allowed)",
        result.contradicted_regions, result.regions, result.allowed_contradictions);
  } else if (result.separation_tested && result.separation < result.required_separation) {
    result.reason = formatReason(
        "refused: ambiguous, a rival %.2f m / %.1f deg away (largest cell displacement %.1f "
        "cells) is only %.1f sigma worse (< %.1f)",
        std::hypot(worst_t.mx - top.t.mx, worst_t.my - top.t.my) * res,
        wrapAngle(worst_t.psi - top.t.psi) / kDegToRad, displacementCells(sc, worst_t, top.t),
        result.separation, result.required_separation);
  } else {
    result.reason = formatReason(
        "accepted: acceptance %.4f over %lld cells, significance %.1f (>= %.1f), separation "
        "%s%s",
        best.acceptance, static_cast<long long>(best.overlap_cells), best.significance,
        result.required_significance,
        result.separation_tested
            ? formatReason("%.1f (>= %.1f)", result.separation, result.required_separation).c_str()
            : "not tested",
        prior_kept ? " (at the prior)" : "");
    result.accepted = true;
  }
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
