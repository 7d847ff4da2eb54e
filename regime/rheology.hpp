// The local constitutive law of steady simple shear from a controlled-stress sweep (issue 19):
// mu(I) = mu_s + (mu_2 - mu_s) / (1 + I_0 / I) (Jop, Forterre & Pouliquen 2006) and
// phi(I) = phi_c - b I^beta, fitted by weighted least squares to the level means of a sweep over
// the inertial number I = gamma d sqrt(rho / tau_yy) at fixed t* = tau0 d^(2-n) / k_n, each level
// at R seeds (independent packings).
//
// A sweep is a one-row stress-mode map (regime/flow_map.hpp): k* = 1 / (t* I^2) in simulation
// units (tau0 = t* k*, for every law), so the CLI and the server plan the same runs, with the same
// run keys, and share their cache. Pure computation: plan_rheology lists the runs, fit_rheology
// turns their summaries into the report.
//
// Errors. A level's value is the mean over its replicas; its s.e. is the larger of the batch-means
// error of that mean and the scatter between replicas, pooled over all levels of a quantity as a
// Birge ratio (the scatter between independent packings is what a batch-means error understates,
// docs/REGIMES.md). A fit's parameter s.e. come from the weighted Jacobian at the optimum, scaled
// by sqrt(chi2/dof) when that exceeds 1; intervals use Student-t at the fit's dof.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "engine/run.hpp"
#include "regime/flow_map.hpp"

namespace regimemap::regime {

struct RheologySpec {
  double tstar = 1e-4;
  // the sweep, either in k* or in I (log-spaced, count values from lo to hi)
  bool by_inertial_number = false;
  double lo = 1e5, hi = 1e9;
  int count = 5;
  engine::RunParams base;  // mu, eps, law, particles, seed, ... (mode and tstar are set here)
  int replicas = kDefaultReplicas;
};

// Throws engine::ParamError naming the field ("tstar", "inertial", "kstar", "replicas", or a run
// parameter) for a sweep that cannot be planned.
MapSpec rheology_map_spec(const RheologySpec& spec);

// One inertial-number level: replica means and their s.e. (see the header comment).
struct RheologyLevel {
  double kstar = 0;
  double inertial_number = 0, inertial_number_se = 0;  // measured: gamma / sqrt(tau_yy)
  double mu = 0, mu_se = 0;                            // tau_xy / tau_yy
  double mu_p = 0, mu_p_se = 0;                        // tau_xy / p, p = tr(sigma) / 3
  double nu = 0, nu_se = 0;
  double coordination = 0;
  // homogeneity (engine/structure.hpp): the smallest fraction of homogeneous 1-strain windows
  // and the largest Q6 over the level's runs; extreme local shear rates / gamma
  double homogeneous_window_fraction = 1, bond_order_q6 = 0;
  double local_shear_rate_min = INFINITY, local_shear_rate_max = 0;
  double nu_drift_per_strain_max = 0;  // largest |drift| of nu over the kept window
  // usable runs, failed ones, strain-limit ones (usable), unfinished ones
  int runs = 0, failed = 0, unconverged = 0, pending = 0;
};

struct FitParameter {
  std::string name;
  double value = 0, se = 0;
  double ci95_lo = 0, ci95_hi = 0;  // Student-t at the fit's dof
};

struct RheologyFit {
  std::string law;       // "mu(I) = mu_s + (mu_2 - mu_s)/(1 + I_0/I)" ...
  std::string quantity;  // mu | mu_p | nu
  bool ok = false;
  std::string why_not;  // when !ok
  std::vector<FitParameter> parameters;
  double chi2 = 0;
  int dof = 0;
  double chi2_per_dof = 0;
  // P(chi2 >= the observed | the law, the errors): the chance of a worse fit if the law holds and
  // the level errors are right (NaN without dof); below ~0.01 one of the two is wrong
  double chi2_p_value = NAN;
  // the law's own error: the scatter (in the fitted quantity's units) to add in quadrature to the
  // level errors for chi2/dof = 1, i.e. how closely the law describes these data beyond their
  // errors (0 when chi2/dof <= 1; NaN without dof)
  double law_error = NAN;
  bool se_scaled = false;           // chi2/dof > 1: the s.e. were scaled by sqrt(chi2/dof)
  std::vector<double> residual_se;  // (data - law) / s.e. per level used
  // the fitted law and its s.e. (from the parameter covariance, scaled as the parameters' s.e.)
  // at 33 log-spaced I across the levels used: what the page draws as the law's band
  struct BandPoint {
    double inertial_number = 0, value = 0, se = 0;
  };
  std::vector<BandPoint> band;
  int points = 0;
  const FitParameter* find(const std::string& name) const;
};

// How the replica scatter compares with the batch-means errors, per quantity: sqrt of the pooled
// Birge ratio (NaN with one replica per level).
struct ScatterRatios {
  double mu = 0, mu_p = 0, nu = 0;
};

// A published value to set beside the fit (same quantity, conditions as near as published).
struct PublishedValue {
  // ratio: the stress ratio the value is defined with, "mu" (tau_xy / tau_yy, shear over the
  // normal stress on the shear plane; "mu_linear": of the linear law) or "mu_p" (tau_xy / p);
  // the fit compared is of that ratio (empty: the phi fits)
  std::string source, citation, quantity, ratio, conditions, note;
  double value = 0;
  bool checked = false;  // read from the source's text here (false: quoted from secondary sources)
};

struct RheologyReport {
  RheologySpec spec;
  std::vector<RheologyLevel> levels;  // by increasing I
  ScatterRatios scatter;
  // mu(I) of Jop et al. and the linear law mu_s + a I (da Cruz et al.), each with mu = tau_xy /
  // tau_yy and with tau_xy / p; phi with beta free and beta = 1
  RheologyFit mu_fit, mu_p_fit, mu_linear_fit, mu_p_linear_fit, phi_fit, phi_linear_fit;
  // every fit with its JSON key, in report order
  std::vector<std::pair<std::string, const RheologyFit*>> fits() const {
    return {{"mu", &mu_fit},
            {"mu_p", &mu_p_fit},
            {"mu_linear", &mu_linear_fit},
            {"mu_p_linear", &mu_p_linear_fit},
            {"phi", &phi_fit},
            {"phi_linear", &phi_linear_fit}};
  }
  std::vector<PublishedValue> published;
  std::vector<std::string> notes;
};

// The fits of given levels (what fit_rheology does after grouping).
RheologyReport fit_rheology_levels(const RheologySpec& spec, std::vector<RheologyLevel> levels,
                                   const ScatterRatios& scatter);

// The runs a sweep needs (the map plan's runs, replica-major).
MapPlan plan_rheology(const RheologySpec& spec);

// The levels and fits from the summaries of plan.runs (same order). Throws std::invalid_argument
// if the count does not match.
RheologyReport fit_rheology(const RheologySpec& spec, const MapPlan& plan,
                            const std::vector<engine::RunSummary>& summaries);

// The levels alone (grouping and errors), for any one-row stress-mode map's summaries.
std::vector<RheologyLevel> rheology_levels(const MapPlan& plan,
                                           const std::vector<engine::RunSummary>& summaries,
                                           ScatterRatios* scatter = nullptr);
// The same from the runs of each level (its replicas, any order; a status other than
// converged, strain_limit or failed counts as pending), e.g. a stored map's centre runs.
struct RheologyGroup {
  double kstar = 0;
  std::vector<const engine::RunSummary*> runs;
};
std::vector<RheologyLevel> rheology_levels(const std::vector<RheologyGroup>& groups,
                                           ScatterRatios* scatter = nullptr);

// Weighted fits to levels (>= 4 levels for a three-parameter law, >= 3 for phi linear).
RheologyFit fit_mu_of_inertial(const std::vector<RheologyLevel>& levels, bool use_mean_pressure);
RheologyFit fit_phi_of_inertial(const std::vector<RheologyLevel>& levels, bool beta_free);
// mu = mu_s + a I (>= 3 levels)
RheologyFit fit_mu_linear(const std::vector<RheologyLevel>& levels, bool use_mean_pressure);

// Published values for the same friction and restitution (and their conditions).
std::vector<PublishedValue> published_rheology(double mu, double eps);

}  // namespace regimemap::regime
