#include "tools/deltamap_map/map_commands.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>
#include <string>

#include "core/grid/acceptance_index.h"
#include "core/grid/occupancy_grid.h"
#include "hal/files/map_png.h"
#include "hal/files/png_codec.h"
#include "hal/files/ros_map.h"

namespace deltamap::tools {
namespace {

[[noreturn]] void fail(const std::string& message) {
  std::cerr << "deltamap-map: " << message << "\n";
  throw CLI::RuntimeError(1);
}

void failIf(const core::Status& status) {
  if (!status.isOk()) fail(status.message());
}

std::string num(double v) {
  std::array<char, 64> buffer;
  const auto r = std::to_chars(buffer.data(), buffer.data() + buffer.size(), v);
  return std::string(buffer.data(), r.ptr);
}

// Derived quantities (products of file values) printed without float noise.
std::string approx(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof(buffer), "%.10g", v);
  return buffer;
}

std::string percent(std::int64_t part, std::int64_t whole) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.2f%%", whole > 0 ? 100.0 * part / whole : 0.0);
  return buffer;
}

std::string jsonString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (u < 0x20) {
      char buffer[8];
      std::snprintf(buffer, sizeof(buffer), "\\u%04x", u);
      out += buffer;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

std::string geometryText(const core::GridGeometry& g) {
  return std::to_string(g.width()) + "x" + std::to_string(g.height()) + " cells at " +
         num(g.resolution()) + " m, origin (" + num(g.origin().x_m) + ", " + num(g.origin().y_m) +
         ", " + num(g.origin().theta_rad) + ")";
}

core::ProbabilityGrid loadOrFail(const std::string& path) {
  core::Result<core::ProbabilityGrid> map = hal::loadRosMap(path);
  failIf(map.status());
  return std::move(map).value();
}

// The tri-state view of a loaded map, through the same log-odds thresholds the mapper uses.
core::TriStateGrid triState(const core::ProbabilityGrid& map, core::OccupancyGrid* grid) {
  failIf(grid->fromProbability(map));
  core::TriStateGrid tri;
  grid->toTriState(&tri);
  return tri;
}

struct Counts {
  std::int64_t free = 0, occupied = 0, unknown = 0, intermediate = 0;
  bool any_known = false;
  core::CellWindow known_box;  // cells whose value is not -1
};

Counts countCells(const core::ProbabilityGrid& map, const core::TriStateGrid& tri) {
  Counts c;
  const int w = map.geometry.width(), h = map.geometry.height();
  c.known_box = {w, h, 0, 0};
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::int64_t i = static_cast<std::int64_t>(y) * w + x;
      switch (static_cast<core::CellState>(tri.cells[i])) {
        case core::CellState::kFree:
          ++c.free;
          break;
        case core::CellState::kOccupied:
          ++c.occupied;
          break;
        default:
          ++c.unknown;
          break;
      }
      const int v = map.cells[i];
      if (v > 0 && v < 100) ++c.intermediate;
      if (v >= 0) {
        c.any_known = true;
        c.known_box.x0 = std::min(c.known_box.x0, x);
        c.known_box.y0 = std::min(c.known_box.y0, y);
        c.known_box.x1 = std::max(c.known_box.x1, x + 1);
        c.known_box.y1 = std::max(c.known_box.y1, y + 1);
      }
    }
  }
  if (!c.any_known) c.known_box = {0, 0, 0, 0};
  return c;
}

// World-frame axis-aligned bounds of a cell window: min x, min y, max x, max y.
std::array<double, 4> worldBounds(const core::GridGeometry& g, const core::CellWindow& w) {
  std::array<double, 4> b = {1e300, 1e300, -1e300, -1e300};
  for (int corner = 0; corner < 4; ++corner) {
    double x = 0.0, y = 0.0;
    g.gridToWorld(corner & 1 ? w.x1 : w.x0, corner & 2 ? w.y1 : w.y0, &x, &y);
    b[0] = std::min(b[0], x);
    b[1] = std::min(b[1], y);
    b[2] = std::max(b[2], x);
    b[3] = std::max(b[3], y);
  }
  return b;
}

void runInfo(const std::string& path, bool json) {
  core::Result<hal::RosMapMetadata> meta = hal::loadRosMapMetadata(path);
  failIf(meta.status());
  const core::ProbabilityGrid map = loadOrFail(path);
  const core::GridGeometry& g = map.geometry;
  core::OccupancyGrid grid(g, core::OccupancyGridOptions{});
  const core::TriStateGrid tri = triState(map, &grid);
  const Counts c = countCells(map, tri);
  const std::int64_t total = g.cellCount();
  const std::array<double, 4> box = worldBounds(g, c.known_box);
  std::ostringstream out;
  if (json) {
    out << "{\"map\": " << jsonString(path) << ", \"image\": " << jsonString(meta->image)
        << ", \"mode\": \"" << hal::rosMapModeName(meta->mode)
        << "\", \"negate\": " << (meta->negate ? "true" : "false")
        << ", \"occupied_thresh\": " << num(meta->occupied_thresh)
        << ", \"free_thresh\": " << num(meta->free_thresh) << ", \"width\": " << g.width()
        << ", \"height\": " << g.height() << ", \"resolution\": " << num(g.resolution())
        << ", \"origin\": [" << num(g.origin().x_m) << ", " << num(g.origin().y_m) << ", "
        << num(g.origin().theta_rad) << "], \"cells\": " << total << ", \"free\": " << c.free
        << ", \"occupied\": " << c.occupied << ", \"unknown\": " << c.unknown
        << ", \"intermediate\": " << c.intermediate << ", \"known_box\": ";
    if (c.any_known) {
      out << "{\"x0\": " << c.known_box.x0 << ", \"y0\": " << c.known_box.y0
          << ", \"x1\": " << c.known_box.x1 << ", \"y1\": " << c.known_box.y1 << ", \"world\": ["
          << approx(box[0]) << ", " << approx(box[1]) << ", " << approx(box[2]) << ", "
          << approx(box[3]) << "]}";
    } else {
      out << "null";
    }
    out << "}\n";
  } else {
    out << "map:        " << path << "\n"
        << "image:      " << meta->image << " (mode " << hal::rosMapModeName(meta->mode)
        << ", negate " << (meta->negate ? 1 : 0) << ", occupied_thresh "
        << num(meta->occupied_thresh) << ", free_thresh " << num(meta->free_thresh) << ")\n"
        << "size:       " << g.width() << " x " << g.height()
        << " cells = " << approx(g.widthMeters()) << " x " << approx(g.heightMeters()) << " m\n"
        << "resolution: " << num(g.resolution()) << " m/cell\n"
        << "origin:     x " << num(g.origin().x_m) << " m, y " << num(g.origin().y_m) << " m, yaw "
        << num(g.origin().theta_rad) << " rad\n"
        << "cells:      " << total << " = free " << c.free << " (" << percent(c.free, total)
        << "), occupied " << c.occupied << " (" << percent(c.occupied, total) << "), unknown "
        << c.unknown << " (" << percent(c.unknown, total) << ")\n";
    if (c.intermediate > 0) {
      out << "            " << c.intermediate << " cells hold values between 1 and 99\n";
    }
    if (c.any_known) {
      out << "known box:  cells x [" << c.known_box.x0 << ", " << c.known_box.x1 << "), y ["
          << c.known_box.y0 << ", " << c.known_box.y1 << ") = " << c.known_box.width() << " x "
          << c.known_box.height() << " cells; world x [" << approx(box[0]) << ", " << approx(box[2])
          << "] m, y [" << approx(box[1]) << ", " << approx(box[3]) << "] m\n";
    } else {
      out << "known box:  none (every cell is unknown)\n";
    }
  }
  std::cout << out.str();
}

void runConvert(const std::string& in, const std::string& out, const std::string& mode_name) {
  core::Result<hal::RosMapMetadata> meta = hal::loadRosMapMetadata(in);
  failIf(meta.status());
  hal::RosMapMode mode = meta->mode;
  if (!mode_name.empty()) {
    core::Result<hal::RosMapMode> m = hal::parseRosMapMode(mode_name);
    failIf(m.status());
    mode = *m;
  }
  const core::ProbabilityGrid map = loadOrFail(in);
  failIf(hal::saveRosMap(out, map, mode));
  core::Result<hal::RosMapMetadata> written = hal::loadRosMapMetadata(out);
  failIf(written.status());
  std::cout << "wrote " << out << " and " << written->image << " (" << map.geometry.width() << " x "
            << map.geometry.height() << ", mode " << hal::rosMapModeName(mode) << ")\n";
}

// Difference picture (row 0 = max y): cells on which both maps agree in grey levels (free
// white, occupied black, unknown grey); occupied only in a: red; occupied only in b: blue; free
// in one and unknown in the other: light yellow.
void writeDiffPng(const core::TriStateGrid& a, const core::TriStateGrid& b,
                  const std::string& out) {
  hal::RasterImage img;
  img.width = a.geometry.width();
  img.height = a.geometry.height();
  img.channels = 3;
  img.pixels.resize(static_cast<std::size_t>(img.width) * img.height * 3);
  const auto kOcc = static_cast<std::uint8_t>(core::CellState::kOccupied);
  const auto kFree = static_cast<std::uint8_t>(core::CellState::kFree);
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * img.width + x;
      const std::uint8_t va = a.cells[i], vb = b.cells[i];
      std::array<std::uint8_t, 3> c{205, 205, 205};
      if (va == vb) {
        if (va == kOcc) c = {0, 0, 0};
        if (va == kFree) c = {254, 254, 254};
      } else if (va == kOcc) {
        c = {230, 0, 0};
      } else if (vb == kOcc) {
        c = {0, 60, 255};
      } else if (va == kFree || vb == kFree) {
        c = {250, 240, 170};
      }
      std::uint8_t* p =
          &img.pixels[(static_cast<std::size_t>(img.height - 1 - y) * img.width + x) * 3];
      p[0] = c[0];
      p[1] = c[1];
      p[2] = c[2];
    }
  }
  core::Result<std::string> png = hal::encodePng(img);
  failIf(png.status());
  std::FILE* f = std::fopen(out.c_str(), "wb");
  if (f == nullptr) fail("cannot write " + out);
  const bool ok = std::fwrite(png->data(), 1, png->size(), f) == png->size();
  if (std::fclose(f) != 0 || !ok) fail("cannot write " + out);
}

void runDiff(const std::string& path_a, const std::string& path_b, bool json,
             const std::string& png_out) {
  const core::ProbabilityGrid a = loadOrFail(path_a);
  const core::ProbabilityGrid b = loadOrFail(path_b);
  if (!a.geometry.sameAs(b.geometry)) {
    fail("cannot compare maps of different geometry: " + path_a + " is " +
         geometryText(a.geometry) + "; " + path_b + " is " + geometryText(b.geometry));
  }
  core::OccupancyGrid grid_a(a.geometry, core::OccupancyGridOptions{});
  core::OccupancyGrid grid_b(b.geometry, core::OccupancyGridOptions{});
  const core::TriStateGrid tri_a = triState(a, &grid_a);
  const core::TriStateGrid tri_b = triState(b, &grid_b);
  core::Result<core::AcceptanceResult> acceptance = core::acceptanceIndex(grid_a, grid_b);
  failIf(acceptance.status());
  std::int64_t only_a = 0, only_b = 0, neither = 0;
  const auto unknown = static_cast<std::uint8_t>(core::CellState::kUnknown);
  for (std::size_t i = 0; i < tri_a.cells.size(); ++i) {
    const bool ka = tri_a.cells[i] != unknown, kb = tri_b.cells[i] != unknown;
    only_a += ka && !kb;
    only_b += kb && !ka;
    neither += !ka && !kb;
  }
  char index[32];
  std::snprintf(index, sizeof(index), "%.6f", acceptance->index());
  std::ostringstream out;
  if (json) {
    out << "{\"a\": " << jsonString(path_a) << ", \"b\": " << jsonString(path_b)
        << ", \"width\": " << a.geometry.width() << ", \"height\": " << a.geometry.height()
        << ", \"agree\": " << acceptance->agree << ", \"disagree\": " << acceptance->disagree
        << ", \"acceptance_index\": " << index << ", \"known_only_in_a\": " << only_a
        << ", \"known_only_in_b\": " << only_b << ", \"unknown_in_both\": " << neither << "}\n";
  } else {
    out << "a:                " << path_a << "\n"
        << "b:                " << path_b << "\n"
        << "cells:            " << a.geometry.cellCount() << " (" << a.geometry.width() << " x "
        << a.geometry.height() << ")\n"
        << "agree:            " << acceptance->agree << "\n"
        << "disagree:         " << acceptance->disagree << "\n"
        << "acceptance index: " << index << "\n"
        << "known only in a:  " << only_a << "\n"
        << "known only in b:  " << only_b << "\n"
        << "unknown in both:  " << neither << "\n";
  }
  std::cout << out.str();
  if (!png_out.empty()) writeDiffPng(tri_a, tri_b, png_out);
}

void runPng(const std::string& in, const std::string& out) {
  const core::ProbabilityGrid map = loadOrFail(in);
  failIf(hal::saveMapPng(out, map));
  std::cout << "wrote " << out << " (" << map.geometry.width() << " x " << map.geometry.height()
            << ")\n";
}

}  // namespace

void addMapCommands(CLI::App& app) {
  struct Args {
    std::string map, other, out, mode;
    bool json = false;
  };
  auto args = std::make_shared<Args>();

  CLI::App* info = app.add_subcommand("info",
                                      "Print size, resolution, origin, cell counts and "
                                      "the bounding box of known cells of a map");
  info->add_option("map", args->map, "map YAML file")->required();
  info->add_flag("--json", args->json, "print one JSON object");
  info->callback([args] { runInfo(args->map, args->json); });

  CLI::App* convert =
      app.add_subcommand("convert", "Load a map and save it again (YAML + image) in a given mode");
  convert->add_option("in", args->map, "input map YAML file")->required();
  convert->add_option("out", args->out, "output map YAML file (image written next to it)")
      ->required();
  convert->add_option("--mode", args->mode, "trinary, scale or raw (default: the input's mode)")
      ->check(CLI::IsMember({"trinary", "scale", "raw"}));
  convert->callback([args] { runConvert(args->map, args->out, args->mode); });

  CLI::App* diff = app.add_subcommand(
      "diff", "Compare two maps of the same geometry: acceptance index, agree/disagree counts");
  diff->add_option("a", args->map, "first map YAML file")->required();
  diff->add_option("b", args->other, "second map YAML file")->required();
  diff->add_flag("--json", args->json, "print one JSON object");
  diff->add_option("--png", args->out,
                   "also write a difference picture: occupied only in a red, only in b blue");
  diff->callback([args] { runDiff(args->map, args->other, args->json, args->out); });

  CLI::App* png = app.add_subcommand("png", "Render a map as a PNG picture (row 0 = max y)");
  png->add_option("map", args->map, "map YAML file")->required();
  png->add_option("out", args->out, "output PNG file")->required();
  png->callback([args] { runPng(args->map, args->out); });
}

}  // namespace deltamap::tools
