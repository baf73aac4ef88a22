#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace deltamap::core {

// Zhang–Suen thinning ("A fast parallel algorithm for thinning digital patterns", CACM 27(3),
// 1984; the paper's [12]) with exactly the output of OpenCV's
// cv::ximgproc::thinning(src, dst, THINNING_ZHANGSUEN): same two parallel sub-iterations, same
// conditions, border pixels never removed, repeated until an iteration removes nothing.
// OpenCV rescans the whole image in every sub-iteration (690 ms on a 700 x 700 map whose
// corridors are 100 cells wide); this one keeps the list of contour pixels (foreground with a
// background 8-neighbour, the only ones the conditions can remove) and re-evaluates only those,
// so its cost grows with the area removed plus the contour length per iteration. Buffers are
// sized once for the image size; thinning an image of that size again allocates nothing.
class ZhangSuenThinning {
 public:
  ZhangSuenThinning(int rows, int cols);

  // Thins a CV_8UC1 image of the constructed size (non-zero = foreground; OpenCV divides by 255
  // with rounding, so values below 128 count as background, as there). *dst receives 0 / 255
  // (reallocated only if its size or type differ). src and dst may be the same Mat.
  // Returns the number of (two sub-iteration) passes made.
  int thin(const cv::Mat& src, cv::Mat* dst);

 private:
  // One sub-iteration (0 or 1) over the candidate list; returns the number of pixels removed.
  int subIteration(int iter);
  bool removable(int index, int iter) const;
  void addCandidate(int index);

  int rows_ = 0;
  int cols_ = 0;
  std::vector<std::uint8_t> image_;       // 0 / 1, row-major
  std::vector<std::uint8_t> in_list_;     // 1 while the pixel is in candidates_
  std::vector<std::int32_t> candidates_;  // contour pixels of the interior
  std::vector<std::int32_t> next_;        // scratch for the next candidate list
  std::vector<std::int32_t> removed_;     // pixels marked in the current sub-iteration
};

}  // namespace deltamap::core
