// Classifies one point of a flow map from its own run and its neighbours in k* (DESIGN section
// 4). Pure computation on run summaries: the caller runs (or looks up) the runs.
//
// Controlled volume. The local slope s = d ln tau^_yy / d ln K^, with tau^ = (tau d^(2-n)/k)^(1/n)
// (the summary's stress_elastic_scaled.yy) and K^ = (k*)^(1/n), is 0 in the elastic-quasistatic
// regime, -1/2 in the elastic-inertial one and -1 in the inertial (Bagnold) regime, whatever the
// contact law's exponent n. Each run contributes ln tau^ with s.e. se(tau_yy)/(n tau_yy); the slope
// is the weighted least-squares slope through the three runs (k*/r, k*, k* r), or the two-point
// slope through the centre and the one usable neighbour (map ends, failed neighbours).
// The inertial regime is split by the contact-time ratio t_c/T_bc: binary collisions last one
// T_bc, so t_c/T_bc near 1 is collisional; clearly above it, contacts endure (non-collisional).
//
// Controlled stress (t* fixed, cell height free). Quasistatic flow forgets the shear rate, so the
// solid fraction nu and the stress ratio tau_xy/tau_yy do not change with k* at fixed t*; their
// sensitivities d nu/d ln k* and d(tau_xy/tau_yy)/d ln k* are fitted like the slope above, and
// the flow is quasistatic when both are below their thresholds. A rate-dependent flow is split
// into elastic-inertial and inertial by the same slope as in volume mode, obtained from nu
// measured at neighbouring t* (same k*): along a line of constant nu,
//   s = d ln tau^ / d ln K^ = -(d nu / d ln k*)_t* / (d nu / d ln t*)_k*
// (the exponent n cancels). Without t* neighbours (or when d nu/d ln t* is not resolved) the
// inertial number I = gamma d / sqrt(tau_yy / rho) decides instead, which is weaker evidence.
// Inertial flows are then split by t_c/T_bc as in volume mode.
//
// Replicas. Each k* (and t*) neighbour may be run at R seeds (independent packings). Per level
// the replicas' values are averaged with inverse-variance weights; the slope is the weighted
// least-squares slope through the level means. Its s.e. rests on the larger of two estimates of
// the error scale: the within-run batch-means errors (degrees of freedom from the blocks, by
// Welch-Satterthwaite over the runs) and the scatter between replicas, pooled over the levels as
// a Birge ratio phi = chi2 / (runs - levels), chi2 = sum of (y - level mean)^2 / sigma^2: when
// phi > 1 every sigma is scaled by sqrt(phi) and the slope carries runs - levels degrees of
// freedom. R = 1 is the batch-means s.e. alone. docs/REGIMES.md says why.
//
// Confidence. z = distance of the evidence from the nearest threshold in standard errors;
// confidence = 2 F_t(z; dof) - 1: the probability mass of a Student-t error (dof degrees of
// freedom; the normal when infinite) that lies on the estimate's side of the threshold,
// rescaled from [1/2, 1] to [0, 1] (normal: z = 1: 0.68, z = 2: 0.95, z = 3: 0.997). It is
// reported to 3 significant figures and at most 0.999 (reported_confidence). When
// z < uncertain_se the point is "uncertain" and names the two candidate regimes, the more
// likely first. t_c/T_bc and I carry no s.e. in the summary: their distance from a threshold is
// measured in ln units of a relative band (e.g. 10%), or of the replicas' s.e. of the mean of
// ln x (Student-t, replicas - 1 dof) when that is wider. The confidence of a classification is
// the smallest over the decisions it took. A run that stopped at its strain limit short of its
// s.e. target counts with its s.e. multiplied by Thresholds::strain_limit_se_factor in the error
// of every fit it enters (not in its weights: the fitted value is unchanged), so the same evidence
// from strain-limited runs is less confident than from converged ones. With replicas the larger of
// that and the Birge ratio scales the s.e. (both say the batch-means errors are too small).
#pragma once
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "engine/run.hpp"
#include "regime/regime.hpp"

namespace regimemap::regime {

struct Thresholds {
  // Local slope s of ln tau^_yy against ln K^: quasistatic above the first, inertial below the
  // second, elastic-inertial between. Measured (N = 300, linear, mu = 0.5, eps = 0.7, see
  // docs/REGIMES.md): the quasistatic plateau s = -0.04..+0.02 (nu = 0.62, k* >= 1e4; nu = 0.6,
  // k* >= 1e5); the intermediate scaling of soft dense flows -0.20..-0.24 (nu = 0.6,
  // k* = 1e2..3e3) and -0.32..-0.61 (nu = 0.58); Bagnold -0.98..-1.03 (nu = 0.5, k* >= 1e4).
  // -0.15 (tau^ changes by less than 30% per decade of K^) sits in the gap between the plateau
  // and the intermediate values, 5-10 s.e. of a short run from either; the crossover itself is
  // gradual (nu = 0.6, k* = 1e4: -0.14). -0.75 is the midpoint of -1/2 and -1; the softest
  // inertial flows approach it from below (nu = 0.5: -0.83 at k* = 1e3, -0.70 at 1e2).
  double quasistatic_slope = -0.15;
  double inertial_slope = -0.75;
  // Inertial split: t_c/T_bc above this is non-collisional. Rigid collisional flow measures
  // 1.09-1.25 (nu = 0.5, k* = 1e5..1e6) and the ratio grows smoothly as particles soften and
  // cluster: 1.54 (k* = 1e4), 1.8 (k* <= 1e3), 1.9-2.3 at nu = 0.55, 3-9 in dense flows. 1.5
  // ("contacts half again as long as a binary collision") separates the rigid collisional flows
  // from the clustered ones.
  double collisional_contact_time_ratio = 1.5;
  // Relative width of the t_c/T_bc and I bands (they have no s.e.): |ln(x/threshold)| below
  // ln(1 + band) * uncertain_se is uncertain.
  double relative_band = 0.1;
  // Controlled stress: flat below these sensitivities (per unit ln k*).
  double nu_sensitivity = 0.005;
  double stress_ratio_sensitivity = 0.01;
  // Controlled stress without a resolved t* slope: at t* (tau0 d^(2-n)/k_n) up to this the
  // particles are rigid and every flowing state is inertial (Bagnold scaling; nu and mu depend
  // on I alone). Measured (N = 1000, mu 0.5, eps 0.7, 2 seeds, I = 0.03; examples/rheology/):
  // nu 0.5838 at t* = 1e-4, 0.5842 at 1e-3 (+0.0005, 1 s.e.), 0.5981 at 1e-2 (+0.014); mu
  // 0.382, 0.377, 0.368. A factor 3 below the largest t* seen rigid, because softness matters
  // at smaller t* as I falls (elastic compression ~ t* against dilatancy ~ b I).
  double rigid_tstar = 3e-4;
  // Evidence closer than this many s.e. to a threshold is uncertain.
  double uncertain_se = 1.0;
  // Floor on the relative s.e. of a run's measured value (keeps weights finite).
  double min_relative_se = 0.002;
  // A run that stopped at its strain limit (status "strain_limit") did not reach its s.e.
  // target: its batch-means s.e. rests on fewer blocks than asked for and may still hold a slow
  // drift the transient detector did not remove, so its s.e. counts this many times in the error
  // of every fit it enters (the fit's weights, and so its value, stay those of the measured s.e.).
  // Evidence that converged runs put z s.e. from a threshold is z / 2 s.e. away when all its
  // runs are strain-limited, and its confidence lower (a decision resting on it is uncertain
  // sooner).
  double strain_limit_se_factor = 2.0;
};

// One run that was looked at, whether or not it was used.
struct RunUse {
  std::string role;  // "lower" (k*/r), "center", "upper" (k* r), "tstar_lower", "tstar_upper"
  int replica = 0;   // 0 .. R-1 (replica r's seed: replica_seed(seed, r), flow_map.hpp)
  double kstar = 0, tstar = 0;
  std::string key;     // schema::run_key of the run
  std::string status;  // the run's status, or "missing"
  std::string reason;  // why it was not used (empty when used)
  bool used = false;
  // its quality: the seed, the shear strain reached, the strain limit, the relative s.e. of
  // tau_yy reached and the target it was run to (status "strain_limit": stopped short of it)
  std::uint64_t seed = 0;
  double strain = 0, max_strain = 0, relative_se_yy = 0, target_se = 0;
};

struct Evidence {
  // "three_point", "two_point_lower" (centre and k*/r), "two_point_upper", or "none"
  std::string method = "none";
  // local slope d ln tau^_yy / d ln K^ (volume; stress: implied from t* neighbours)
  bool has_slope = false;
  double slope = 0, slope_se = 0;
  // Student-t degrees of freedom of slope_se (infinite: normal) and the between-replica scatter
  // over the batch-means errors, sqrt(phi) (NaN with one replica)
  double slope_dof = std::numeric_limits<double>::infinity();
  double slope_scatter_ratio = std::numeric_limits<double>::quiet_NaN();
  int replicas = 1;       // replica sets (seeds) asked for: the most runs at any level
  int steady_blocks = 0;  // centre run(s): blocks the batch-means errors rest on (fewest)
  // controlled stress (slope above: the implied one, when method_tstar is not "none")
  double nu_sensitivity = 0, nu_sensitivity_se = 0;  // d nu / d ln k* at fixed t*
  double stress_ratio_sensitivity = 0, stress_ratio_sensitivity_se = 0;
  std::string method_tstar = "none";                             // fit of d nu / d ln t*, as method
  double nu_tstar_sensitivity = 0, nu_tstar_sensitivity_se = 0;  // d nu / d ln t* at fixed k*
  double nu_sensitivity_dof = std::numeric_limits<double>::infinity();  // as slope_dof
  double stress_ratio_sensitivity_dof = std::numeric_limits<double>::infinity();
  double nu_tstar_sensitivity_dof = std::numeric_limits<double>::infinity();
  // the centre run (with replicas: their mean; t_c/T_bc and I their geometric mean)
  double contact_time_ratio = 0, coordination = 0, inertial_number = 0;
  double stress_elastic_scaled_yy = 0, stress_elastic_scaled_xy = 0;
  double stress_inertial_scaled_yy = 0, stress_inertial_scaled_xy = 0;
  double nu = 0, stress_ratio = 0;
  // their standard errors (with replicas: of the mean, sqrt(sum se^2) / replicas), from each
  // run's batch-means errors: error bars for plots of these values
  double stress_elastic_scaled_yy_se = 0, stress_elastic_scaled_xy_se = 0;
  double stress_inertial_scaled_yy_se = 0, stress_inertial_scaled_xy_se = 0;
  double nu_se = 0, stress_ratio_se = 0, coordination_se = 0;
  std::vector<RunUse> runs;
  std::vector<std::string> notes;
};

struct Classification {
  engine::Mode mode = engine::Mode::volume;
  double nu = 0, tstar = 0, kstar = 0;  // the point (nu in volume mode, tstar in stress mode)
  Regime regime = Regime::failed;
  std::vector<Regime> candidates;  // when uncertain: the more likely first
  // regime when physical, candidates[0] when uncertain, failed when failed (maps use it)
  Regime best = Regime::failed;
  double confidence = 0;  // 0..1, see the header comment
  std::string reason;     // failed: why; otherwise the decision in words
  Evidence evidence;
};

// Replicas r >= 1 of each role (the same parameters at other seeds); any count per role.
struct Replicas {
  std::vector<const engine::RunSummary*> lower, center, upper, tstar_lower, tstar_upper;
};

// The runs around a point; lower/upper are null where there is no neighbour (map ends).
struct Neighbourhood {
  Neighbourhood() = default;
  Neighbourhood(const engine::RunSummary* lo, const engine::RunSummary* c,
                const engine::RunSummary* hi, const engine::RunSummary* t_lo = nullptr,
                const engine::RunSummary* t_hi = nullptr)
      : lower(lo), center(c), upper(hi), tstar_lower(t_lo), tstar_upper(t_hi) {}
  const engine::RunSummary* lower = nullptr;  // k* / r (or the grid's previous k*)
  const engine::RunSummary* center = nullptr;
  const engine::RunSummary* upper = nullptr;  // k* r
  // controlled stress only: the same k* at the neighbouring t* (optional)
  const engine::RunSummary* tstar_lower = nullptr;
  const engine::RunSummary* tstar_upper = nullptr;
  Replicas more;  // replicas 1 .. R-1 (the pointers above are replica 0)
};

Classification classify_volume(const Neighbourhood& n, const Thresholds& t = {});
Classification classify_stress(const Neighbourhood& n, const Thresholds& t = {});
// By the centre run's mode.
Classification classify(const Neighbourhood& n, const Thresholds& t = {});

// Confidence for a distance of z standard errors from a threshold, Student-t with dof degrees
// of freedom (infinite or NaN: the normal, erf(z / sqrt 2)): 2 F_t(z; dof) - 1. Unrounded.
double confidence_from_z(double z, double dof = std::numeric_limits<double>::infinity());

// A confidence as reported: 3 significant figures, and never 1 (at most 0.999): no finite run
// excludes the other side of a threshold. Negative or NaN: 0.
double reported_confidence(double c);

// The p-quantile of Student's t with dof degrees of freedom (infinite: the normal); e.g.
// student_t_quantile(0.95, dof) is the half-width of a 90 % interval in s.e.
double student_t_quantile(double p, double dof);

// Weighted least-squares slope of y against x with s.e. sigma_y (two or more points; the s.e.
// follows from the sigmas alone). Throws std::invalid_argument for < 2 points or equal x.
struct Slope {
  double value = 0, se = 0;
  double dof = std::numeric_limits<double>::infinity();  // Student-t degrees of freedom of se
};
Slope weighted_slope(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& sigma);

}  // namespace regimemap::regime
