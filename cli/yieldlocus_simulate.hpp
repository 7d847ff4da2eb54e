// regimemap yieldlocus --simulate: the shear-cell protocol (engine/shear_test.hpp) at replica
// packings, the locus evaluated as a tester does (calibrate/simulated_yield_locus.hpp).
#pragma once
#include <CLI/CLI.hpp>
#include <string>

#include "cli/run_options.hpp"
#include "engine/shear_test.hpp"

namespace regimemap::cli {

struct YieldLocusSimulateOptions {
  RunOptions run;             // the material or k*, t*_p, the contact model, particles, seed
  double sigma_p_pa = 0;      // with --material: the preshear load [Pa]
  std::string sigma_s_pa;     // with --material: the loads of shear to failure [Pa], a list
  std::string load_ratios;    // or sigma_S / sigma_p, a list
  double tstar_sim = 0;       // overrides: the simulated t* and inertial number of the
  double inertial_sim = 0;    // preshear (k* = 1 / (I^2 t*)), stress ratios kept
  // the protocol's settings (failure rate, pause, failure strain, peak rule), the engine's
  // defaults; its preshear and load ratios are filled from the flags above
  engine::ShearTestParams test;
  int replicas = 3;
  int jobs = 1;
  bool json = false, traces = false, quiet = false;
  bool own_rate = false;  // with a material: no mapping into the rate-independent limit
};

// The shear-cell protocol's flags (failure rate, pause, failure strain, peak rule), one set for
// yieldlocus --simulate, calibrate and synthesize (their points of shear to failure).
void add_shear_protocol_options(CLI::App* c, engine::ShearTestParams& t);
// The flags (on the yieldlocus subcommand, beside --export).
void add_yieldlocus_simulate_options(CLI::App* c, YieldLocusSimulateOptions& o);
// Resolves, checks the cost, runs, prints (text, or JSON with --json). ParamError for bad input.
void run_yieldlocus_simulate(YieldLocusSimulateOptions& o);

}  // namespace regimemap::cli
