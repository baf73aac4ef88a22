#include "hal/files/ros_map.h"

#include <yaml-cpp/yaml.h>

#include <array>
#include <charconv>
#include <cmath>
#include <sstream>
#include <vector>

#include "hal/files/file_io.h"
#include "hal/files/pgm_codec.h"
#include "hal/files/png_codec.h"

namespace deltamap::hal {
namespace {

constexpr std::int64_t kMaxYamlBytes = 1 << 20;
constexpr std::int64_t kImageHeaderBytes = 1 << 16;

// Thresholds written with saved maps. Trinary: map_saver's; scale: chosen so grey 255 - v
// loads back as v for every v in 0..100 with a margin of a quarter step either side.
constexpr double kTrinaryOccupiedThresh = 0.65;
constexpr double kTrinaryFreeThresh = 0.196;
constexpr double kScaleOccupiedThresh = 99.25 / 255.0;
constexpr double kScaleFreeThresh = 0.25 / 255.0;
constexpr int kSaverOccupiedPercent = 65;  // map_saver: value >= this is written black
constexpr int kSaverFreePercent = 25;      // map_saver: 0 <= value <= this is written white

core::Status withPrefix(const core::Status& status, const std::string& prefix) {
  return core::Status(status.code(), prefix + ": " + status.message());
}

// Makes a user-supplied string safe to quote in a one-line message.
std::string oneLine(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (out.size() >= 80) {
      out += "...";
      break;
    }
    out += (static_cast<unsigned char>(c) < 0x20) ? ' ' : c;
  }
  return out;
}

std::string formatDouble(double v) {
  std::array<char, 64> buffer;
  const auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), v);
  return std::string(buffer.data(), result.ptr);
}

// Reads a required key of the top-level mapping as a scalar node.
core::Result<YAML::Node> requiredScalar(const YAML::Node& doc, const char* key,
                                        const std::string& yaml_path) {
  const YAML::Node node = doc[key];
  if (!node.IsDefined() || node.IsNull()) {
    return core::invalidArgument(yaml_path + ": missing key '" + key + "'");
  }
  if (!node.IsScalar()) {
    return core::invalidArgument(yaml_path + ": key '" + key + "' must be a single value");
  }
  return node;
}

core::Result<double> scalarAsDouble(const YAML::Node& node, const std::string& what,
                                    const std::string& yaml_path) {
  double v = 0.0;
  try {
    v = node.as<double>();
  } catch (const YAML::Exception&) {
    return core::invalidArgument(yaml_path + ": " + what + " is not a number: '" +
                                 oneLine(node.Scalar()) + "'");
  }
  if (!std::isfinite(v)) {
    return core::invalidArgument(yaml_path + ": " + what + " is not finite: '" +
                                 oneLine(node.Scalar()) + "'");
  }
  return v;
}

core::Result<double> requiredDouble(const YAML::Node& doc, const char* key,
                                    const std::string& yaml_path) {
  core::Result<YAML::Node> node = requiredScalar(doc, key, yaml_path);
  if (!node) return node.status();
  return scalarAsDouble(*node, std::string("'") + key + "'", yaml_path);
}

core::Result<RosMapMetadata> parseDocument(const YAML::Node& doc, const std::string& yaml_path) {
  if (!doc.IsMap()) {
    return core::invalidArgument(yaml_path + ": not a YAML mapping of map_server keys");
  }
  RosMapMetadata meta;

  core::Result<YAML::Node> image = requiredScalar(doc, "image", yaml_path);
  if (!image) return image.status();
  const std::string image_name = image->Scalar();
  if (image_name.empty()) return core::invalidArgument(yaml_path + ": key 'image' is empty");
  if (image_name[0] == '/') {
    meta.image = image_name;
  } else {
    const std::string folder = parentFolder(yaml_path);
    meta.image = folder == "." ? image_name : folder + "/" + image_name;
  }

  core::Result<double> resolution = requiredDouble(doc, "resolution", yaml_path);
  if (!resolution) return resolution.status();
  if (*resolution <= 0.0) {
    return core::invalidArgument(yaml_path + ": 'resolution' must be positive, got " +
                                 formatDouble(*resolution));
  }
  meta.resolution = *resolution;

  const YAML::Node origin = doc["origin"];
  if (!origin.IsDefined() || origin.IsNull()) {
    return core::invalidArgument(yaml_path + ": missing key 'origin'");
  }
  if (!origin.IsSequence() || origin.size() != 3) {
    return core::invalidArgument(yaml_path + ": 'origin' must be a list [x, y, yaw]");
  }
  double xyt[3];
  for (std::size_t i = 0; i < 3; ++i) {
    if (!origin[i].IsScalar()) {
      return core::invalidArgument(yaml_path + ": 'origin' must be a list of 3 numbers");
    }
    core::Result<double> v =
        scalarAsDouble(origin[i], "'origin' element " + std::to_string(i), yaml_path);
    if (!v) return v.status();
    xyt[i] = *v;
  }
  meta.origin = core::Pose2{xyt[0], xyt[1], xyt[2]};

  core::Result<YAML::Node> negate = requiredScalar(doc, "negate", yaml_path);
  if (!negate) return negate.status();
  try {
    meta.negate = negate->as<int>() != 0;
  } catch (const YAML::Exception&) {
    try {
      meta.negate = negate->as<bool>();
    } catch (const YAML::Exception&) {
      return core::invalidArgument(yaml_path + ": 'negate' must be 0, 1, true or false, got '" +
                                   oneLine(negate->Scalar()) + "'");
    }
  }

  core::Result<double> occupied = requiredDouble(doc, "occupied_thresh", yaml_path);
  if (!occupied) return occupied.status();
  core::Result<double> free = requiredDouble(doc, "free_thresh", yaml_path);
  if (!free) return free.status();
  if (!(*free >= 0.0 && *free < *occupied && *occupied <= 1.0)) {
    return core::invalidArgument(yaml_path + ": thresholds out of order: need 0 <= free_thresh (" +
                                 formatDouble(*free) + ") < occupied_thresh (" +
                                 formatDouble(*occupied) + ") <= 1");
  }
  meta.occupied_thresh = *occupied;
  meta.free_thresh = *free;

  const YAML::Node mode = doc["mode"];
  if (mode.IsDefined() && !mode.IsNull()) {
    if (!mode.IsScalar()) {
      return core::invalidArgument(yaml_path + ": 'mode' must be trinary, scale or raw");
    }
    core::Result<RosMapMode> m = parseRosMapMode(mode.Scalar());
    if (!m) return withPrefix(m.status(), yaml_path);
    meta.mode = *m;
  }
  return meta;
}

// Occupancy value of one pixel, from the mean of its colour channels (0..255) and whether it
// is fully transparent; see rosMapFromImage.
std::int8_t cellValue(double color_mean, bool transparent, const RosMapMetadata& meta) {
  if (meta.negate) color_mean = 255.0 - color_mean;
  if (meta.mode == RosMapMode::kRaw) {
    const long v = std::lround(color_mean);
    return (v >= 0 && v <= 100) ? static_cast<std::int8_t>(v) : std::int8_t{-1};
  }
  const double p = (255.0 - color_mean) / 255.0;
  if (p > meta.occupied_thresh) return 100;
  if (p < meta.free_thresh) return 0;
  if (meta.mode == RosMapMode::kTrinary || transparent) return -1;
  const double ratio = (p - meta.free_thresh) / (meta.occupied_thresh - meta.free_thresh);
  return static_cast<std::int8_t>(std::lround(99.0 * ratio));
}

// Stem of the YAML file name: "maps/a.yaml" → "a".
std::string yamlStem(const std::string& yaml_path) {
  std::string name = baseName(yaml_path);
  for (const char* ext : {".yaml", ".yml"}) {
    const std::string e(ext);
    if (name.size() > e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0) {
      return name.substr(0, name.size() - e.size());
    }
  }
  return name;
}

std::string yamlString(const std::string& s) {
  bool plain = !s.empty();
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) plain = false;
  }
  if (plain) return s;
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out + "\"";
}

}  // namespace

const char* rosMapModeName(RosMapMode mode) {
  switch (mode) {
    case RosMapMode::kTrinary:
      return "trinary";
    case RosMapMode::kScale:
      return "scale";
    case RosMapMode::kRaw:
      return "raw";
  }
  return "trinary";
}

core::Result<RosMapMode> parseRosMapMode(const std::string& name) {
  if (name == "trinary") return RosMapMode::kTrinary;
  if (name == "scale") return RosMapMode::kScale;
  if (name == "raw") return RosMapMode::kRaw;
  return core::invalidArgument("unknown map mode '" + oneLine(name) +
                               "' (expected trinary, scale or raw)");
}

core::Result<RosMapMetadata> parseRosMapMetadata(const std::string& yaml_text,
                                                 const std::string& yaml_path) {
  try {
    const YAML::Node doc = YAML::Load(yaml_text);
    return parseDocument(doc, yaml_path);
  } catch (const YAML::ParserException& e) {
    return core::invalidArgument(yaml_path + ": YAML syntax error at line " +
                                 std::to_string(e.mark.line + 1) + ", column " +
                                 std::to_string(e.mark.column + 1) + ": " + oneLine(e.msg));
  } catch (const YAML::Exception& e) {
    return core::invalidArgument(yaml_path + ": bad YAML: " + oneLine(e.msg));
  }
}

core::Result<RosMapMetadata> loadRosMapMetadata(const std::string& yaml_path) {
  core::Result<std::string> text = readFile(yaml_path, kMaxYamlBytes);
  if (!text) return text.status();
  return parseRosMapMetadata(*text, yaml_path);
}

core::Result<core::ProbabilityGrid> rosMapFromImage(const RasterImage& image,
                                                    const RosMapMetadata& metadata,
                                                    std::int64_t max_cells) {
  if (image.width <= 0 || image.height <= 0 || image.channels < 1 || image.channels > 4 ||
      static_cast<std::int64_t>(image.pixels.size()) !=
          static_cast<std::int64_t>(image.width) * image.height * image.channels) {
    return core::invalidArgument("image is malformed (size or channel count)");
  }
  core::Result<core::GridGeometry> geometry = core::GridGeometry::create(
      metadata.origin, metadata.resolution, image.width, image.height, max_cells);
  if (!geometry) return geometry.status();
  core::ProbabilityGrid grid;
  grid.geometry = *geometry;
  grid.cells.resize(static_cast<std::size_t>(geometry->cellCount()));
  const int w = image.width, h = image.height, ch = image.channels;
  if (ch == 1) {
    std::array<std::int8_t, 256> lut;
    for (int v = 0; v < 256; ++v) lut[v] = cellValue(v, false, metadata);
    for (int row = 0; row < h; ++row) {
      const std::uint8_t* src = image.pixels.data() + static_cast<std::size_t>(row) * w;
      std::int8_t* dst = grid.cells.data() + static_cast<std::size_t>(h - 1 - row) * w;
      for (int col = 0; col < w; ++col) dst[col] = lut[src[col]];
    }
    return grid;
  }
  const bool has_alpha = ch == 2 || ch == 4;
  const int colour_channels = has_alpha ? ch - 1 : ch;
  // map_server averages alpha in with the colours in trinary mode.
  const int averaged = metadata.mode == RosMapMode::kTrinary ? ch : colour_channels;
  for (int row = 0; row < h; ++row) {
    const std::uint8_t* src = image.pixels.data() + static_cast<std::size_t>(row) * w * ch;
    std::int8_t* dst = grid.cells.data() + static_cast<std::size_t>(h - 1 - row) * w;
    for (int col = 0; col < w; ++col) {
      const std::uint8_t* p = src + static_cast<std::size_t>(col) * ch;
      int sum = 0;
      for (int k = 0; k < averaged; ++k) sum += p[k];
      const bool transparent = has_alpha && p[ch - 1] == 0;
      dst[col] = cellValue(static_cast<double>(sum) / averaged, transparent, metadata);
    }
  }
  return grid;
}

core::Result<core::ProbabilityGrid> loadRosMap(const std::string& yaml_path,
                                               std::int64_t max_cells) {
  core::Result<RosMapMetadata> meta = loadRosMapMetadata(yaml_path);
  if (!meta) return meta.status();
  const std::string& image_path = meta->image;
  const std::string image_prefix = yaml_path + ": image";

  core::Result<std::int64_t> size = fileSize(image_path);
  if (!size) return withPrefix(size.status(), image_prefix);
  core::Result<std::string> head = readFilePrefix(image_path, kImageHeaderBytes);
  if (!head) return withPrefix(head.status(), image_prefix);

  core::Result<RasterImage> image = core::Status();
  if (looksLikePng(*head)) {
    const std::int64_t cap = (1 << 20) + 5 * max_cells;
    core::Result<std::string> bytes = readFile(image_path, cap);
    if (!bytes) return withPrefix(bytes.status(), image_prefix);
    image = decodePng(*bytes, max_cells);
  } else {
    core::Result<PgmHeader> header = parsePgmHeader(*head);
    if (!header) {
      if (header.status().code() == core::StatusCode::kDataLoss &&
          static_cast<std::int64_t>(head->size()) == kImageHeaderBytes) {
        return core::invalidArgument(image_path + ": PGM header is longer than " +
                                     std::to_string(kImageHeaderBytes) + " bytes");
      }
      return withPrefix(header.status(), image_path);
    }
    const std::int64_t pixels = static_cast<std::int64_t>(header->width) * header->height;
    if (pixels > max_cells) {
      return core::outOfRange(image_path + ": image of " + std::to_string(header->width) + "x" +
                              std::to_string(header->height) + " pixels exceeds the limit of " +
                              std::to_string(max_cells) + " cells");
    }
    const std::int64_t data_bytes = *size - static_cast<std::int64_t>(header->data_offset);
    if (header->format == PgmFormat::kBinary && data_bytes != pixels) {
      std::ostringstream s;
      s << image_path << ": PGM header says " << header->width << "x" << header->height << " ("
        << pixels << " pixel bytes) but " << data_bytes << " bytes follow the header";
      return core::dataLoss(s.str());
    }
    const std::int64_t cap =
        static_cast<std::int64_t>(header->data_offset) +
        (header->format == PgmFormat::kBinary ? pixels : (1 << 20) + 32 * pixels);
    core::Result<std::string> bytes = readFile(image_path, cap);
    if (!bytes) return withPrefix(bytes.status(), image_prefix);
    image = decodePgm(*bytes, max_cells);
  }
  if (!image) return withPrefix(image.status(), image_path);
  core::Result<core::ProbabilityGrid> grid = rosMapFromImage(*image, *meta, max_cells);
  if (!grid) return withPrefix(grid.status(), yaml_path);
  return grid;
}

core::Status validateProbabilityGrid(const core::ProbabilityGrid& map) {
  const core::GridGeometry& g = map.geometry;
  core::Result<core::GridGeometry> checked = core::GridGeometry::create(
      g.origin(), g.resolution(), g.width(), g.height(), g.cellCount() > 0 ? g.cellCount() : 1);
  if (!checked) return checked.status();
  if (static_cast<std::int64_t>(map.cells.size()) != g.cellCount()) {
    return core::invalidArgument("map has " + std::to_string(map.cells.size()) +
                                 " cells but its geometry has " + std::to_string(g.cellCount()));
  }
  for (std::size_t i = 0; i < map.cells.size(); ++i) {
    const int v = map.cells[i];
    if (v < -1 || v > 100) {
      return core::invalidArgument("map cell " + std::to_string(i) + " has value " +
                                   std::to_string(v) + " (expected -1 or 0..100)");
    }
  }
  return core::Status::ok();
}

core::Status saveRosMap(const std::string& yaml_path, const core::ProbabilityGrid& map,
                        RosMapMode mode) {
  core::Status valid = validateProbabilityGrid(map);
  if (!valid) return withPrefix(valid, yaml_path);
  const std::string stem = yamlStem(yaml_path);
  if (stem.empty() || stem == "." || stem == "..") {
    return core::invalidArgument(yaml_path + ": not a file name");
  }

  bool has_unknown = false;
  for (std::int8_t v : map.cells) has_unknown = has_unknown || v < 0;
  const bool use_png = mode == RosMapMode::kScale && has_unknown;

  const int w = map.geometry.width(), h = map.geometry.height();
  RasterImage image;
  image.width = w;
  image.height = h;
  image.channels = use_png ? 2 : 1;
  image.pixels.resize(static_cast<std::size_t>(w) * h * image.channels);
  for (int row = 0; row < h; ++row) {
    const std::int8_t* src = map.cells.data() + static_cast<std::size_t>(h - 1 - row) * w;
    std::uint8_t* dst = image.pixels.data() + static_cast<std::size_t>(row) * w * image.channels;
    for (int col = 0; col < w; ++col) {
      const int v = src[col];
      switch (mode) {
        case RosMapMode::kTrinary:
          dst[col] = v < 0                        ? 205
                     : v >= kSaverOccupiedPercent ? 0
                     : v <= kSaverFreePercent     ? 254
                                                  : 205;
          break;
        case RosMapMode::kScale:
          if (use_png) {
            dst[2 * col] = v < 0 ? 205 : static_cast<std::uint8_t>(255 - v);
            dst[2 * col + 1] = v < 0 ? 0 : 255;
          } else {
            dst[col] = static_cast<std::uint8_t>(255 - v);
          }
          break;
        case RosMapMode::kRaw:
          dst[col] = v < 0 ? 255 : static_cast<std::uint8_t>(v);
          break;
      }
    }
  }
  core::Result<std::string> encoded = use_png ? encodePng(image) : encodePgm(image);
  if (!encoded) return withPrefix(encoded.status(), yaml_path);

  const std::string image_name = stem + (use_png ? ".png" : ".pgm");
  const std::string folder = parentFolder(yaml_path);
  const std::string image_path = folder == "." && yaml_path.find('/') == std::string::npos
                                     ? image_name
                                     : folder + "/" + image_name;
  const double occupied =
      mode == RosMapMode::kScale ? kScaleOccupiedThresh : kTrinaryOccupiedThresh;
  const double free = mode == RosMapMode::kScale ? kScaleFreeThresh : kTrinaryFreeThresh;
  const core::Pose2& o = map.geometry.origin();
  std::ostringstream yaml;
  yaml << "image: " << yamlString(image_name) << "\n"
       << "mode: " << rosMapModeName(mode) << "\n"
       << "resolution: " << formatDouble(map.geometry.resolution()) << "\n"
       << "origin: [" << formatDouble(o.x_m) << ", " << formatDouble(o.y_m) << ", "
       << formatDouble(o.theta_rad) << "]\n"
       << "negate: 0\n"
       << "occupied_thresh: " << formatDouble(occupied) << "\n"
       << "free_thresh: " << formatDouble(free) << "\n";

  core::Status s = writeFileAtomic(image_path, *encoded);
  if (!s) return s;
  return writeFileAtomic(yaml_path, yaml.str());
}

}  // namespace deltamap::hal
