#pragma once

// The real-map alignment suite's seeded generator (issue #13): buildings from real maps, and
// from them whole-map pairs, Δ-map-sized patches (with and without a pose prior) and negatives,
// made the way a robot team makes them.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/merge/map_aligner.h"
#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::tools::align_suite {

// Cell size of every suite map: the robots' map resolution.
constexpr double kSuiteResolutionM = 0.05;

// One real building at kSuiteResolutionM, cropped to the known cells plus a margin.
struct Building {
  std::string name;
  core::TriStateGrid map;
  // Free cells 0.3 m clear of every occupied cell: where a robot can stand.
  std::vector<core::CellIndex> robot_places;
};

// Where the suite's buildings come from. Empty paths are skipped.
struct BuildingSources {
  std::string willow_yaml;  // ROS map_server maps
  std::string warehouse_yaml;
  std::string intel_log;  // CARMEN logs, mapped by the project's builder (carmen_map.h)
  std::string aces_log;
  // Built CARMEN maps are saved here (<name>/map.yaml, as deltamap-replay --build-map writes
  // them) and loaded back; a later run finds them and does not build them again. Required when
  // a CARMEN building is named.
  std::string cache_dir;
  // The default sources: the real maps and logs of the shared data folder `shared_dir`.
  static BuildingSources fromSharedDir(const std::string& shared_dir);
};

// A map at another resolution resampled to `resolution_m`: a target cell is occupied when any
// source cell centred inside it is occupied, free when free source cells outnumber unknown ones,
// unknown otherwise (what a mapper at the coarser resolution would have recorded).
core::TriStateGrid resampleToResolution(const core::TriStateGrid& grid, double resolution_m);

// The tri-state view of a probability grid through the mapper's thresholds, resampled to
// kSuiteResolutionM and cropped to its known cells plus 1 m.
core::Result<Building> makeBuilding(const std::string& name, const core::ProbabilityGrid& grid);

// A ROS map_server map for the suite: its own thresholds, except that every cell darker than
// the free threshold by more than 5 % of the grey range is a wall. Maps with three grey levels
// (map_saver's) load unchanged; willow-full-0.05 draws its walls in anti-aliased greys of which
// the YAML's 0.65 keeps only scattered dark cores (13 459 cells, 1.2 %), so its walls would be
// mostly unknown.
core::Result<core::ProbabilityGrid> loadSuiteRosMap(const std::string& yaml_path);

// Loads (or builds) the named buildings ("willow", "warehouse", "intel", "aces"). progress gets
// one line per building (may be empty).
core::Result<std::vector<Building>> loadBuildings(
    const BuildingSources& sources, const std::vector<std::string>& names,
    const std::function<void(const std::string&)>& progress);

// The four cases of the table (patches are squares of the map, as the issue has
// them), and two harder ones beyond it: patches that hold only what a laser sees from 1-3
// poses in the square (a Δ-map in a corridor is then a corridor).
enum class CaseKind {
  kWholeMap = 0,
  kPatchWithPrior = 1,
  kPatchNoPrior = 2,
  kNegative = 3,
  kViewWithPrior = 4,
  kViewNoPrior = 5,
};
constexpr int kCaseKinds = 6;
const char* caseKindName(CaseKind kind);

// Negatives: pairs without a right answer; any acceptance is wrong.
enum class NegativeKind {
  kNoise = 0,               // random walls and speckle, global search
  kOtherBuilding = 1,       // a whole map of another building, global search
  kOtherBuildingPatch = 2,  // a patch of another building, prior at a free place of this one
  kMirrored = 3,            // the building's map mirrored, global search
  kElsewhereGlobal = 4,     // a patch whose place is erased from the map, global search
  kElsewherePrior = 5,      // a patch with a prior at another place of the same building
};
constexpr int kNegativeKinds = 6;
const char* negativeKindName(NegativeKind kind);

// One alignment problem with its answer.
struct Trial {
  int index = 0;
  std::uint64_t seed = 0;
  CaseKind kind = CaseKind::kWholeMap;
  NegativeKind negative = NegativeKind::kNoise;  // kind == kNegative only
  std::string building;                          // the first map's building
  std::string source;         // where the second map comes from (building, "noise")
  core::TriStateGrid map;     // first map (A)
  core::TriStateGrid second;  // second map (B)
  bool has_prior = false;
  core::AlignmentPrior prior;  // T_first_second and search bounds, when has_prior
  bool has_truth = false;      // false for negatives
  core::Pose2 truth;           // T_first_second, when has_truth
  std::string detail;          // generator parameters, one line
};

// Generator parameters (the ranges).
struct GeneratorOptions {
  double max_rotation_deg = 30.0;  // whole maps: rotation within ±
  double max_shift_m = 2.0;        // whole maps: shift within ± per axis
  double min_view_fraction = 0.6;  // whole maps: partial views of this..1 of the known cells
  double min_speckle = 0.01, max_speckle = 0.03;  // fraction of known cells flipped
  // Each map's own clutter (people, chair legs: 1-4 cell blobs) and furniture (0.3-0.6 m boxes),
  // per m² of free space: the first and the second map differ in them. A trial draws a clutter
  // level in [0, 1] and scales these; at 1 (a cluttered office) right alignments of whole maps
  // score acceptance indices of 0.85-0.9, at 0 about 0.97.
  double max_clutter_per_m2 = 1.0;
  double max_furniture_per_m2 = 0.4;
  // Second maps are another mapper's: each wall cell grows into free space with up to this
  // probability and is thinned with half of it.
  double max_wall_noise = 0.3;
  double min_patch_m = 8.0, max_patch_m = 12.0;  // Δ-map patch side
  double prior_error_m = 0.5;                    // prior off by up to ± this per axis...
  double prior_error_deg = 5.0;                  // ...and ± this
  // The search around the prior: its error bounds (±0.5 m per axis is up to 0.71 m) plus a
  // margin.
  double prior_search_radius_m = 0.8;
  double prior_search_angle_deg = 6.0;
  double laser_range_m = 8.0;  // laser-view patches: what a laser sees from 1-3 poses (~8 m)
};

// The trial of `index` in a suite whose first trial has seed `base_seed`: its case, building and
// negative kind cycle with the index so every combination is covered evenly; everything random
// comes from seed base_seed + index. Deterministic.
core::Result<Trial> generateTrial(const std::vector<Building>& buildings, int index,
                                  std::uint64_t base_seed, const GeneratorOptions& options);

// The same with the case chosen by the caller (tests).
core::Result<Trial> generateTrialOfKind(const std::vector<Building>& buildings, int building_index,
                                        CaseKind kind, NegativeKind negative, int index,
                                        std::uint64_t seed, const GeneratorOptions& options);

}  // namespace deltamap::tools::align_suite
