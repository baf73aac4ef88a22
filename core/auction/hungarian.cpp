#include "core/auction/hungarian.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/common/check.h"

namespace deltamap::core {

double HungarianSolver::solve(const double* cost, int rows, int cols,
                              std::vector<int>* row_to_col) {
  DELTAMAP_CHECK(rows >= 0 && cols >= 0);
  row_to_col->assign(static_cast<std::size_t>(rows), -1);
  if (rows == 0 || cols == 0) return 0.0;
  // Work with n <= m: transpose when there are more robots than goals.
  const bool transposed = rows > cols;
  const int n = transposed ? cols : rows, m = transposed ? rows : cols;
  auto at = [&](int i, int j) {  // cost of (row i, column j) of the n x m problem
    return transposed ? cost[static_cast<std::size_t>(j) * cols + i]
                      : cost[static_cast<std::size_t>(i) * cols + j];
  };
  // Forbidden pairs cost more than any assignment of allowed ones, so the optimum first makes
  // as many allowed pairs as possible, then minimises their total.
  double finite_sum = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const double c = at(i, j);
      if (std::isfinite(c)) finite_sum += std::abs(c);
    }
  }
  const double big = 2.0 * finite_sum + 1.0;
  a_.resize(static_cast<std::size_t>(n + 1) * (m + 1));
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < m; ++j) {
      const double c = at(i, j);
      a_[static_cast<std::size_t>(i + 1) * (m + 1) + (j + 1)] = std::isfinite(c) ? c : big;
    }
  }
  const double inf = std::numeric_limits<double>::infinity();
  u_.assign(static_cast<std::size_t>(n + 1), 0.0);
  v_.assign(static_cast<std::size_t>(m + 1), 0.0);
  p_.assign(static_cast<std::size_t>(m + 1), 0);  // p_[j]: row matched to column j (1-based)
  way_.assign(static_cast<std::size_t>(m + 1), 0);
  minv_.resize(static_cast<std::size_t>(m + 1));
  used_.resize(static_cast<std::size_t>(m + 1));
  for (int i = 1; i <= n; ++i) {
    // Augmenting path from row i by Dijkstra on reduced costs.
    p_[0] = i;
    int j0 = 0;
    std::fill(minv_.begin(), minv_.end(), inf);
    std::fill(used_.begin(), used_.end(), 0);
    do {
      used_[static_cast<std::size_t>(j0)] = 1;
      const int i0 = p_[static_cast<std::size_t>(j0)];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (used_[static_cast<std::size_t>(j)]) continue;
        const double cur = a_[static_cast<std::size_t>(i0) * (m + 1) + j] -
                           u_[static_cast<std::size_t>(i0)] - v_[static_cast<std::size_t>(j)];
        if (cur < minv_[static_cast<std::size_t>(j)]) {
          minv_[static_cast<std::size_t>(j)] = cur;
          way_[static_cast<std::size_t>(j)] = j0;
        }
        if (minv_[static_cast<std::size_t>(j)] < delta) {
          delta = minv_[static_cast<std::size_t>(j)];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j) {
        if (used_[static_cast<std::size_t>(j)]) {
          u_[static_cast<std::size_t>(p_[static_cast<std::size_t>(j)])] += delta;
          v_[static_cast<std::size_t>(j)] -= delta;
        } else {
          minv_[static_cast<std::size_t>(j)] -= delta;
        }
      }
      j0 = j1;
    } while (p_[static_cast<std::size_t>(j0)] != 0);
    do {
      const int j1 = way_[static_cast<std::size_t>(j0)];
      p_[static_cast<std::size_t>(j0)] = p_[static_cast<std::size_t>(j1)];
      j0 = j1;
    } while (j0 != 0);
  }
  double total = 0.0;
  for (int j = 1; j <= m; ++j) {
    const int i = p_[static_cast<std::size_t>(j)];
    if (i == 0) continue;
    const double c = at(i - 1, j - 1);
    if (!std::isfinite(c)) continue;  // a forbidden pair: left unassigned
    total += c;
    const int row = transposed ? j - 1 : i - 1, col = transposed ? i - 1 : j - 1;
    (*row_to_col)[static_cast<std::size_t>(row)] = col;
  }
  return total;
}

}  // namespace deltamap::core
