#include "core/merge/hough_spectrum.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace deltamap::core {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kMinBins = 4;
constexpr int kMaxBins = 3600;

CellWindow clipWindow(const CellWindow& w, const GridGeometry& g) {
  return {std::max(w.x0, 0), std::max(w.y0, 0), std::min(w.x1, g.width()),
          std::min(w.y1, g.height())};
}

}  // namespace

Result<HoughSpectrum> HoughSpectrum::compute(const TriStateGrid& grid, int bins) {
  return compute(grid, grid.geometry.fullWindow(), bins);
}

Result<HoughSpectrum> HoughSpectrum::compute(const TriStateGrid& grid, const CellWindow& window,
                                             int bins) {
  if (bins < kMinBins || bins > kMaxBins) {
    return invalidArgument("Hough spectrum: bins " + std::to_string(bins) + " outside [" +
                           std::to_string(kMinBins) + ", " + std::to_string(kMaxBins) + "]");
  }
  const GridGeometry& g = grid.geometry;
  if (static_cast<std::int64_t>(grid.cells.size()) != g.cellCount()) {
    return invalidArgument("Hough spectrum: grid has " + std::to_string(grid.cells.size()) +
                           " cells, geometry says " + std::to_string(g.cellCount()));
  }
  const CellWindow w = clipWindow(window, g);
  if (w.empty()) return invalidArgument("Hough spectrum: empty window");

  // Occupied cell centres relative to the window centre, in cells.
  const double cx = 0.5 * (w.x0 + w.x1);
  const double cy = 0.5 * (w.y0 + w.y1);
  std::vector<float> xs, ys;
  for (int y = w.y0; y < w.y1; ++y) {
    const std::uint8_t* row = grid.cells.data() + static_cast<std::int64_t>(y) * g.width();
    for (int x = w.x0; x < w.x1; ++x) {
      if (row[x] == static_cast<std::uint8_t>(CellState::kOccupied)) {
        xs.push_back(static_cast<float>(x + 0.5 - cx));
        ys.push_back(static_cast<float>(y + 0.5 - cy));
      }
    }
  }
  if (xs.empty()) {
    return Status(StatusCode::kFailedPrecondition, "Hough spectrum: no occupied cell in window");
  }

  return fromPoints(xs, ys, 0.5 * std::hypot(w.width(), w.height()), bins);
}

Result<HoughSpectrum> HoughSpectrum::fromPoints(const std::vector<float>& xs,
                                                const std::vector<float>& ys, double half_diagonal,
                                                int bins) {
  if (bins < kMinBins || bins > kMaxBins) {
    return invalidArgument("Hough spectrum: bins " + std::to_string(bins) + " outside [" +
                           std::to_string(kMinBins) + ", " + std::to_string(kMaxBins) + "]");
  }
  if (xs.size() != ys.size()) return invalidArgument("Hough spectrum: x and y counts differ");
  if (xs.empty()) return Status(StatusCode::kFailedPrecondition, "Hough spectrum: no point");
  if (!(half_diagonal >= 0.0) || half_diagonal > 1e7) {
    return invalidArgument("Hough spectrum: half diagonal out of range");
  }
  const int rho_offset = static_cast<int>(std::ceil(half_diagonal)) + 1;
  const int rho_bins = 2 * rho_offset + 1;
  std::vector<std::int32_t> accumulator(rho_bins);

  HoughSpectrum spectrum;
  spectrum.values_.assign(bins, 0.0);
  spectrum.occupied_cells_ = static_cast<std::int64_t>(xs.size());
  const std::size_t n = xs.size();
  for (int k = 0; k < bins; ++k) {
    const double theta = kPi * k / bins;
    const float c = static_cast<float>(std::cos(theta));
    const float s = static_cast<float>(std::sin(theta));
    std::fill(accumulator.begin(), accumulator.end(), 0);
    // rho + rho_offset + 0.5 > 0, so truncation is floor: rounding half up, the same for every
    // cell, keeps the histogram exactly shift-invariant (and avoids a libm call per cell).
    const float offset = static_cast<float>(rho_offset) + 0.5f;
    for (std::size_t i = 0; i < n; ++i) {
      const float rho = xs[i] * c + ys[i] * s;
      const int bin = static_cast<int>(rho + offset);
      if (bin >= 0 && bin < rho_bins) ++accumulator[bin];
    }
    double sum = 0.0;
    for (const std::int32_t v : accumulator) sum += static_cast<double>(v) * v;
    spectrum.values_[k] = sum;
  }
  const double peak = *std::max_element(spectrum.values_.begin(), spectrum.values_.end());
  for (double& v : spectrum.values_) v /= peak;
  return spectrum;
}

double HoughSpectrum::binWidthRad() const {
  return values_.empty() ? 0.0 : kPi / static_cast<double>(values_.size());
}

std::vector<double> circularCrossCorrelation(const std::vector<double>& a,
                                             const std::vector<double>& b) {
  const std::size_t n = std::min(a.size(), b.size());
  std::vector<double> cc(n, 0.0);
  for (std::size_t k = 0; k < n; ++k) {
    double sum = 0.0;
    for (std::size_t i = 0; i < n; ++i) sum += a[i] * b[(i + k) % n];
    cc[k] = sum;
  }
  return cc;
}

std::vector<CircularPeak> circularLocalMaxima(const std::vector<double>& values, int max_count) {
  std::vector<CircularPeak> peaks;
  const int n = static_cast<int>(values.size());
  if (n < 3) return peaks;
  // Differences below this are rounding noise (a flat sequence summed in another order).
  double largest = 0.0;
  for (double v : values) largest = std::max(largest, std::abs(v));
  const double eps = 1e-9 * largest;
  for (int k = 0; k < n; ++k) {
    const double left = values[(k + n - 1) % n];
    const double mid = values[k];
    const double right = values[(k + 1) % n];
    if (!(mid > left + eps && mid >= right - eps)) continue;
    if (right > mid) continue;
    // Vertex of the parabola through (-1, left), (0, mid), (1, right).
    const double denom = left - 2.0 * mid + right;
    double offset = denom < 0.0 ? 0.5 * (left - right) / denom : 0.0;
    offset = std::clamp(offset, -0.5, 0.5);
    double position = k + offset;
    if (position < 0.0) position += n;
    if (position >= n) position -= n;
    peaks.push_back({k, position, mid});
  }
  std::sort(peaks.begin(), peaks.end(), [](const CircularPeak& p, const CircularPeak& q) {
    return p.value > q.value || (p.value == q.value && p.index < q.index);
  });
  if (max_count > 0 && static_cast<int>(peaks.size()) > max_count) peaks.resize(max_count);
  return peaks;
}

}  // namespace deltamap::core
