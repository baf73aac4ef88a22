#pragma once

// Internal fast path of ScanInserter: marks the cells of a grid segment without walking cell by
// cell. Visits exactly the cells of traverseRay's walk (same corner rule); tested against it.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "core/grid/ray_tracer.h"

namespace deltamap::core::detail {

// Marks the cells of the segment s (grid coordinates, already inside [0, W] × [0, H], e.g. by
// clipToGrid) with a non-zero byte in marks (row-major, width × height), and grows *box to
// cover them. The segment is cut at every boundary between cells along its major axis (x when
// |dx| >= |dy|); at boundary k the minor coordinate m_k gives the minor cell index
//   floor(m_k), or ceil(m_k) - 1 when m_k is an integer and the walk arrives there from below
// (the x-first corner rule), clamped to the cells of the two end points. The two cells either
// side of the boundary in that row (column) are marked. Per boundary this is one fixed-point
// add, a shift and a store. m_k within 2^-12 of an integer is recomputed in double directly
// from the end points, so exact corners are decided exactly (and then clamped).
class SegmentMarker {
 public:
  SegmentMarker(int width, int height, std::uint8_t* marks)
      : width_(width), height_(height), marks_(marks) {}

  // Marks the cells of s. When skip_from / skip_to (grid coordinates, on the segment, in that
  // order along it) are given, the cells that touch the segment only between them are left out
  // (the caller marks them otherwise): boundaries there mark cells touching the segment there.
  void mark(const GridSegment& s, CellWindow* box, const double* skip_from = nullptr,
            const double* skip_to = nullptr) const {
    const int cx0 = cell(s.x0, width_), cy0 = cell(s.y0, height_);
    const int cx1 = cell(s.x1, width_), cy1 = cell(s.y1, height_);
    box->x0 = std::min(box->x0, std::min(cx0, cx1));
    box->x1 = std::max(box->x1, std::max(cx0, cx1) + 1);
    box->y0 = std::min(box->y0, std::min(cy0, cy1));
    box->y1 = std::max(box->y1, std::max(cy0, cy1) + 1);
    const std::int64_t w = width_;
    marks_[cy0 * w + cx0] = 1;
    marks_[cy1 * w + cx1] = 1;
    const double dx = s.x1 - s.x0, dy = s.y1 - s.y0;
    if (std::abs(dx) >= std::abs(dy)) {
      // When the end point lies on the far edge of its column (x1 integral moving -x, or x1 = W
      // clamped into the last column), that column spans a full cell width and may hold three
      // rows: mark the row the walk is in when it reaches x1 too.
      if (dx != 0.0 && s.x1 == (dx > 0.0 ? cx1 + 1.0 : static_cast<double>(cx1))) {
        const int r = exactMinor(s.x0, s.y0, dx, dy, s.x1, dy > 0.0);
        marks_[std::min(std::max(r, std::min(cy0, cy1)), std::max(cy0, cy1)) * w + cx1] = 1;
      }
      if (cx0 == cx1) return;
      // Columns are the major axis; rows use ceil - 1 when moving up (+y).
      double lo = 1.0, hi = 0.0;  // empty skip range
      if (skip_from != nullptr) {
        lo = std::min(skip_from[0], skip_to[0]);
        hi = std::max(skip_from[0], skip_to[0]);
      }
      if (dx > 0.0) {
        markMajor<true, 1>(s.x0, s.y0, dx, dy, cx0, cx1, cy0, cy1, dy > 0.0, lo, hi);
      } else {
        markMajor<true, -1>(s.x0, s.y0, dx, dy, cx0, cx1, cy0, cy1, dy > 0.0, lo, hi);
      }
    } else {
      if (s.y1 == (dy > 0.0 ? cy1 + 1.0 : static_cast<double>(cy1))) {  // same for rows
        const int c = exactMinor(s.y0, s.x0, dy, dx, s.y1, dx < 0.0);
        marks_[cy1 * w + std::min(std::max(c, std::min(cx0, cx1)), std::max(cx0, cx1))] = 1;
      }
      if (cy0 == cy1) return;
      // Rows are the major axis; columns use ceil - 1 when moving left (-x): at a corner the
      // walk has already stepped in x when it crosses the row boundary.
      double lo = 1.0, hi = 0.0;
      if (skip_from != nullptr) {
        lo = std::min(skip_from[1], skip_to[1]);
        hi = std::max(skip_from[1], skip_to[1]);
      }
      if (dy > 0.0) {
        markMajor<false, 1>(s.y0, s.x0, dy, dx, cy0, cy1, cx0, cx1, dx < 0.0, lo, hi);
      } else {
        markMajor<false, -1>(s.y0, s.x0, dy, dx, cy0, cy1, cx0, cx1, dx < 0.0, lo, hi);
      }
    }
  }

 private:
  static int cell(double v, int n) {
    const int c = static_cast<int>(v);  // v >= 0 (up to rounding): truncation is floor
    return std::min(std::max(c, 0), n - 1);
  }

  // a: major coordinate, b: minor coordinate. kXMajor: a = x. kSign: direction along a.
  // Boundaries whose major coordinate lies in [skip_lo, skip_hi] (after the first of them) are
  // skipped: see mark().
  template <bool kXMajor, int kSign>
  void markMajor(double a0, double b0, double da, double db, int ca0, int ca1, int cb0, int cb1,
                 bool ceil_rule, double skip_lo, double skip_hi) const {
    const std::int64_t major_stride = kXMajor ? 1 : width_;
    const std::int64_t minor_stride = kXMajor ? width_ : 1;
    const int n = kSign > 0 ? ca1 - ca0 : ca0 - ca1;  // boundaries crossed
    const int lo = std::min(cb0, cb1), hi = std::max(cb0, cb1);
    const double slope = db / da;
    const double a_first = kSign > 0 ? ca0 + 1.0 : static_cast<double>(ca0);
    // The minor coordinate at successive boundaries, in 32.32 fixed point: one integer add per
    // boundary (conversions truncate). Its error stays below n * 2^-32 + 2^-36 cells, far
    // inside the 2^-12 band around integers where the exact computation takes over.
    constexpr double kOne = 4294967296.0;  // 2^32
    const std::int64_t b_fixed0 = static_cast<std::int64_t>((b0 + (a_first - a0) * slope) * kOne);
    const std::int64_t step_fixed = static_cast<std::int64_t>(kSign * slope * kOne);
    constexpr std::uint32_t kBand = 1u << 20;  // 2^-12 cells
    auto minorAt = [&](int k, std::int64_t b_fixed) {
      const std::uint32_t frac = static_cast<std::uint32_t>(b_fixed);
      if (__builtin_expect(static_cast<std::uint32_t>(frac + kBand) < 2 * kBand, 0)) {
        const int r = exactMinor(a0, b0, da, db, a_first + kSign * k, ceil_rule);
        return std::min(std::max(r, lo), hi);
      }
      return static_cast<int>(b_fixed >> 32);
    };
    // Boundaries k with a_first + kSign * k in [skip_lo, skip_hi]: [k_lo, k_hi].
    int skip_begin = n, skip_end = n;
    if (skip_lo <= skip_hi) {
      const double k_lo = kSign > 0 ? std::ceil(skip_lo - a_first) : std::ceil(a_first - skip_hi);
      const double k_hi = kSign > 0 ? std::floor(skip_hi - a_first) : std::floor(a_first - skip_lo);
      if (k_lo + 1.0 <= k_hi && k_lo >= 0.0 && k_lo < n) {
        skip_begin = static_cast<int>(k_lo) + 1;
        skip_end = static_cast<int>(std::min<double>(k_hi, n - 1)) + 1;
      }
    }
    // Cell (ca, cb) lives at ca * major_stride + cb * minor_stride. Columns (x-major): the pair
    // either side of boundary k, adjacent bytes of one row, starts at
    // min(ca0 + k*kSign, ca0 + (k+1)*kSign). Rows (y-major): the row before boundary k gets
    // its entry and exit columns (one cache line), the last row is finished after the loop.
    std::uint8_t* base = marks_ + (kSign > 0 || !kXMajor ? ca0 : ca0 - 1) * major_stride;
    int prev = cb0;
    auto run = [&](int k_begin, int k_end) {
      std::int64_t b_fixed = b_fixed0 + k_begin * step_fixed;
      for (int k = k_begin; k < k_end; ++k, b_fixed += step_fixed) {
        const int r = minorAt(k, b_fixed);
        std::uint8_t* p = base + static_cast<std::int64_t>(kSign * k) * major_stride +
                          static_cast<std::int64_t>(r) * minor_stride;
        if constexpr (kXMajor) {
          const std::uint16_t two = 0x0101;
          std::memcpy(p, &two, sizeof(two));
        } else {
          p[0] = 1;
          p[prev - r] = 1;
          prev = r;
        }
      }
    };
    run(0, skip_begin);
    if (skip_begin < n) {
      if constexpr (!kXMajor) {  // the row before boundary skip_end starts at its column
        prev = minorAt(skip_end - 1, b_fixed0 + (skip_end - 1) * step_fixed);
      }
      run(skip_end, n);
    }
    if constexpr (!kXMajor) {  // the last row: from the last boundary's column to the end cell
      marks_[static_cast<std::int64_t>(ca1) * major_stride + prev] = 1;
    }
  }

  // Minor cell index at the major boundary a (an integer), computed from the end points.
  static int exactMinor(double a0, double b0, double da, double db, double a, bool ceil_rule) {
    const double b = ((a - a0) * db) / da + b0;
    const double f = std::floor(b);
    int r = static_cast<int>(f);
    if (ceil_rule && f == b) r -= 1;
    return r;
  }

  int width_;
  int height_;
  std::uint8_t* marks_;
};

}  // namespace deltamap::core::detail
