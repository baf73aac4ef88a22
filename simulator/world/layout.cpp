#include "simulator/world/layout.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <filesystem>

#include "simulator/world/layout_generator.h"

namespace deltamap::sim {
namespace {

using core::invalidArgument;
using core::Result;
using core::Status;

// Most container slots all storage blocks together may hold (the paper's world has 400).
constexpr double kMaxBlockSlots = 1000000.0;

bool finitePositive(double v) { return std::isfinite(v) && v > 0.0; }

Status rectStatus(const RectM& r, const std::string& what) {
  if (!std::isfinite(r.x_m) || !std::isfinite(r.y_m) || !finitePositive(r.w_m) ||
      !finitePositive(r.h_m)) {
    return invalidArgument(what + ": rectangle needs finite x, y and positive w, h");
  }
  return Status::ok();
}

// Reads [x, y, w, h].
Result<RectM> readRect(const YAML::Node& n, const std::string& what) {
  if (!n.IsSequence() || n.size() != 4) {
    return invalidArgument(what + ": expected [x, y, w, h]");
  }
  RectM r{n[0].as<double>(), n[1].as<double>(), n[2].as<double>(), n[3].as<double>()};
  Status s = rectStatus(r, what);
  if (!s) return s;
  return r;
}

Result<std::pair<double, double>> readPair(const YAML::Node& n, const std::string& what) {
  if (!n.IsSequence() || n.size() != 2) return invalidArgument(what + ": expected [a, b]");
  return std::make_pair(n[0].as<double>(), n[1].as<double>());
}

// Reads [x_m, y_m, theta_deg].
Result<core::Pose2> readPose(const YAML::Node& n, const std::string& what) {
  if (!n.IsSequence() || n.size() != 3)
    return invalidArgument(what + ": expected [x_m, y_m, theta_deg]");
  const core::Pose2 p{n[0].as<double>(), n[1].as<double>(),
                      core::normalizeAngle(n[2].as<double>() * 3.14159265358979323846 / 180.0)};
  if (!p.isFinite()) return invalidArgument(what + ": must be finite");
  return p;
}

Status checkKeys(const YAML::Node& n, const std::vector<std::string>& allowed,
                 const std::string& what) {
  for (const auto& kv : n) {
    const std::string key = kv.first.as<std::string>();
    bool ok = false;
    for (const auto& a : allowed) ok = ok || a == key;
    if (!ok) return invalidArgument(what + ": unknown key '" + key + "'");
  }
  return Status::ok();
}

Result<Layout> parseLayoutUnchecked(const YAML::Node& node, const std::string& base_dir) {
  if (!node.IsMap()) return invalidArgument("layout: expected a mapping");
  if (const YAML::Node gen = node["generate"]) {
    // A generated member of the layout family: only a name may stand beside it.
    Status k = checkKeys(node, {"generate", "name"}, "layout (with generate)");
    if (!k) return k;
    auto options = parseGeneratorOptions(gen);
    if (!options) return options.status();
    if (node["name"] && options->name.empty()) options->name = node["name"].as<std::string>();
    return generateLayout(*options);
  }
  Status keys = checkKeys(
      node,
      {"name", "width_m", "height_m", "resolution_m", "outer_wall_thickness_m", "initial_fill",
       "walls", "rects", "blocks", "slots", "static_map", "forklift_dock", "starts"},
      "layout");
  if (!keys) return keys;
  Layout layout;
  layout.blocks.clear();
  if (node["name"]) layout.name = node["name"].as<std::string>();
  if (node["width_m"]) layout.width_m = node["width_m"].as<double>();
  if (node["height_m"]) layout.height_m = node["height_m"].as<double>();
  if (node["resolution_m"]) layout.resolution_m = node["resolution_m"].as<double>();
  if (node["outer_wall_thickness_m"]) {
    layout.outer_wall_thickness_m = node["outer_wall_thickness_m"].as<double>();
  }
  if (node["initial_fill"]) layout.initial_fill = node["initial_fill"].as<double>();
  if (node["static_map"]) {
    std::filesystem::path p = node["static_map"].as<std::string>();
    if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
    layout.static_map_yaml = p.string();
  }
  if (const YAML::Node dock = node["forklift_dock"]) {
    auto pose = readPose(dock, "layout.forklift_dock");
    if (!pose) return pose.status();
    layout.has_forklift_dock = true;
    layout.forklift_dock = *pose;
  }
  if (const YAML::Node starts = node["starts"]) {
    if (!starts.IsSequence()) return invalidArgument("layout.starts: expected a list");
    for (std::size_t i = 0; i < starts.size(); ++i) {
      auto pose = readPose(starts[i], "layout.starts[" + std::to_string(i) + "]");
      if (!pose) return pose.status();
      layout.start_poses.push_back(*pose);
    }
  }
  if (const YAML::Node walls = node["walls"]) {
    if (!walls.IsSequence()) return invalidArgument("layout.walls: expected a list");
    for (std::size_t i = 0; i < walls.size(); ++i) {
      const std::string what = "layout.walls[" + std::to_string(i) + "]";
      const YAML::Node w = walls[i];
      if (!w.IsMap()) return invalidArgument(what + ": expected {from, to, thickness_m}");
      Status k = checkKeys(w, {"from", "to", "thickness_m"}, what);
      if (!k) return k;
      if (!w["from"] || !w["to"]) return invalidArgument(what + ": needs 'from' and 'to'");
      auto a = readPair(w["from"], what + ".from");
      if (!a) return a.status();
      auto b = readPair(w["to"], what + ".to");
      if (!b) return b.status();
      WallSegment seg{a->first, a->second, b->first, b->second, 0.2};
      if (w["thickness_m"]) seg.thickness_m = w["thickness_m"].as<double>();
      if (!finitePositive(seg.thickness_m)) {
        return invalidArgument(what + ".thickness_m: must be positive");
      }
      layout.walls.push_back(seg);
    }
  }
  if (const YAML::Node rects = node["rects"]) {
    if (!rects.IsSequence()) return invalidArgument("layout.rects: expected a list");
    for (std::size_t i = 0; i < rects.size(); ++i) {
      auto r = readRect(rects[i], "layout.rects[" + std::to_string(i) + "]");
      if (!r) return r.status();
      layout.solid_rects.push_back(*r);
    }
  }
  if (const YAML::Node blocks = node["blocks"]) {
    if (!blocks.IsSequence()) return invalidArgument("layout.blocks: expected a list");
    for (std::size_t i = 0; i < blocks.size(); ++i) {
      const std::string what = "layout.blocks[" + std::to_string(i) + "]";
      const YAML::Node b = blocks[i];
      if (!b.IsMap()) return invalidArgument(what + ": expected {rect, slot_m, ...}");
      Status k = checkKeys(b, {"rect", "slot_m", "gap_m", "access"}, what);
      if (!k) return k;
      if (!b["rect"]) return invalidArgument(what + ": needs 'rect'");
      StorageBlock block;
      auto r = readRect(b["rect"], what + ".rect");
      if (!r) return r.status();
      block.area = *r;
      if (b["slot_m"]) {
        auto s = readPair(b["slot_m"], what + ".slot_m");
        if (!s) return s.status();
        block.slot_w_m = s->first;
        block.slot_h_m = s->second;
      }
      if (b["gap_m"]) block.gap_m = b["gap_m"].as<double>();
      if (b["access"]) {
        const std::string a = b["access"].as<std::string>();
        if (a == "all") {
          block.access = SlotAccess::kAll;
        } else if (a == "perimeter") {
          block.access = SlotAccess::kPerimeter;
        } else {
          return invalidArgument(what + ".access: expected 'all' or 'perimeter', got '" + a + "'");
        }
      }
      layout.blocks.push_back(block);
    }
  }
  if (const YAML::Node slots = node["slots"]) {
    if (!slots.IsSequence()) return invalidArgument("layout.slots: expected a list");
    for (std::size_t i = 0; i < slots.size(); ++i) {
      auto r = readRect(slots[i], "layout.slots[" + std::to_string(i) + "]");
      if (!r) return r.status();
      layout.extra_slots.push_back({*r, true});
    }
  }
  Status v = layout.validate();
  if (!v) return v;
  return layout;
}

}  // namespace

Status Layout::validate() const {
  if (!finitePositive(resolution_m) || resolution_m > 1.0) {
    return invalidArgument("layout.resolution_m: must be in (0, 1] m");
  }
  if (static_map_yaml.empty()) {
    if (!finitePositive(width_m) || !finitePositive(height_m) || width_m > 2000.0 ||
        height_m > 2000.0) {
      return invalidArgument("layout.width_m/height_m: must be in (0, 2000] m");
    }
  }
  if (!std::isfinite(initial_fill) || initial_fill < 0.0 || initial_fill > 1.0) {
    return invalidArgument("layout.initial_fill: must be in [0, 1]");
  }
  if (!std::isfinite(outer_wall_thickness_m) || outer_wall_thickness_m < 0.0) {
    return invalidArgument("layout.outer_wall_thickness_m: must be >= 0");
  }
  double block_slots = 0.0;
  for (std::size_t i = 0; i < blocks.size(); ++i) {
    const StorageBlock& b = blocks[i];
    const std::string what = "layout.blocks[" + std::to_string(i) + "]";
    Status s = rectStatus(b.area, what + ".rect");
    if (!s) return s;
    if (!finitePositive(b.slot_w_m) || !finitePositive(b.slot_h_m) ||
        b.slot_w_m > b.area.w_m + 1e-9 || b.slot_h_m > b.area.h_m + 1e-9) {
      return invalidArgument(what + ".slot_m: slots must be positive and fit in the block");
    }
    if (!std::isfinite(b.gap_m) || b.gap_m < 0.0) {
      return invalidArgument(what + ".gap_m: must be >= 0");
    }
    // expandSlots' counts, in doubles: bounded before anything is cast to int or allocated.
    const double nx = std::floor((b.area.w_m + b.gap_m + 1e-9) / (b.slot_w_m + b.gap_m));
    const double ny = std::floor((b.area.h_m + b.gap_m + 1e-9) / (b.slot_h_m + b.gap_m));
    block_slots += nx * ny;
    if (!(block_slots <= kMaxBlockSlots)) {
      return invalidArgument(what + ": the blocks hold more than " +
                             std::to_string(static_cast<int>(kMaxBlockSlots)) + " slots");
    }
  }
  for (std::size_t i = 0; i < solid_rects.size(); ++i) {
    Status s = rectStatus(solid_rects[i], "layout.rects[" + std::to_string(i) + "]");
    if (!s) return s;
  }
  for (std::size_t i = 0; i < extra_slots.size(); ++i) {
    Status s = rectStatus(extra_slots[i].area, "layout.slots[" + std::to_string(i) + "]");
    if (!s) return s;
  }
  return Status::ok();
}

std::vector<SlotSpec> Layout::expandSlots() const {
  std::vector<SlotSpec> out;
  for (const StorageBlock& b : blocks) {
    const int nx =
        static_cast<int>(std::floor((b.area.w_m + b.gap_m + 1e-9) / (b.slot_w_m + b.gap_m)));
    const int ny =
        static_cast<int>(std::floor((b.area.h_m + b.gap_m + 1e-9) / (b.slot_h_m + b.gap_m)));
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        SlotSpec s;
        s.area = {b.area.x_m + i * (b.slot_w_m + b.gap_m), b.area.y_m + j * (b.slot_h_m + b.gap_m),
                  b.slot_w_m, b.slot_h_m};
        const bool edge = i == 0 || j == 0 || i == nx - 1 || j == ny - 1;
        s.forklift_access = b.access == SlotAccess::kAll || edge;
        out.push_back(s);
      }
    }
  }
  out.insert(out.end(), extra_slots.begin(), extra_slots.end());
  return out;
}

Layout defaultLayout() {
  Layout layout;
  layout.name = "paper-fig4";
  layout.width_m = 35.0;
  layout.height_m = 35.0;
  layout.resolution_m = 0.05;
  layout.outer_wall_thickness_m = 0.25;
  layout.initial_fill = 1.0;
  for (double bx : {5.0, 20.0}) {
    for (double by : {5.0, 20.0}) {
      StorageBlock b;
      b.area = {bx, by, 10.0, 10.0};
      b.slot_w_m = 1.0;
      b.slot_h_m = 1.0;
      b.access = SlotAccess::kPerimeter;
      layout.blocks.push_back(b);
    }
  }
  return layout;
}

Result<Layout> parseLayout(const YAML::Node& node, const std::string& base_dir) {
  try {
    return parseLayoutUnchecked(node, base_dir);
  } catch (const YAML::Exception& e) {
    return invalidArgument(std::string("layout: ") + e.what());
  }
}

Result<Layout> loadLayoutFile(const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    return core::Status(core::StatusCode::kNotFound, "cannot open layout file " + path);
  } catch (const YAML::Exception& e) {
    return invalidArgument(path + ": " + e.what());
  }
  const std::string base = std::filesystem::path(path).parent_path().string();
  const YAML::Node node = root.IsMap() && root["layout"] ? root["layout"] : root;
  Result<Layout> r = parseLayout(node, base);
  if (!r) return invalidArgument(path + ": " + r.status().message());
  return r;
}

}  // namespace deltamap::sim
