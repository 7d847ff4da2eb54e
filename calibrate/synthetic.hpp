// Test data sets with a known answer: runs the engine with an effect the calibration is not
// told about (at its own particle number and seed), adds multiplicative noise, and writes the
// result in the measured-data format with the *declared* material in the header.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "batch/run_batch.hpp"
#include "calibrate/dataset.hpp"
#include "engine/rate_independent_limit.hpp"
#include "engine/shear_test.hpp"

namespace regimemap::calibrate {

struct Condition {
  engine::Mode mode = engine::Mode::volume;
  double nu = 0, tau0_pa = 0, shear_rate = 0;
  // > 0: a point of shear to failure at this normal stress [Pa] of the level presheared at
  // tau0_pa (stress mode; the set must hold the level's preshear, a condition without it)
  double sigma_s_pa = 0;
};

struct SyntheticSpec {
  engine::Material declared;  // what the data set's header says
  double true_mu = -1;        // < 0: the declared mu
  // the hidden effect: "" | load_dependent_friction | cohesion | rolling_resistance | wear_drift
  std::string hidden;
  double hidden_value = 0;  // alpha | F_c/(k_n d^n) | mu_r | relative mu drift over the test order
  double friction_fref = 1e-3;  // load_dependent_friction: F_ref / (k_n d^n)
  // the material's liquid content (NAN: not declared): a hidden liquid-bridge effect's bridge
  // volume follows it (apply_liquid), as the calibration's does
  double liquid_content = NAN;
  std::vector<Condition> conditions;
  double noise = 0.04;  // relative standard deviation of the multiplicative noise
  std::uint64_t noise_seed = 5;
  int particles = 300;
  std::uint64_t seed = 77;
  // steady rows: each the geometric mean of this many packings (seeds seed, seed + 7919, ...),
  // its stated uncertainty the noise combined with the packings' scatter over sqrt(packings)
  // (each row's own sd of ln, floored by the sd pooled over the set's rows of that quantity:
  // two packings give one degree of freedom) and the runs' mean s.e. over sqrt(packings).
  // 1: one packing, its scatter unstated (a row then claims less error than it carries:
  // issue 32, the weak-rolling set's dilute rows). A level's points of shear to failure are one
  // shear test of as many packings (seeds seed, seed + 1, ...; calibrate/yield_rows.hpp:
  // decided on their mean trace, each point the mean, its error that of a mean).
  int packings = 1;
  double target_se = 0.03, max_strain = 30;
  // stress rows below the rate-independent limit are simulated inside it, as the calibration
  // does (engine/rate_independent_limit.hpp)
  bool rate_independent_limit = true;
  engine::RateIndependentLimit limit;
  // the protocol of the points of shear to failure, as the calibration's (its preshear and
  // load ratios are each level's): one shear test per level, the hidden effect in it
  engine::ShearTestParams shear_test;
};

// Throws engine::ParamError for an unknown hidden effect or a point of shear to failure
// without its level's preshear, std::runtime_error when a run fails. Shear tests run in this
// process (batch.jobs at a time, batch.cache_dir their cache).
Dataset synthesize(const SyntheticSpec& spec, const batch::BatchOptions& batch);

// The conditions of yield loci as a tester runs them: per preshear normal stress sigma_p [Pa]
// its preshear and a point of shear to failure at each sigma_S = ratio sigma_p.
std::vector<Condition> yield_locus_conditions(const std::vector<double>& sigma_p_pa,
                                              const std::vector<double>& load_ratios,
                                              double shear_rate);

}  // namespace regimemap::calibrate
