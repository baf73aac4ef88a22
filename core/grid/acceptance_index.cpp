#include "core/grid/acceptance_index.h"

#include <sstream>

namespace deltamap::core {
namespace {

Status checkSameGeometry(const GridGeometry& a, const GridGeometry& b) {
  if (a.sameAs(b)) return Status::ok();
  return invalidArgument("acceptance index needs grids of the same geometry, got " +
                         describeGeometry(a) + " and " + describeGeometry(b));
}

Status checkCellCount(const TriStateGrid& g, const char* which) {
  if (static_cast<std::int64_t>(g.cells.size()) == g.geometry.cellCount()) return Status::ok();
  std::ostringstream s;
  s << "acceptance index: grid " << which << " holds " << g.cells.size()
    << " cells but its geometry " << describeGeometry(g.geometry) << " needs "
    << g.geometry.cellCount();
  return invalidArgument(s.str());
}

// Adds the agree / disagree counts of one row segment; values other than free / occupied
// count as unknown.
template <typename A, typename B>
void countRow(const A* a, const B* b, int n, AcceptanceResult* r, const OccupancyGrid* ga,
              const OccupancyGrid* gb) {
  std::int64_t agree = 0, disagree = 0;
  for (int i = 0; i < n; ++i) {
    std::uint8_t sa, sb;
    if constexpr (sizeof(A) == 1) {
      sa = a[i];
    } else {
      sa = static_cast<std::uint8_t>(ga->stateOf(a[i]));
    }
    if constexpr (sizeof(B) == 1) {
      sb = b[i];
    } else {
      sb = static_cast<std::uint8_t>(gb->stateOf(b[i]));
    }
    const bool known = sa <= 1 && sb <= 1;
    agree += known && sa == sb;
    disagree += known && sa != sb;
  }
  r->agree += agree;
  r->disagree += disagree;
}

}  // namespace

Result<AcceptanceResult> acceptanceIndex(const TriStateGrid& a, const TriStateGrid& b) {
  return acceptanceIndex(a, b, a.geometry.fullWindow());
}

Result<AcceptanceResult> acceptanceIndex(const TriStateGrid& a, const TriStateGrid& b,
                                         const CellWindow& window) {
  if (Status s = checkSameGeometry(a.geometry, b.geometry); !s.isOk()) return s;
  if (Status s = checkCellCount(a, "a"); !s.isOk()) return s;
  if (Status s = checkCellCount(b, "b"); !s.isOk()) return s;
  const GridGeometry& g = a.geometry;
  if (window.x0 < 0 || window.y0 < 0 || window.x1 > g.width() || window.y1 > g.height() ||
      window.x0 > window.x1 || window.y0 > window.y1) {
    std::ostringstream s;
    s << "acceptance index window [" << window.x0 << ", " << window.x1 << ") x [" << window.y0
      << ", " << window.y1 << ") does not lie inside the " << g.width() << "x" << g.height()
      << " grid";
    return invalidArgument(s.str());
  }
  AcceptanceResult r;
  for (int y = window.y0; y < window.y1; ++y) {
    const std::int64_t off = static_cast<std::int64_t>(y) * g.width() + window.x0;
    countRow(a.cells.data() + off, b.cells.data() + off, window.width(), &r,
             static_cast<const OccupancyGrid*>(nullptr),
             static_cast<const OccupancyGrid*>(nullptr));
  }
  return r;
}

Result<AcceptanceResult> acceptanceIndex(const OccupancyGrid& a, const OccupancyGrid& b) {
  if (Status s = checkSameGeometry(a.geometry(), b.geometry()); !s.isOk()) return s;
  AcceptanceResult r;
  countRow(a.data().data(), b.data().data(), static_cast<int>(a.data().size()), &r, &a, &b);
  return r;
}

}  // namespace deltamap::core
