#pragma once

#include <cstdint>
#include <vector>

#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

struct TimeMapOptions {
  double forgetting_time_s = 600.0;  // C_t of eq. 3
  double initial_value = 1.0;        // value of every cell at start (M0 is fresh), in [0, 1]
  // Δt is clamped to max_step_fraction * C_t so (1 - Δt/C_t) stays positive (eq. 3 needs Δt < C_t).
  // Clamping changes eq. 3 only for steps longer than that (a stalled loop): a cell then decays
  // by at most (1 - max_step_fraction) per step instead of reaching 0 or going negative.
  double max_step_fraction = 0.5;
  // Stamps are renormalised (G is subtracted from every stamp, G reset to 0, O(cells)) when
  // G < -renormalize_below (in [1e-3, 1e6]; small values only make sense in tests). With G bounded
  // by this, exp(G - stamp) keeps an absolute error below 1e-12 (|G| * 2^-52). Default 256: at 10
  // Hz and C_t = 600 s that is once per ~43 h.
  double renormalize_below = 256.0;
  Status validate() const;
};

// The paper's time-map (eq. 3): per-cell reliability in [0, 1], set to 1 where a ray passes
// and decaying by (1 - Δt/C_t) every step. Implemented lazily: a global accumulator
// G = Σ log(1 - Δt_k/C_t) and per cell the value of G when the cell was last set, so that
// value = exp(G - stamp). A step costs O(1), a scan O(cells on its rays).
class TimeMap {
 public:
  TimeMap(const GridGeometry& geometry, const TimeMapOptions& options);

  const GridGeometry& geometry() const { return geometry_; }
  const TimeMapOptions& options() const { return options_; }

  // Advances time by dt_s seconds (eq. 3 for every cell, O(1)). Negative or non-finite dt is
  // ignored and counted in rejectedSteps().
  void step(double dt_s);
  // Sets a cell to 1 (it was just observed).
  void touch(std::int64_t index) { stamps_[index] = accumulator_; }
  // Sets a cell to an arbitrary value in [0, 1] (team merge, import).
  void setValue(std::int64_t index, double value);
  // Current value of a cell.
  double value(std::int64_t index) const;

  // Dense export of a window, quantised to 0..255 (0 = value 0, 255 = value 1, rounding to
  // nearest), row-major within the window. out must hold window.width()*window.height() bytes.
  void exportQuantized(const CellWindow& window, std::uint8_t* out) const;
  // Inverse of exportQuantized (sets values). Both require the window to lie inside the grid
  // (windowInside); decoders check that before calling.
  void importQuantized(const CellWindow& window, const std::uint8_t* in);
  // True when the window is well-formed and lies inside the grid.
  bool windowInside(const CellWindow& window) const;

  double accumulator() const { return accumulator_; }
  std::uint64_t rejectedSteps() const { return rejected_steps_; }
  // Steps whose Δt exceeded max_step_fraction * C_t and were clamped.
  std::uint64_t clampedSteps() const { return clamped_steps_; }
  // How many times the stamps were renormalised.
  std::uint64_t renormalizations() const { return renormalizations_; }
  // Raw stamps (G at the last touch), for code that updates many cells at once.
  double* mutableStamps() { return stamps_.data(); }
  const double* stamps() const { return stamps_.data(); }

 private:
  void renormalize();

  GridGeometry geometry_;
  TimeMapOptions options_;
  double accumulator_ = 0.0;  // G, monotonically non-increasing
  std::vector<double> stamps_;
  std::uint64_t rejected_steps_ = 0;
  std::uint64_t clamped_steps_ = 0;
  std::uint64_t renormalizations_ = 0;
};

}  // namespace deltamap::core
