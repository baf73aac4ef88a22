#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::core {

// Parameters of MapAligner (Carpin 2008 Hough-spectrum merging + Birk & Carpin 2006 gate).
struct MapAlignerOptions {
  double angle_resolution_deg = 1.0;  // Hough spectrum bin width over [0°, 180°)
  int max_rotation_hypotheses = 4;    // spectrum-correlation maxima kept (each tried at ψ, ψ+π)
  int translation_peaks = 3;          // correlation peaks kept per rotation
  double field_sigma_cells = 1.0;     // width of the occupied-cell likelihood field (cells)
  int refine_iterations = 60;         // bound on hill-climbing moves per candidate
  double refine_rotation_step_deg = 0.25;      // first rotation step of the refinement
  double refine_translation_step_cells = 0.5;  // first translation step of the refinement
  // Ranking score = (agree − weight · disagree) · max(0, occupied agreement).
  double disagreement_weight = 4.0;
  double min_acceptance = 0.95;          // gate: acceptance index of the overlap
  std::int64_t min_overlap_cells = 200;  // gate: cells known in both maps
  // Gate: wall agreement above chance, (p1 − p0) / (1 − p0), with p1 the fraction of the
  // second map's structure cells (occupied with an occupied 8-neighbour; isolated cells are
  // speckle) within 1 cell of an occupied cell of the first map and p0 that fraction for any
  // known cell of the overlap. Free space agrees between any two warehouses, so the
  // acceptance index alone accepts unrelated maps; walls do not.
  double min_occupied_agreement = 0.5;
  // Gate: structure cells of the second map that land within 1 cell of a wall of the first.
  // Free space alone cannot fix a pose; a Δ-map without walls is refused.
  std::int64_t min_wall_cells = 40;
  // Gate: refuse when a distinct candidate (≥ 2° or ≥ 3 cells away) scores at least this
  // fraction of the best one (a repetitive scene gives no unique answer). > 1 disables.
  double max_ambiguity_ratio = 0.97;
  // Bound on the FFT correlation image (cells, padded region + rotated second map); larger
  // global alignments are refused (kOutOfRange) rather than allocating gigabytes.
  std::int64_t max_correlation_cells = 32LL * 1024 * 1024;
  Status validate() const;
};

// One ranked candidate transform of the second map's frame in the first map's frame.
struct Hypothesis {
  double x_m = 0.0, y_m = 0.0, theta_rad = 0.0;  // T_first_second (world frames)
  double spectrum_correlation = 0.0;  // normalised Hough-spectrum correlation of its rotation
  double acceptance = 0.0;            // agree / (agree + disagree) over the overlap
  std::int64_t overlap_cells = 0;     // agree + disagree
  double score = 0.0;                 // (agree − weight · disagree) · occupied agreement
  double occupied_agreement = 0.0;    // see MapAlignerOptions::min_occupied_agreement
  std::int64_t wall_cells = 0;        // see MapAlignerOptions::min_wall_cells
};

// The aligner's explicit answer: accepted or refused, and why.
struct AlignmentResult {
  bool accepted = false;
  double x_m = 0.0, y_m = 0.0, theta_rad = 0.0;  // best T_first_second (world frames)
  double acceptance = 0.0;
  std::int64_t overlap_cells = 0;
  double occupied_agreement = 0.0;
  std::vector<Hypothesis> hypotheses;  // best first
  std::string reason;                  // one line: why accepted or refused
  Pose2 transform() const { return {x_m, y_m, theta_rad}; }
};

// Prior for a local alignment: the Δ-map comes with the robot's pose estimate, so its frame
// is known up to a bounded error.
struct AlignmentPrior {
  Pose2 T_first_second;           // prior transform of the second map's world frame
  double search_radius_m = 1.0;   // translation of the second map's centre searched within this
  double search_angle_rad = 0.1;  // rotation searched within ± this
  // The prior is itself a candidate; a distinct candidate (≥ 0.5° or ≥ 1 cell away) replaces
  // it only when its score exceeds the prior's by this fraction. A well-localised robot's
  // Δ-map is already in place, and a corridor or a changed area scores shifted overlays
  // almost as well: without a preference the search snaps by a few cells. 0: no preference.
  // When the prior is kept the ambiguity gate does not apply (the prior disambiguates).
  double prior_margin = 0.0;
};

// Finds the rigid transform that overlays a second grid (a Δ-map or another robot's map) on a
// map: Hough-spectrum correlation gives rotation hypotheses (θ and θ+π), a 2-D FFT correlation
// of the rotated occupied cells against a likelihood field of the map gives translations, a
// hill-climbing refinement on the field polishes them; candidates are ranked by agreement and
// the best is gated by the acceptance index, the wall agreement and an ambiguity check.
class MapAligner {
 public:
  explicit MapAligner(const MapAlignerOptions& options);

  const MapAlignerOptions& options() const { return options_; }

  // Global alignment: no prior on the relative pose. Errors (Status): resolution mismatch,
  // malformed grids, a grid without occupied cells, invalid options.
  Result<AlignmentResult> align(const TriStateGrid& map, const TriStateGrid& second) const;
  // Local alignment around a prior: only rotations within ±search_angle and translations of
  // the second grid's centre within search_radius of the prior are considered.
  Result<AlignmentResult> alignLocal(const TriStateGrid& map, const TriStateGrid& second,
                                     const AlignmentPrior& prior) const;

 private:
  Result<AlignmentResult> run(const TriStateGrid& map, const TriStateGrid& second,
                              const AlignmentPrior* prior) const;

  MapAlignerOptions options_;
};

// Acceptance counts of `second` transformed by T_first_second (world frames) against `map`,
// nearest neighbour, over the known cells of second that land in map; unknown counts neither.
struct TransformedAgreement {
  std::int64_t agree = 0;
  std::int64_t disagree = 0;
  double index() const {
    const std::int64_t n = agree + disagree;
    return n == 0 ? 0.0 : static_cast<double>(agree) / static_cast<double>(n);
  }
};
Result<TransformedAgreement> transformedAgreement(const TriStateGrid& map,
                                                  const TriStateGrid& second,
                                                  const Pose2& T_first_second);

}  // namespace deltamap::core
