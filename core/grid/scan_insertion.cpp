#include "core/grid/scan_insertion.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <sstream>

#include "core/common/check.h"
#include "core/grid/ray_tracer.h"
#include "core/grid/segment_marker.h"

namespace deltamap::core {

Status ScanInsertionOptions::validate() const {
  if (!std::isfinite(max_free_range_m) || max_free_range_m < 0.0) {
    std::ostringstream s;
    s << "scan insertion max_free_range_m must be finite and >= 0, got " << max_free_range_m;
    return invalidArgument(s.str());
  }
  if (!(hit_offset_cells >= 0.0 && hit_offset_cells <= 1.0)) {
    std::ostringstream s;
    s << "scan insertion hit_offset_cells must be in [0, 1], got " << hit_offset_cells;
    return invalidArgument(s.str());
  }
  return Status::ok();
}

ScanInserter::ScanInserter(const GridGeometry& geometry, const ScanInsertionOptions& options)
    : geometry_(geometry), options_(options) {
  DELTAMAP_CHECK(options_.validate().isOk());
  DELTAMAP_CHECK(geometry_.cellCount() > 0);
  // 8 spare bytes so applyMarks may read a whole 8-byte chunk at the end of the last row.
  marks_.assign(static_cast<std::size_t>(geometry_.cellCount()) + 8, 0);
  clearDirty();
}

void ScanInserter::clearDirty() { dirty_ = CellWindow{0, 0, 0, 0}; }

template <bool kOccupancy, bool kTimeMap>
void ScanInserter::applyMarks(const CellWindow& window, OccupancyGrid* grid, TimeMap* time_map) {
  const std::int64_t width = geometry_.width();
  std::int16_t* occ = nullptr;
  std::int16_t lo = 0, hi = 0;
  std::int16_t delta[4] = {0, 0, 0, 0};  // by mark value: untouched, miss, hit
  if constexpr (kOccupancy) {
    occ = grid->mutableData().data();
    lo = grid->options().clamp_min;
    hi = grid->options().clamp_max;
    delta[1] = grid->options().miss_delta;
    delta[2] = grid->options().hit_delta;
  }
  double* stamps = nullptr;
  double g = 0.0;
  if constexpr (kTimeMap) {
    stamps = time_map->mutableStamps();
    g = time_map->accumulator();
  }
  std::uint8_t* marks = marks_.data();
  auto applyOne = [&](std::int64_t i, std::uint8_t m) {
    if constexpr (kOccupancy) {
      const int v = occ[i] + delta[m];
      occ[i] = static_cast<std::int16_t>(v < lo ? lo : (v > hi ? hi : v));
    }
    if constexpr (kTimeMap) stamps[i] = g;
  };
  // Marked cells come in dense runs (near the laser every cell of the sector is crossed), so
  // the window is scanned in 8-cell chunks: an empty chunk costs a load and a compare, a full
  // one is updated without branches, a partial one cell by cell.
  constexpr std::uint64_t kLow = 0x0101010101010101ULL, kHigh = 0x8080808080808080ULL;
  for (int y = window.y0; y < window.y1; ++y) {
    const std::int64_t row = y * width;
    std::int64_t i = row + window.x0;
    const std::int64_t end = row + window.x1;
    for (; i + 8 <= end; i += 8) {
      std::uint64_t chunk;
      std::memcpy(&chunk, marks + i, sizeof(chunk));
      if (chunk == 0) continue;
      std::memset(marks + i, 0, 8);
      if (((chunk - kLow) & ~chunk & kHigh) == 0) {  // no zero byte: all 8 cells marked
        if constexpr (kOccupancy) {
#if defined(__SSE2__)
          // Mark bytes (1 miss, 2 hit) widened to 16 bits; delta = miss, or hit where 2.
          const __m128i m16 = _mm_unpacklo_epi8(
              _mm_loadl_epi64(reinterpret_cast<const __m128i*>(&chunk)), _mm_setzero_si128());
          const __m128i is_hit = _mm_cmpeq_epi16(m16, _mm_set1_epi16(2));
          const __m128i d = _mm_add_epi16(
              _mm_set1_epi16(delta[1]),
              _mm_and_si128(is_hit,
                            _mm_set1_epi16(static_cast<std::int16_t>(delta[2] - delta[1]))));
          __m128i* o = reinterpret_cast<__m128i*>(occ + i);
          const __m128i v = _mm_adds_epi16(_mm_loadu_si128(o), d);
          _mm_storeu_si128(o,
                           _mm_min_epi16(_mm_max_epi16(v, _mm_set1_epi16(lo)), _mm_set1_epi16(hi)));
#else
          for (int j = 0; j < 8; ++j) {
            const std::uint8_t m = static_cast<std::uint8_t>(chunk >> (8 * j));
            const int v = occ[i + j] + (m == 2 ? delta[2] : delta[1]);
            occ[i + j] = static_cast<std::int16_t>(v < lo ? lo : (v > hi ? hi : v));
          }
#endif
        }
        if constexpr (kTimeMap) {
          for (int j = 0; j < 8; ++j) stamps[i + j] = g;
        }
      } else {
#if defined(__SSE2__)
        // Partly marked (far from the laser, where beams separate): the same update blended
        // by lane masks, so unmarked cells keep their exact values and nothing branches.
        const __m128i zero = _mm_setzero_si128();
        const __m128i m16 =
            _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(&chunk)), zero);
        const __m128i marked = _mm_xor_si128(_mm_cmpeq_epi16(m16, zero), _mm_set1_epi16(-1));
        if constexpr (kOccupancy) {
          const __m128i is_hit = _mm_cmpeq_epi16(m16, _mm_set1_epi16(2));
          const __m128i d = _mm_add_epi16(
              _mm_set1_epi16(delta[1]),
              _mm_and_si128(is_hit,
                            _mm_set1_epi16(static_cast<std::int16_t>(delta[2] - delta[1]))));
          __m128i* o = reinterpret_cast<__m128i*>(occ + i);
          const __m128i old = _mm_loadu_si128(o);
          const __m128i upd = _mm_min_epi16(
              _mm_max_epi16(_mm_adds_epi16(old, d), _mm_set1_epi16(lo)), _mm_set1_epi16(hi));
          _mm_storeu_si128(o,
                           _mm_or_si128(_mm_and_si128(marked, upd), _mm_andnot_si128(marked, old)));
        }
        if constexpr (kTimeMap) {
          const __m128d gg = _mm_set1_pd(g);
          const __m128i lo32 = _mm_unpacklo_epi16(marked, marked);  // cells 0..3
          const __m128i hi32 = _mm_unpackhi_epi16(marked, marked);  // cells 4..7
          const __m128i m64[4] = {_mm_unpacklo_epi32(lo32, lo32), _mm_unpackhi_epi32(lo32, lo32),
                                  _mm_unpacklo_epi32(hi32, hi32), _mm_unpackhi_epi32(hi32, hi32)};
          for (int q = 0; q < 4; ++q) {
            double* p = stamps + i + 2 * q;
            const __m128d mask = _mm_castsi128_pd(m64[q]);
            const __m128d old = _mm_loadu_pd(p);
            _mm_storeu_pd(p, _mm_or_pd(_mm_and_pd(mask, gg), _mm_andnot_pd(mask, old)));
          }
        }
#else
        for (int j = 0; j < 8; ++j) {
          const std::uint8_t m = static_cast<std::uint8_t>(chunk >> (8 * j));
          if (m != 0) applyOne(i + j, m);
        }
#endif
      }
    }
    for (; i < end; ++i) {
      const std::uint8_t m = marks[i];
      if (m == 0) continue;
      marks[i] = 0;
      applyOne(i, m);
    }
  }
}

void ScanInserter::traceClipped(double x0, double y0, double x1, double y1,
                                const detail::SegmentMarker& marker, CellWindow* win,
                                const double* skip_from, const double* skip_to) {
  detail::GridSegment seg;
  seg.x0 = x0;
  seg.y0 = y0;
  seg.x1 = x1;
  seg.y1 = y1;
  const double w = geometry_.width(), h = geometry_.height();
  const bool inside =
      x0 >= 0.0 && y0 >= 0.0 && x1 >= 0.0 && y1 >= 0.0 && x0 < w && y0 < h && x1 < w && y1 < h;
  if (!inside && !detail::clipToGrid(geometry_, &seg)) return;
  marker.mark(seg, win, skip_from, skip_to);
}

void ScanInserter::planSector(int first, int last, double increment, bool ccw, double ox,
                              double oy) {
  const int n = last - first;  // angular span n * increment <= π
  if (n < 2) return;
  // Radius within which every cell fully inside the sector is crossed by some beam: beams
  // reach that far, and a unit cell within R subtends more than 2 asin(0.5 / R) > increment.
  double radius = beam_len_[first];
  for (int k = first; k <= last; ++k) radius = std::min(radius, beam_len_[k]);
  radius = std::min(radius - 0.01, 0.999 * 0.5 / std::sin(0.5 * increment));
  constexpr double kSqrt2 = 1.41421356237309505;
  const double split_to = radius - kSqrt2 - 0.01;  // cells touched before this are inside R
  if (split_to < 6.0) return;
  const int lo = ccw ? first : last, hi = ccw ? last : first;
  bool any = false;
  for (int k = first + 1; k < last; ++k) {
    // A beam at angle alpha from the nearer sector edge is farther than sqrt(2) cells from both
    // edge lines beyond sqrt(2) / sin(alpha): from there on every cell it touches is in the
    // sector. sin(alpha) to each edge comes from the cross products of the unit directions.
    const double sin_lo = beam_ux_[lo] * beam_uy_[k] - beam_uy_[lo] * beam_ux_[k];
    const double sin_hi = beam_ux_[k] * beam_uy_[hi] - beam_uy_[k] * beam_ux_[hi];
    const double sin_alpha = std::min(sin_lo, sin_hi);
    if (!(sin_alpha > 1e-3)) continue;
    const double split_from = kSqrt2 / sin_alpha + 0.01;
    if (split_from >= split_to) continue;
    any = true;
    split_from_[k] = split_from;
    split_to_[k] = split_to;
  }
  if (!any) return;
  last_filled_cells_ +=
      fillSector(ox, oy, beam_ux_[lo], beam_uy_[lo], beam_ux_[hi], beam_uy_[hi], radius);
}

std::int64_t ScanInserter::fillSector(double ox, double oy, double lo_x, double lo_y, double hi_x,
                                      double hi_y, double radius) {
  // Marks every cell lying entirely (with a 1e-6 cell margin) inside the disc of `radius`
  // around (ox, oy) and inside the cone between the directions lo (counter-clockwise) to hi.
  // The set is convex, so a cell is inside when its four corners are: per row, intersect the
  // intervals the region cuts from the row's lower and upper lines.
  constexpr double kMargin = 1e-6;
  const int width = geometry_.width(), height = geometry_.height();
  const double lo_slope = lo_y != 0.0 ? lo_x / lo_y : 0.0;
  const double hi_slope = hi_y != 0.0 ? hi_x / hi_y : 0.0;
  auto interval = [&](double c, double* l, double* u) {
    const double dy = c - oy;
    const double d2 = radius * radius - dy * dy;
    if (d2 <= 0.0) return false;
    const double hw = std::sqrt(d2);
    *l = ox - hw;
    *u = ox + hw;
    // cross(lo, p - o) >= 0
    if (lo_y > 0.0) {
      *u = std::min(*u, ox + lo_slope * dy);
    } else if (lo_y < 0.0) {
      *l = std::max(*l, ox + lo_slope * dy);
    } else if (lo_x * dy < 0.0) {
      return false;
    }
    // cross(p - o, hi) >= 0
    if (hi_y > 0.0) {
      *l = std::max(*l, ox + hi_slope * dy);
    } else if (hi_y < 0.0) {
      *u = std::min(*u, ox + hi_slope * dy);
    } else if (hi_x * dy > 0.0) {
      return false;
    }
    return *l < *u;
  };
  // Rows spanned by the sector: the origin, both edge ends, and the top / bottom of the disc
  // when the cone contains straight up / down.
  double y_min = std::min({oy, oy + radius * lo_y, oy + radius * hi_y});
  double y_max = std::max({oy, oy + radius * lo_y, oy + radius * hi_y});
  if (lo_x >= 0.0 && hi_x <= 0.0) y_max = oy + radius;  // cross(lo, up) >= 0, cross(up, hi) >= 0
  if (lo_x <= 0.0 && hi_x >= 0.0) y_min = oy - radius;  // the same for straight down
  // Clamped as doubles before converting: a wild pose may put the laser far outside.
  const double y_first = std::max(0.0, std::floor(y_min));
  const double y_last = std::min(height - 1.0, std::floor(y_max));
  if (!(y_first <= y_last)) return 0;
  const int y_begin = static_cast<int>(y_first), y_end = static_cast<int>(y_last);
  std::int64_t filled = 0;
  double l0 = 0.0, u0 = 0.0;
  bool ok0 = y_begin <= y_end && interval(y_begin, &l0, &u0);
  for (int cy = y_begin; cy <= y_end; ++cy) {
    double l1 = 0.0, u1 = 0.0;
    const bool ok1 = interval(cy + 1.0, &l1, &u1);
    const bool row_ok = ok0 && ok1;
    const double l = std::max(l0, l1) + kMargin, u = std::min(u0, u1) - kMargin;
    ok0 = ok1;
    l0 = l1;
    u0 = u1;
    if (!row_ok || !(l < u) || u < 1.0 || l > width) continue;
    const int x_begin = static_cast<int>(std::max(0.0, std::ceil(l)));
    const int x_end = static_cast<int>(std::min(width - 1.0, std::floor(u) - 1.0));
    if (x_begin > x_end) continue;
    std::memset(marks_.data() + static_cast<std::int64_t>(cy) * width + x_begin, 1,
                static_cast<std::size_t>(x_end - x_begin + 1));
    filled += x_end - x_begin + 1;
  }
  return filled;
}

void ScanInserter::insert(const Pose2& T_world_laser, const Scan& scan, OccupancyGrid* grid,
                          TimeMap* time_map) {
  if (!T_world_laser.isFinite()) {
    ++rejected_scans_;
    return;
  }
  if (grid != nullptr) DELTAMAP_CHECK(grid->geometry().sameAs(geometry_));
  if (time_map != nullptr) DELTAMAP_CHECK(time_map->geometry().sameAs(geometry_));
  if (!options_.update_occupancy) grid = nullptr;
  const int beams = std::min(std::max(scan.beam_count, 0), kMaxBeams);
  if (beams != cached_beam_count_ || scan.angle_min_rad != cached_angle_min_rad_ ||
      scan.angle_increment_rad != cached_increment_rad_) {
    for (int i = 0; i < beams; ++i) {
      beam_cos_[i] = std::cos(scan.angle(i));
      beam_sin_[i] = std::sin(scan.angle(i));
    }
    cached_beam_count_ = beams;
    cached_angle_min_rad_ = scan.angle_min_rad;
    cached_increment_rad_ = scan.angle_increment_rad;
  }
  double ox, oy;
  geometry_.worldToGrid(T_world_laser.x_m, T_world_laser.y_m, &ox, &oy);
  const double rel = T_world_laser.theta_rad - geometry_.origin().theta_rad;
  const double cr = std::cos(rel), sr = std::sin(rel);
  const double inv_res = 1.0 / geometry_.resolution();
  const int width = geometry_.width(), height = geometry_.height();
  CellWindow win{width, height, 0, 0};
  const detail::SegmentMarker marker(width, height, marks_.data());
  hit_count_ = 0;
  last_filled_cells_ = 0;

  // Pass 1: which beams are traced, their direction in the grid frame and length in cells.
  for (int i = 0; i < beams; ++i) {
    const std::uint8_t flags = scan.flags[i];
    const double r = scan.ranges_m[i];
    beam_state_[i] = kSkip;
    split_from_[i] = 0.0;
    if (flags & (kBeamInvalid | kBeamDazzle)) {
      ++skipped_beams_;
      continue;
    }
    double range_m;
    if (scan.hasReturn(i)) {
      range_m = r;
      beam_state_[i] = kHit;
    } else if ((flags & kBeamOverflow) || r >= scan.range_max_m) {
      if (options_.max_free_range_m <= 0.0) {
        ++skipped_beams_;
        continue;
      }
      // Nothing is known beyond the sensor's own range limit.
      range_m = std::isfinite(scan.range_max_m) && scan.range_max_m > 0.0
                    ? std::min(options_.max_free_range_m, static_cast<double>(scan.range_max_m))
                    : options_.max_free_range_m;
      beam_state_[i] = kFree;
    } else {  // below range_min or NaN
      ++skipped_beams_;
      continue;
    }
    beam_ux_[i] = cr * beam_cos_[i] - sr * beam_sin_[i];
    beam_uy_[i] = sr * beam_cos_[i] + cr * beam_sin_[i];
    beam_len_[i] = range_m * inv_res + (beam_state_[i] == kHit ? options_.hit_offset_cells : 0.0);
  }

  // Pass 2: near the laser the beams of a run of consecutive traced beams overlap; the cells
  // every one of them must cross are filled directly and the beams traced only where they
  // leave that region (see fillSector).
  const double increment = std::abs(scan.angle_increment_rad);
  if (increment > 0.0 && increment < 0.5) {
    // Sectors of at most half a turn: the fill region (disc ∩ two half-planes) stays convex
    // (a 180° scan is one sector).
    const int chunk = std::max(2, static_cast<int>(std::floor(M_PI / increment + 1e-9)));
    int i = 0;
    while (i < beams) {
      if (beam_state_[i] == kSkip) {
        ++i;
        continue;
      }
      int j = i;
      while (j + 1 < beams && beam_state_[j + 1] != kSkip) ++j;
      for (int a = i; a < j; a += chunk) {
        planSector(a, std::min(j, a + chunk), increment, scan.angle_increment_rad > 0.0, ox, oy);
      }
      i = j + 1;
    }
  }

  // Pass 3: trace (whole beams, or the parts outside the filled sector), note the hits.
  for (int i = 0; i < beams; ++i) {
    if (beam_state_[i] == kSkip) continue;
    const double ux = beam_ux_[i], uy = beam_uy_[i], len = beam_len_[i];
    const double ex = ox + ux * len, ey = oy + uy * len;
    if (split_from_[i] > 0.0) {
      const double from[2] = {ox + ux * split_from_[i], oy + uy * split_from_[i]};
      const double to[2] = {ox + ux * split_to_[i], oy + uy * split_to_[i]};
      traceClipped(ox, oy, ex, ey, marker, &win, from, to);
    } else {
      traceClipped(ox, oy, ex, ey, marker, &win, nullptr, nullptr);
    }
    if (beam_state_[i] == kHit) {
      const double fx = std::floor(ex), fy = std::floor(ey);
      if (fx >= 0.0 && fy >= 0.0 && fx < width && fy < height) {
        hit_cells_[hit_count_++] = static_cast<std::int64_t>(fy) * width + static_cast<int>(fx);
      }
    }
  }
  for (int k = 0; k < hit_count_; ++k) marks_[hit_cells_[k]] = 2;
  if (win.empty()) return;
  if (grid != nullptr && time_map != nullptr) {
    applyMarks<true, true>(win, grid, time_map);
  } else if (grid != nullptr) {
    applyMarks<true, false>(win, grid, time_map);
  } else if (time_map != nullptr) {
    applyMarks<false, true>(win, grid, time_map);
  } else {
    applyMarks<false, false>(win, grid, time_map);
  }
  if (dirty_.empty()) {
    dirty_ = win;
  } else {
    dirty_.x0 = std::min(dirty_.x0, win.x0);
    dirty_.y0 = std::min(dirty_.y0, win.y0);
    dirty_.x1 = std::max(dirty_.x1, win.x1);
    dirty_.y1 = std::max(dirty_.y1, win.y1);
  }
}

}  // namespace deltamap::core
