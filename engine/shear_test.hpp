// The shear-cell protocol of a powder shear tester (Jenike, Schulze ring shear, ASTM D6773) in
// the Lees-Edwards periodic cell: preshear at the normal stress sigma_p to steady flow, then,
// at each lower normal stress sigma_S, stop the shear, let the cell settle at the new load and
// shear to failure; the peak shear stress is the point (sigma_S, tau_y) of the yield locus.
// The cell has no walls and no shear zone: it shears homogeneously and fails everywhere at
// once, not in a localised band (docs/CALIBRATION.md, "Shear-tester yield loci").
#pragma once
#include <string>
#include <vector>

#include "engine/params.hpp"
#include "engine/run.hpp"

namespace regimemap::engine {

struct ShearTestParams {
  // Stage 1, fully resolved and dimensionless: stress mode, tstar = t*_p, k* and the contact
  // model; its stopping rules (target_se, target_se_nu, block_strain, min_blocks, max_strain)
  // decide steady flow as in any controlled-stress run.
  RunParams preshear;
  std::vector<double> load_ratios;  // sigma_S / sigma_p, each in (0, 1)
  // Stage 2: its shear rate relative to stage 1's (the inertial number scales with it at the
  // same load), the pause before it (strain units of stage 1's rate: time x gamma_p), its
  // strain limit and block length (its own steady window, from which the new steady tau).
  double failure_rate = 1.0;
  double pause_strain = 1.0;
  double failure_strain = 2.0;
  double failure_block_strain = 0.2;
  int failure_min_blocks = 4;
  // The stress control's response in stage 2, in binary collision times: the fast end of the
  // engine's range, so the cell dilates with the sample at the peak and sigma_yy stays near
  // sigma_S (at the engine's 50 T_bc it overshot by 65% at the peak: 0.16 strain to respond)
  double stress_relax_collisions = 10;
  // The peak rule: tau_xy and sigma_yy smoothed by a centred moving average over
  // smoothing_strain; the peak is sought in the first peak_search_strain of the stage, where a
  // preconsolidated sample fails (0.03 to 0.1 of strain in these cells), not in the steady
  // flow's fluctuations later on.
  double smoothing_strain = 0.05;
  double peak_search_strain = 0.3;
};

// One point of shear to failure (simulation units: stresses in rho d^2 gamma_p^2).
struct FailurePoint {
  double load_ratio = 0;
  double sigma_s = 0;  // applied normal stress
  // at the pause's end, before shearing: the stage's load reached (tau_yy), the shear stress
  // the unloaded packing still holds, its solid fraction
  double paused_sigma = 0, paused_tau = 0, paused_nu = 0;
  // The yield point, between the plateau and the peak. M, the maximum of the smoothed tau_xy
  // in the first peak_search_strain, stands z = (M - tau_steady) / peak_threshold bars above
  // the plateau, the bar being what the noise of the smoothed trace reaches by chance in that
  // window (family-wise 0.1%, at least 2 s.e. of the mean). tau_y = tau_steady + w (M -
  // tau_steady), with the peak's weight w = 0 up to z = 0.75 (noise: the plateau), 1 from z =
  // 1.25 (a peak: its maximum), smooth between, and 0 when M lies at the window's end (the
  // curve still rising: no peak). A yes/no rule made tau_y jump by the peak's height between nearly
  // equal parameters (a chi2 of 22 against 426 at mu 0.429 and 0.412); the weight makes it
  // continuous. The "at peak" values are weighted alike; peak says w >= 1/2 (counted, reported)
  double tau_y = 0, strain_at_peak = 0, sigma_at_peak = 0, nu_at_peak = 0;
  double peak_weight = 0;
  bool peak = false;
  double tau_peak_search_max = 0, peak_threshold = 0;  // the window's maximum, the bar it met
  // the stage's own steady state at sigma_S (its MSER-cut window), where it falls to
  double tau_steady = 0, tau_steady_se = 0, sigma_steady = 0, nu_steady = 0;
  double steady_start_strain = 0, smoothed_sd = 0;
  std::string status, reason;  // stage 2's run
  // the stage's mean sigma_yy within max(5%, 3 s.e.) of sigma_S (the engine's test of a
  // controlled-stress run); a point that missed it still stands, marked (a sample still
  // dilating towards its steady state at sigma_S at the stage's end misses it)
  bool load_held = true;
  // the stress-strain trace of stage 2, one row per sample (0.01 strain of its own rate)
  std::vector<double> strain, tau, sigma, nu, tau_smoothed;
};

struct ShearTestResult {
  RunSummary preshear;  // stage 1: tau_p = stress.xy, nu, their s.e.
  double sigma_p = 0;   // applied normal stress of stage 1 (simulation units)
  std::vector<FailurePoint> points;
  bool ok = false;  // stage 1 reached steady flow (converged) and every point ran
  std::string reason;
};

// Validates (ParamError naming the field), runs stage 1 and then stage 2 from stage 1's end
// state once per load ratio (each point a branch of the same preshear, as a tester preshears
// anew before each point). hooks go to every stage's run.
ShearTestResult run_shear_test(const ShearTestParams& params, const RunHooks& hooks = {});

// The weight of a peak that stands z bars above the plateau: 0 to z = 0.75, 1 from z = 1.25,
// a smoothstep (continuous in value and slope) between.
double peak_weight_of(double z);

// The peak rule on one stage's trace (exposed for tests): fills tau_smoothed, tau_y,
// strain_at_peak, sigma_at_peak (smoothed), nu_at_peak, peak_weight, peak, tau_peak_search_max,
// peak_threshold and smoothed_sd (the smoothed trace's robust scatter in the steady window) of
// pt from its trace, steady_start_strain, tau_steady, tau_steady_se, sigma_steady, nu_steady.
void find_peak(FailurePoint& pt, double smoothing_strain, double peak_search_strain);

// The peak's weight is one decision per preshear level, taken at its lowest sigma_S (the most
// overconsolidated point, the largest peak): a material whose most overconsolidated sample
// shows no peak has none at the higher loads either, and one that peaks there is read at every
// load as a tester reads it, at the maximum of the search window (a locus of peaks at low and
// plateaus at high loads would take a false cohesion). With several replicas (independent
// packings) of that point the weight is taken on their mean trace, whose noise is 1/sqrt(K)
// of one packing's. Each point then gets its own tau_y from its own peak and plateau, with the
// level's weight.
// points: every point of one level, of all replicas, each through find_peak; those without a
// trace are left as they are. run_shear_test applies it to its own points.
void find_peaks_of_level(const std::vector<FailurePoint*>& points, double smoothing_strain,
                         double peak_search_strain);

}  // namespace regimemap::engine
