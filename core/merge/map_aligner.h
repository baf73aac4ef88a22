#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/grid/occupancy_grid.h"
#include "core/types/grid_geometry.h"
#include "core/types/pose2.h"
#include "core/types/status.h"

namespace deltamap::core {

// Parameters of MapAligner (Carpin 2008 Hough-spectrum merging, coarse-to-fine, with a
// calibrated acceptance decision; see MapAligner).
struct MapAlignerOptions {
  double angle_resolution_deg = 1.0;  // Hough spectrum bin width over [0°, 180°)
  int max_rotation_hypotheses = 8;    // spectrum-correlation maxima kept (each tried at ψ, ψ+π)
  int translation_peaks = 8;          // coarse-correlation maxima kept per rotation
  int verified_candidates = 24;       // best coarse candidates refined and scored
  // Cells of the map per cell of the coarse correlation (a pyramid level): the global search
  // correlates at this factor; a local search picks the smallest factor that keeps its
  // window about ±5 coarse cells. 1: no pyramid.
  int coarse_factor = 4;
  double field_sigma_cells = 1.0;          // width of the occupied-cell likelihood field (cells)
  int refine_iterations = 60;              // bound on hill-climbing moves per candidate and level
  double refine_rotation_step_deg = 0.25;  // first rotation step of the refinement
  double refine_translation_step_cells = 0.5;  // first translation step of the fine level

  // The calibrated decision. Evidence: each wall-like cell of the second map (occupied with
  // two occupied neighbours) that lands within 1 cell of a wall of the first counts as a hit,
  // each free cell of the second map that lands on an occupied cell of the first as a
  // conflict; the second map is cut into blocks of evidence_block_cells² cells. The best
  // hypothesis is accepted only when all these tests pass at level false_accept_probability:
  //  - against chance: per block, hits and conflicts taken against what the overlap's own
  //    content gives a random placement (the fraction of the overlap near walls, the fraction
  //    occupied); the blocks' excesses e give z = Σe / √Σe² ≥ Φ̄⁻¹(α);
  //  - against every distinct rival (the other candidates of the search, and the best moved
  //    by distinct_cells in 8 directions and turned both ways by as much): a Wilcoxon
  //    signed-rank test over the blocks where the two explain a different number of cells
  //    (hits minus conflicts), z ≥ Φ̄⁻¹(α / 2) (the best was selected, so the test is
  //    two-sided). The runner-up is the rival that comes closest;
  //  - handedness (global search only): the second map is also tried mirrored; mirrored
  //    candidates are never answers, and the best rigid one is refused when the best mirrored
  //    one explains more by Φ̄⁻¹(α / 2) (difference of the two block sums over their spread):
  //    a map with flipped axes, or a mirrored building, fits a rigid overlay only in parts;
  //  - consistency: regions of 5 × 5 blocks whose own z is below −2 contradict the overlay; a
  //    right one has such a region with probability below Φ(−2), so more of them than a
  //    binomial bound at level α allows means part of the second map does not fit (a
  //    mirrored or partly matching map).
  double false_accept_probability = 1e-3;
  int evidence_block_cells = 8;
  // Two hypotheses are distinct when some known cell of the second map lands this many cells
  // apart under them (the suite counts ≤ 2 cells as right).
  double distinct_cells = 3.0;

  // Floors, whatever the evidence: a merge must agree with most of its overlap, rest on some
  // walls and overlap enough.
  double min_acceptance = 0.6;           // acceptance index of the overlap
  std::int64_t min_overlap_cells = 200;  // cells known in both maps
  // Wall agreement above chance, (p1 − p0) / (1 − p0), with p1 the fraction of the second
  // map's wall-like cells (landing on known first-map cells) within 1 cell of an occupied cell
  // of the first map and p0 that fraction for any known cell of the overlap.
  double min_occupied_agreement = 0.3;
  // Wall-like cells of the second map that land within 1 cell of a wall of the first.
  std::int64_t min_wall_cells = 40;
  // Bound on the FFT correlation image (coarse cells, padded region + rotated second map);
  // larger global alignments are refused (kOutOfRange) rather than allocating gigabytes.
  std::int64_t max_correlation_cells = 32LL * 1024 * 1024;
  Status validate() const;
};

// One ranked candidate transform of the second map's frame in the first map's frame.
struct Hypothesis {
  double x_m = 0.0, y_m = 0.0, theta_rad = 0.0;  // T_first_second (world frames)
  double spectrum_correlation = 0.0;  // normalised Hough-spectrum correlation of its rotation
  double acceptance = 0.0;            // agree / (agree + disagree) over the overlap
  std::int64_t overlap_cells = 0;     // agree + disagree
  double score = 0.0;                 // evidence: hits minus conflicts above chance (cells)
  double significance = 0.0;          // z of the score against chance (over blocks)
  double occupied_agreement = 0.0;    // see MapAlignerOptions::min_occupied_agreement
  std::int64_t wall_cells = 0;        // see MapAlignerOptions::min_wall_cells
  // A global search also tries the second map mirrored (x flipped about the centre line of its
  // known cells); the transform then applies to the mirrored map. Never accepted.
  bool mirrored = false;
  Pose2 transform() const { return {x_m, y_m, theta_rad}; }
};

// The aligner's explicit answer: accepted or refused, why, and the evidence behind it.
struct AlignmentResult {
  bool accepted = false;
  double x_m = 0.0, y_m = 0.0, theta_rad = 0.0;  // best T_first_second (world frames)
  double acceptance = 0.0;
  std::int64_t overlap_cells = 0;
  double occupied_agreement = 0.0;
  // The best hypothesis against chance: its z and the z needed.
  double significance = 0.0;
  double required_significance = 0.0;
  // Consistency: regions of the second map holding evidence, those contradicting the best
  // hypothesis, and how many a right one may have.
  int regions = 0;
  int contradicted_regions = 0;
  double allowed_contradictions = 0.0;
  // The best against its most competitive distinct rival: the signed-rank z over blocks,
  // the z needed, how many rivals were tested. separation_tested is false
  // when the prior was kept (it disambiguates) or the decision stopped earlier.
  bool separation_tested = false;
  double separation = 0.0;
  double required_separation = 0.0;
  int rivals_tested = 0;
  bool has_runner_up = false;
  Hypothesis runner_up;
  std::vector<Hypothesis> hypotheses;  // distinct candidates of the search, best first
  std::string reason;                  // one line: why accepted or refused
  Pose2 transform() const { return {x_m, y_m, theta_rad}; }
};

// Prior for a local alignment: the Δ-map comes with the robot's pose estimate, so its frame
// is known up to a bounded error.
struct AlignmentPrior {
  Pose2 T_first_second;           // prior transform of the second map's world frame
  double search_radius_m = 1.0;   // translation of the second map's centre searched within this
  double search_angle_rad = 0.1;  // rotation searched within ± this
  // The prior is itself a candidate; a distinct candidate replaces it only when its score
  // exceeds the prior's by this fraction and it explains more blocks than the prior by the
  // separation test (signed-rank test at MapAlignerOptions::false_accept_probability). A
  // well-localised robot's Δ-map is already in place, and a corridor or a changed area scores
  // shifted overlays almost as well: without a preference the search snaps by a few cells. 0: no
  // preference. When the prior is kept the separation test does not apply (the prior
  // disambiguates); the significance test does.
  double prior_margin = 0.0;
};

// Finds the rigid transform that overlays a second grid (a Δ-map or another robot's map) on a
// map, coarse to fine: Hough-spectrum correlation gives rotation hypotheses (θ and θ+π; a local
// search sweeps its angle window instead), an FFT correlation of the rotated wall-like cells
// against a likelihood field of the map at a coarse pyramid level gives the top translations
// of each rotation (a direct correlation over a small local window), and hill climbing on the
// fields polishes the best candidates. Candidates are ranked by their evidence; the best is
// accepted by the calibrated decision of MapAlignerOptions. Not for the real-time loop (it
// allocates).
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

// Φ̄⁻¹(p): the z whose upper standard-normal tail is p (p in (0, 0.5]; clamped outside).
double normalUpperQuantile(double p);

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
