#include "hal/files/pgm_codec.h"

#include <sstream>

namespace deltamap::hal {
namespace {

bool isSpace(char c) {
  return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}
bool isDigit(char c) { return c >= '0' && c <= '9'; }

// Skips whitespace and '#' comments (to end of line) starting at *pos.
void skipSpaceAndComments(std::string_view bytes, std::size_t* pos) {
  while (*pos < bytes.size()) {
    const char c = bytes[*pos];
    if (isSpace(c)) {
      ++*pos;
    } else if (c == '#') {
      while (*pos < bytes.size() && bytes[*pos] != '\n' && bytes[*pos] != '\r') ++*pos;
    } else {
      return;
    }
  }
}

// Reads an unsigned decimal of at most 9 digits at *pos; false if there is none.
bool readNumber(std::string_view bytes, std::size_t* pos, std::int64_t* value, bool* too_long) {
  *too_long = false;
  std::int64_t v = 0;
  int digits = 0;
  while (*pos < bytes.size() && isDigit(bytes[*pos])) {
    if (digits == 9) {
      *too_long = true;
      return false;
    }
    v = v * 10 + (bytes[*pos] - '0');
    ++digits;
    ++*pos;
  }
  *value = v;
  return digits > 0;
}

core::Status headerFieldError(std::string_view bytes, std::size_t pos, const char* field,
                              bool too_long) {
  if (too_long) return core::invalidArgument(std::string("PGM ") + field + " has too many digits");
  if (pos >= bytes.size()) {
    return core::dataLoss(std::string("PGM header is truncated before the ") + field);
  }
  std::ostringstream s;
  s << "PGM header: expected the " << field << " at byte " << pos << ", found ";
  const unsigned char c = static_cast<unsigned char>(bytes[pos]);
  if (c >= 0x20 && c < 0x7f) {
    s << "'" << static_cast<char>(c) << "'";
  } else {
    s << "byte 0x" << std::hex << static_cast<int>(c);
  }
  return core::invalidArgument(s.str());
}

std::string describeMagic(std::string_view bytes, std::size_t n) {
  std::string m;
  for (std::size_t i = 0; i < n && i < bytes.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(bytes[i]);
    if (c >= 0x20 && c < 0x7f) {
      m += static_cast<char>(c);
    } else {
      static const char* kHex = "0123456789abcdef";
      m += "\\x";
      m += kHex[c >> 4];
      m += kHex[c & 15];
    }
  }
  return m;
}

std::uint8_t rescale(std::int64_t v, int max_value) {
  if (max_value == 255) return static_cast<std::uint8_t>(v);
  return static_cast<std::uint8_t>((v * 255 + max_value / 2) / max_value);
}

}  // namespace

core::Result<PgmHeader> parsePgmHeader(std::string_view bytes) {
  if (bytes.size() < 2) return core::dataLoss("file too short for a PGM header");
  PgmHeader h;
  if (bytes[0] == 'P' && bytes[1] == '5') {
    h.format = PgmFormat::kBinary;
  } else if (bytes[0] == 'P' && bytes[1] == '2') {
    h.format = PgmFormat::kAscii;
  } else {
    return core::invalidArgument("not a PGM file: magic '" + describeMagic(bytes, 2) +
                                 "', expected 'P5' (binary) or 'P2' (ASCII)");
  }
  std::size_t pos = 2;
  if (pos < bytes.size() && !isSpace(bytes[pos]) && bytes[pos] != '#') {
    return core::invalidArgument("not a PGM file: magic '" + describeMagic(bytes, 3) +
                                 "' is not 'P5' or 'P2' followed by whitespace");
  }
  const char* fields[3] = {"width", "height", "maxval"};
  std::int64_t values[3] = {0, 0, 0};
  for (int i = 0; i < 3; ++i) {
    skipSpaceAndComments(bytes, &pos);
    bool too_long = false;
    if (!readNumber(bytes, &pos, &values[i], &too_long)) {
      return headerFieldError(bytes, pos, fields[i], too_long);
    }
  }
  if (values[0] <= 0 || values[1] <= 0) {
    return core::invalidArgument("PGM size must be positive, header says " +
                                 std::to_string(values[0]) + "x" + std::to_string(values[1]));
  }
  if (values[2] <= 0 || values[2] > 255) {
    return core::invalidArgument("PGM maxval " + std::to_string(values[2]) +
                                 " is not supported (must be 1..255, 8-bit)");
  }
  // Exactly one whitespace character separates maxval from the data.
  if (pos >= bytes.size()) {
    if (h.format == PgmFormat::kBinary) {
      return core::dataLoss("PGM header is truncated after the maxval");
    }
  } else if (!isSpace(bytes[pos])) {
    return headerFieldError(bytes, pos, "whitespace after maxval", false);
  } else {
    ++pos;
  }
  h.width = static_cast<int>(values[0]);
  h.height = static_cast<int>(values[1]);
  h.max_value = static_cast<int>(values[2]);
  h.data_offset = pos;
  return h;
}

core::Result<RasterImage> decodePgm(std::string_view bytes, std::int64_t max_pixels) {
  core::Result<PgmHeader> header = parsePgmHeader(bytes);
  if (!header) return header.status();
  const PgmHeader& h = *header;
  const std::int64_t n = static_cast<std::int64_t>(h.width) * h.height;
  if (n > max_pixels) {
    return core::outOfRange("PGM of " + std::to_string(h.width) + "x" + std::to_string(h.height) +
                            " pixels exceeds the limit of " + std::to_string(max_pixels) +
                            " cells");
  }
  const std::string_view data = bytes.substr(h.data_offset);
  RasterImage image;
  image.width = h.width;
  image.height = h.height;
  image.channels = 1;
  if (h.format == PgmFormat::kBinary) {
    if (static_cast<std::int64_t>(data.size()) != n) {
      std::ostringstream s;
      s << "PGM header says " << h.width << "x" << h.height << " (" << n << " pixel bytes) but "
        << data.size() << " bytes follow the header";
      return core::dataLoss(s.str());
    }
    image.pixels.resize(static_cast<std::size_t>(n));
    for (std::int64_t i = 0; i < n; ++i) {
      const std::uint8_t v = static_cast<std::uint8_t>(data[static_cast<std::size_t>(i)]);
      if (v > h.max_value) {
        std::ostringstream s;
        s << "PGM pixel value " << static_cast<int>(v) << " at row " << i / h.width << ", column "
          << i % h.width << " exceeds maxval " << h.max_value;
        return core::invalidArgument(s.str());
      }
      image.pixels[static_cast<std::size_t>(i)] = rescale(v, h.max_value);
    }
    return image;
  }
  // ASCII: whitespace-separated decimals; '#' comments are tolerated between values.
  // Every value takes at least two bytes (digit + separator), which bounds n before allocating.
  if (n > static_cast<std::int64_t>(data.size() / 2 + 1)) {
    std::ostringstream s;
    s << "PGM header says " << h.width << "x" << h.height << " (" << n << " values) but only "
      << data.size() << " bytes follow the header";
    return core::dataLoss(s.str());
  }
  image.pixels.resize(static_cast<std::size_t>(n));
  std::size_t pos = 0;
  std::int64_t count = 0;
  while (true) {
    skipSpaceAndComments(data, &pos);
    if (pos >= data.size()) break;
    std::int64_t v = 0;
    bool too_long = false;
    const std::size_t start = pos;
    if (!readNumber(data, &pos, &v, &too_long) ||
        (pos < data.size() && !isSpace(data[pos]) && data[pos] != '#')) {
      std::ostringstream s;
      s << "PGM (ASCII) value " << count << " at byte " << h.data_offset + start
        << " is not a decimal number";
      return core::invalidArgument(s.str());
    }
    if (count >= n) {
      std::ostringstream s;
      s << "PGM header says " << h.width << "x" << h.height << " (" << n
        << " values) but the file holds more";
      return core::dataLoss(s.str());
    }
    if (v > h.max_value) {
      std::ostringstream s;
      s << "PGM pixel value " << v << " at row " << count / h.width << ", column "
        << count % h.width << " exceeds maxval " << h.max_value;
      return core::invalidArgument(s.str());
    }
    image.pixels[static_cast<std::size_t>(count)] = rescale(v, h.max_value);
    ++count;
  }
  if (count != n) {
    std::ostringstream s;
    s << "PGM header says " << h.width << "x" << h.height << " (" << n
      << " values) but the file holds only " << count;
    return core::dataLoss(s.str());
  }
  return image;
}

core::Result<std::string> encodePgm(const RasterImage& image) {
  const std::int64_t n = static_cast<std::int64_t>(image.width) * image.height;
  if (image.channels != 1 || image.width <= 0 || image.height <= 0 ||
      static_cast<std::int64_t>(image.pixels.size()) != n) {
    return core::invalidArgument("PGM needs a one-channel image with width*height pixels");
  }
  std::string out = "P5\n# CREATOR: deltamap\n" + std::to_string(image.width) + " " +
                    std::to_string(image.height) + "\n255\n";
  out.append(reinterpret_cast<const char*>(image.pixels.data()), image.pixels.size());
  return out;
}

}  // namespace deltamap::hal
