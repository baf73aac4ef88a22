#pragma once

#include <cstdint>

#include "core/grid/occupancy_grid.h"
#include "core/types/status.h"

namespace deltamap::core {

// Counts behind the acceptance index of Birk & Carpin (2006).
struct AcceptanceResult {
  std::int64_t agree = 0;     // cells known in both and equal (both free or both occupied)
  std::int64_t disagree = 0;  // one free, the other occupied
  // agree / (agree + disagree); 0 when no cell is known in both.
  double index() const {
    const std::int64_t n = agree + disagree;
    return n == 0 ? 0.0 : static_cast<double>(agree) / static_cast<double>(n);
  }
};

// Acceptance index between two grids of the same geometry; unknown cells count for neither.
// A geometry mismatch is an error (kInvalidArgument naming both sizes), never a silent score.
Result<AcceptanceResult> acceptanceIndex(const TriStateGrid& a, const TriStateGrid& b);
Result<AcceptanceResult> acceptanceIndex(const OccupancyGrid& a, const OccupancyGrid& b);
// Same, restricted to a window of cells.
Result<AcceptanceResult> acceptanceIndex(const TriStateGrid& a, const TriStateGrid& b,
                                         const CellWindow& window);

}  // namespace deltamap::core
