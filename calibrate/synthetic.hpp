// Test data sets with a known answer: runs the engine with an effect the calibration is not
// told about (at its own particle number and seed), adds multiplicative noise, and writes the
// result in the measured-data format with the *declared* material in the header.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "calibrate/dataset.hpp"
#include "engine/rate_independent_limit.hpp"
#include "batch/run_batch.hpp"

namespace regimemap::calibrate {

struct Condition {
  engine::Mode mode = engine::Mode::volume;
  double nu = 0, tau0_pa = 0, shear_rate = 0;
};

struct SyntheticSpec {
  engine::Material declared;  // what the data set's header says
  double true_mu = -1;        // < 0: the declared mu
  // the hidden effect: "" | load_dependent_friction | cohesion | rolling_resistance | wear_drift
  std::string hidden;
  double hidden_value = 0;  // alpha | F_c/(k_n d^n) | mu_r | relative mu drift over the test order
  double friction_fref = 1e-3;  // load_dependent_friction: F_ref / (k_n d^n)
  std::vector<Condition> conditions;
  double noise = 0.04;  // relative standard deviation of the multiplicative noise
  std::uint64_t noise_seed = 5;
  int particles = 300;
  std::uint64_t seed = 77;
  double target_se = 0.03, max_strain = 30;
  // stress rows below the rate-independent limit are simulated inside it, as the calibration
  // does (engine/rate_independent_limit.hpp)
  bool rate_independent_limit = true;
  engine::RateIndependentLimit limit;
};

// Throws engine::ParamError for an unknown hidden effect, std::runtime_error when a run fails.
Dataset synthesize(const SyntheticSpec& spec, const regime::BatchOptions& batch);

}  // namespace regimemap::calibrate
