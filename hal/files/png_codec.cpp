#include "hal/files/png_codec.h"

#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace deltamap::hal {
namespace {

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

std::uint32_t bigEndian32(std::string_view bytes, std::size_t at) {
  return (static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[at])) << 24) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[at + 1])) << 16) |
         (static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[at + 2])) << 8) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(bytes[at + 3]));
}

}  // namespace

bool looksLikePng(std::string_view bytes) {
  if (bytes.size() < 8) return false;
  for (int i = 0; i < 8; ++i) {
    if (static_cast<unsigned char>(bytes[i]) != kPngSignature[i]) return false;
  }
  return true;
}

core::Result<RasterImage> decodePng(std::string_view bytes, std::int64_t max_pixels) {
  if (!looksLikePng(bytes)) return core::invalidArgument("not a PNG file (bad signature)");
  // Signature (8), IHDR length (4), "IHDR" (4), width (4), height (4), bit depth, colour type.
  if (bytes.size() < 33 || bytes.substr(12, 4) != "IHDR") {
    return core::dataLoss("PNG is truncated or lacks its IHDR chunk");
  }
  const std::uint32_t width = bigEndian32(bytes, 16);
  const std::uint32_t height = bigEndian32(bytes, 20);
  const int bit_depth = static_cast<unsigned char>(bytes[24]);
  if (width == 0 || height == 0 || width > 0x7fffffffu || height > 0x7fffffffu) {
    return core::invalidArgument("PNG size " + std::to_string(width) + "x" +
                                 std::to_string(height) + " is invalid");
  }
  const std::int64_t n = static_cast<std::int64_t>(width) * static_cast<std::int64_t>(height);
  if (n > max_pixels) {
    return core::outOfRange("PNG of " + std::to_string(width) + "x" + std::to_string(height) +
                            " pixels exceeds the limit of " + std::to_string(max_pixels) +
                            " cells");
  }
  if (bit_depth > 8) {
    return core::invalidArgument("PNG bit depth " + std::to_string(bit_depth) +
                                 " is not supported (8-bit only)");
  }
  cv::Mat decoded;
  try {
    const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8UC1,
                         const_cast<char*>(bytes.data()));
    decoded = cv::imdecode(buffer, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    return core::dataLoss("PNG could not be decoded: " + e.msg);
  }
  if (decoded.empty()) return core::dataLoss("PNG could not be decoded (corrupt data)");
  if (decoded.depth() != CV_8U || decoded.cols != static_cast<int>(width) ||
      decoded.rows != static_cast<int>(height)) {
    return core::dataLoss("PNG decoded to an unexpected format");
  }
  cv::Mat ordered;
  switch (decoded.channels()) {
    case 1:
      ordered = decoded;
      break;
    case 3:
      cv::cvtColor(decoded, ordered, cv::COLOR_BGR2RGB);
      break;
    case 4:
      cv::cvtColor(decoded, ordered, cv::COLOR_BGRA2RGBA);
      break;
    default:
      return core::dataLoss("PNG decoded to " + std::to_string(decoded.channels()) + " channels");
  }
  RasterImage image;
  image.width = ordered.cols;
  image.height = ordered.rows;
  image.channels = ordered.channels();
  const std::size_t row_bytes = static_cast<std::size_t>(image.width) * image.channels;
  image.pixels.resize(row_bytes * static_cast<std::size_t>(image.height));
  for (int r = 0; r < image.height; ++r) {
    const std::uint8_t* src = ordered.ptr<std::uint8_t>(r);
    std::copy(src, src + row_bytes, image.pixels.data() + row_bytes * r);
  }
  return image;
}

core::Result<std::string> encodePng(const RasterImage& image) {
  const std::int64_t n = static_cast<std::int64_t>(image.width) * image.height;
  if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4 ||
      static_cast<std::int64_t>(image.pixels.size()) != n * image.channels) {
    return core::invalidArgument("PNG needs an image of 1..4 channels with width*height pixels");
  }
  const cv::Mat view(image.height, image.width, CV_8UC(image.channels),
                     const_cast<std::uint8_t*>(image.pixels.data()));
  cv::Mat bgr;
  switch (image.channels) {
    case 1:
      bgr = view;
      break;
    case 2:
      bgr.create(image.height, image.width, CV_8UC4);
      for (int r = 0; r < image.height; ++r) {
        const std::uint8_t* src = view.ptr<std::uint8_t>(r);
        std::uint8_t* dst = bgr.ptr<std::uint8_t>(r);
        for (int c = 0; c < image.width; ++c) {
          dst[4 * c] = dst[4 * c + 1] = dst[4 * c + 2] = src[2 * c];
          dst[4 * c + 3] = src[2 * c + 1];
        }
      }
      break;
    case 3:
      cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
      break;
    default:
      cv::cvtColor(view, bgr, cv::COLOR_RGBA2BGRA);
      break;
  }
  std::vector<unsigned char> out;
  try {
    if (!cv::imencode(".png", bgr, out))
      return core::Status(core::StatusCode::kInternal, "PNG encoder failed");
  } catch (const cv::Exception& e) {
    return core::Status(core::StatusCode::kInternal, "PNG encoder failed: " + e.msg);
  }
  return std::string(out.begin(), out.end());
}

}  // namespace deltamap::hal
