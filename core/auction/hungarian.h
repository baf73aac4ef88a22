#pragma once

#include <vector>

namespace deltamap::core {

// The Hungarian method (Kuhn–Munkres; the shortest-augmenting-path form with potentials,
// O(n^2 m) for n <= m): the optimal, centralised assignment of robots to goals that the paper
// (§4.1) sets the distributed auction against. Rows are robots, columns goals; each row gets at
// most one column and each column at most one row; as many pairs as min(rows, cols) are made
// where finite costs allow. Infinite (or NaN) costs forbid a pair. Buffers are kept between
// calls; a call no larger than the largest before allocates nothing.
class HungarianSolver {
 public:
  // Solves the rows x cols problem (cost row-major). row_to_col gets, per row, its column or -1
  // (resized to rows). Returns the total cost of the pairs made (0 when none). Among
  // assignments with the most finite pairs, the total is minimal.
  double solve(const double* cost, int rows, int cols, std::vector<int>* row_to_col);

 private:
  std::vector<double> a_;  // the (transposed when rows > cols) cost, forbidden pairs priced big
  std::vector<double> u_, v_, minv_;
  std::vector<int> p_, way_;
  std::vector<char> used_;
};

}  // namespace deltamap::core
