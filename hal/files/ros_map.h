#pragma once

#include <cstdint>
#include <string>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"
#include "core/types/status.h"
#include "hal/files/raster_image.h"

namespace deltamap::hal {

// How map_server turns grey values into occupancy (the YAML "mode" key).
enum class RosMapMode { kTrinary, kScale, kRaw };

// The YAML half of a ROS map_server map.
struct RosMapMetadata {
  std::string image;         // image path, resolved against the YAML file's folder when relative
  double resolution = 0.05;  // metres per cell
  core::Pose2 origin;        // world pose of the lower-left corner of the map [x, y, yaw]
  bool negate = false;       // true: white is occupied, black is free
  double occupied_thresh = 0.65;  // p above this is occupied (100)
  double free_thresh = 0.196;     // p below this is free (0)
  RosMapMode mode = RosMapMode::kTrinary;
};

// "trinary", "scale" or "raw".
const char* rosMapModeName(RosMapMode mode);
// Parses a mode name as the YAML "mode" key spells it; kInvalidArgument otherwise.
core::Result<RosMapMode> parseRosMapMode(const std::string& name);

// Parses the YAML text of a map file (keys image, resolution, origin, negate, occupied_thresh,
// free_thresh required; mode optional, trinary by default). yaml_path only names the file in
// errors and anchors a relative image path. Errors are one line starting with yaml_path.
core::Result<RosMapMetadata> parseRosMapMetadata(const std::string& yaml_text,
                                                 const std::string& yaml_path);

// Reads and parses a map's YAML file (not the image).
core::Result<RosMapMetadata> loadRosMapMetadata(const std::string& yaml_path);

// Converts a decoded image to occupancy values exactly as map_server does: the mean of the
// colour channels (alpha included in trinary mode), inverted when negate is false, gives
// p = (255 - mean) / 255; trinary: p > occupied_thresh → 100, p < free_thresh → 0, else -1;
// scale: the same ends, fully transparent → -1, in between round(99 (p - free) / (occ - free));
// raw: the (negated) grey value itself when 0..100, else -1. Image row 0 (the top) becomes the
// last grid row, since grid row 0 lies at the origin.
core::Result<core::ProbabilityGrid> rosMapFromImage(const RasterImage& image,
                                                    const RosMapMetadata& metadata,
                                                    std::int64_t max_cells);

// Loads a map_server map (YAML + PGM P5/P2, or PNG) into a probability grid. Any problem gives
// a one-line error naming the file; nothing is returned but the error.
core::Result<core::ProbabilityGrid> loadRosMap(
    const std::string& yaml_path, std::int64_t max_cells = core::GridGeometry::kDefaultMaxCells);

// Saves a map as YAML at yaml_path plus an image next to it (same name, .pgm; the YAML refers
// to it by relative path). Trinary: -1 → 205, ≥ 65 → 0, ≤ 25 → 254, else 205 (map_saver's
// rule; thresholds 0.65 / 0.196). Scale: value v → grey 255 - v with thresholds chosen so each
// of 0..100 loads back unchanged; a PGM has no alpha to carry "unknown", so a scale map with
// unknown cells is written as a grey + alpha PNG (.png) instead, unknown transparent, as
// map_server expects. Raw: grey = value, unknown → 255. Both files are written atomically.
core::Status saveRosMap(const std::string& yaml_path, const core::ProbabilityGrid& map,
                        RosMapMode mode = RosMapMode::kTrinary);

// Checks that a probability grid is well formed: valid geometry, cells.size() equal to the
// cell count, every value -1 or 0..100.
core::Status validateProbabilityGrid(const core::ProbabilityGrid& map);

}  // namespace deltamap::hal
