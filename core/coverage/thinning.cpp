#include "core/coverage/thinning.h"

#include <algorithm>

#include "core/common/check.h"

namespace deltamap::core {

ZhangSuenThinning::ZhangSuenThinning(int rows, int cols) : rows_(rows), cols_(cols) {
  DELTAMAP_CHECK(rows > 0 && cols > 0);
  const auto n = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);
  image_.assign(n, 0);
  in_list_.assign(n, 0);
  candidates_.reserve(n);
  next_.reserve(n);
  removed_.reserve(n);
}

bool ZhangSuenThinning::removable(int index, int iter) const {
  const std::uint8_t* p = image_.data() + index;
  const int c = cols_;
  // Neighbours as Zhang & Suen number them: P2 north, clockwise to P9 north-west.
  const int p2 = p[-c], p3 = p[-c + 1], p4 = p[1], p5 = p[c + 1];
  const int p6 = p[c], p7 = p[c - 1], p8 = p[-1], p9 = p[-c - 1];
  const int b = p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9;
  if (b < 2 || b > 6) return false;
  const int a = (p2 == 0 && p3 == 1) + (p3 == 0 && p4 == 1) + (p4 == 0 && p5 == 1) +
                (p5 == 0 && p6 == 1) + (p6 == 0 && p7 == 1) + (p7 == 0 && p8 == 1) +
                (p8 == 0 && p9 == 1) + (p9 == 0 && p2 == 1);
  if (a != 1) return false;
  const int m1 = iter == 0 ? (p2 * p4 * p6) : (p2 * p4 * p8);
  const int m2 = iter == 0 ? (p4 * p6 * p8) : (p2 * p6 * p8);
  return m1 == 0 && m2 == 0;
}

void ZhangSuenThinning::addCandidate(int index) {
  if (in_list_[static_cast<std::size_t>(index)] != 0) return;
  in_list_[static_cast<std::size_t>(index)] = 1;
  next_.push_back(index);
}

int ZhangSuenThinning::subIteration(int iter) {
  // Parallel step: every decision reads the image as it was before this sub-iteration.
  removed_.clear();
  for (const std::int32_t i : candidates_) {
    if (removable(i, iter)) removed_.push_back(i);
  }
  if (removed_.empty()) return 0;
  for (const std::int32_t i : removed_) {
    image_[static_cast<std::size_t>(i)] = 0;
    in_list_[static_cast<std::size_t>(i)] = 0;
  }
  // Survivors stay candidates; foreground interior neighbours of removed pixels join them.
  next_.clear();
  for (const std::int32_t i : candidates_) {
    if (image_[static_cast<std::size_t>(i)] != 0) next_.push_back(i);
  }
  const int offsets[8] = {-cols_ - 1, -cols_, -cols_ + 1, -1, 1, cols_ - 1, cols_, cols_ + 1};
  for (const std::int32_t i : removed_) {
    for (const int o : offsets) {
      const int j = i + o;
      const int y = j / cols_, x = j % cols_;
      if (y < 1 || y > rows_ - 2 || x < 1 || x > cols_ - 2) continue;
      if (image_[static_cast<std::size_t>(j)] != 0) addCandidate(j);
    }
  }
  candidates_.swap(next_);
  return static_cast<int>(removed_.size());
}

int ZhangSuenThinning::thin(const cv::Mat& src, cv::Mat* dst) {
  DELTAMAP_CHECK(src.type() == CV_8UC1 && src.rows == rows_ && src.cols == cols_);
  candidates_.clear();
  for (int y = 0; y < rows_; ++y) {
    const std::uint8_t* row = src.ptr<std::uint8_t>(y);
    std::uint8_t* out = image_.data() + static_cast<std::size_t>(y) * cols_;
    for (int x = 0; x < cols_; ++x) out[x] = row[x] >= 128 ? 1 : 0;
  }
  std::fill(in_list_.begin(), in_list_.end(), 0);
  for (int y = 1; y < rows_ - 1; ++y) {
    for (int x = 1; x < cols_ - 1; ++x) {
      const int i = y * cols_ + x;
      const std::uint8_t* p = image_.data() + i;
      if (*p == 0) continue;
      const int c = cols_;
      if (p[-c] && p[-c + 1] && p[1] && p[c + 1] && p[c] && p[c - 1] && p[-1] && p[-c - 1]) {
        continue;  // interior of a blob: B = 8, not removable until a neighbour goes
      }
      in_list_[static_cast<std::size_t>(i)] = 1;
      candidates_.push_back(i);
    }
  }
  int passes = 0;
  while (true) {
    ++passes;
    const int removed = subIteration(0) + subIteration(1);
    if (removed == 0) break;
  }
  if (dst->rows != rows_ || dst->cols != cols_ || dst->type() != CV_8UC1) {
    dst->create(rows_, cols_, CV_8UC1);
  }
  for (int y = 0; y < rows_; ++y) {
    std::uint8_t* row = dst->ptr<std::uint8_t>(y);
    const std::uint8_t* in = image_.data() + static_cast<std::size_t>(y) * cols_;
    for (int x = 0; x < cols_; ++x) row[x] = in[x] != 0 ? 255 : 0;
  }
  return passes;
}

}  // namespace deltamap::core
