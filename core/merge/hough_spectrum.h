#pragma once

#include <cstdint>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/status.h"

namespace deltamap::core {

// Hough spectrum of the occupied cells of a grid (Carpin 2008, §3): the Hough transform
// HT(ρ, θ) with ρ = x cos θ + y sin θ (x, y in cells from the window centre, ρ in 1-cell bins)
// and HS(θ_k) = Σ_ρ HT(ρ, θ_k)², normalised to a maximum of 1. θ_k = k π / bins, k < bins.
// The spectrum does not change when the grid is translated and shifts circularly when it is
// rotated: a grid rotated by ψ has HS'(θ) = HS(θ − ψ).
class HoughSpectrum {
 public:
  // Computes the spectrum of the occupied cells of `grid` inside `window` (clipped to the
  // grid) at `bins` angles over [0, π). Refuses bins outside [4, 3600], a cell buffer whose
  // size does not match the geometry, and a window without any occupied cell.
  static Result<HoughSpectrum> compute(const TriStateGrid& grid, const CellWindow& window,
                                       int bins);
  // Spectrum of the whole grid.
  static Result<HoughSpectrum> compute(const TriStateGrid& grid, int bins);
  // Spectrum of a point set (x, y in cells from the centre of a window of the given half
  // diagonal, which bounds |ρ|): e.g. the structure cells of a grid without its speckle.
  // Refuses bins outside [4, 3600], mismatched or empty point lists.
  static Result<HoughSpectrum> fromPoints(const std::vector<float>& xs,
                                          const std::vector<float>& ys, double half_diagonal,
                                          int bins);

  int bins() const { return static_cast<int>(values_.size()); }
  // Angular width of one bin (rad).
  double binWidthRad() const;
  // Normalised spectrum values, one per bin, max 1.
  const std::vector<double>& values() const { return values_; }
  // Number of occupied cells that voted.
  std::int64_t occupiedCells() const { return occupied_cells_; }

 private:
  std::vector<double> values_;
  std::int64_t occupied_cells_ = 0;
};

// Circular cross-correlation CC(k) = Σ_i a(i) b((i + k) mod n) of two equally long sequences.
// If b is a shifted circularly by s bins (b(i) = a(i − s)), CC peaks at k = s.
std::vector<double> circularCrossCorrelation(const std::vector<double>& a,
                                             const std::vector<double>& b);

// A local maximum of a circular sequence, with a sub-bin position from a parabola through the
// maximum and its two neighbours.
struct CircularPeak {
  int index = 0;
  double position = 0.0;  // in bins, in [0, n)
  double value = 0.0;
};

// Strict-left / non-strict-right local maxima of a circular sequence, highest first, at most
// max_count of them (all when max_count <= 0). Rises below 1e-9 of the largest magnitude are
// rounding noise, so a constant sequence has no maximum.
std::vector<CircularPeak> circularLocalMaxima(const std::vector<double>& values, int max_count);

}  // namespace deltamap::core
