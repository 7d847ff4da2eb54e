// A yield locus by simulating the shear-cell protocol (engine/shear_test.hpp) at independent
// packings: each point of shear to failure (sigma_S, tau_y) as the mean over replicas (seeds)
// with its standard error, the locus evaluated as a tester does (calibrate/yield_locus.hpp)
// from those points, weighted by their errors, and the preshear's error propagated.
#pragma once
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calibrate/yield_locus.hpp"
#include "engine/shear_test.hpp"

namespace regimemap::calibrate {

struct SimulatedYieldLocusRequest {
  // Dimensionless and fully resolved; test.preshear.seed is the first replica's seed, the
  // others follow it (seed + 1, ...). Where the run stands for slower, stiffer conditions
  // (the rate-independent limit) the caller has mapped it already.
  engine::ShearTestParams test;
  int replicas = 3;  // >= 2 for an error; 3 or more asked for
  // The preshear load the simulation stands for [Pa]: stresses are reported as
  // sigma_sim * sigma_p_pa / sigma_p_sim (stress ratios kept); 0: simulation units.
  double sigma_p_pa = 0;
  double particle_density_kg_m3 = 0;  // rho_s, for the bulk density rho_b = nu rho_s (0: none)
  int jobs = 1;                       // replicas run at once (threads of this process)
};

// Mean over replicas, its s.e. (sd / sqrt(n)) and the half-width of the 95 % Student-t
// interval (n - 1 dof); se and half_width NaN for one replica.
struct ReplicaStat {
  double mean = 0, se = 0, half_width_95 = 0;
  int n = 0;
};
ReplicaStat replica_stat(const std::vector<double>& values);

struct SimulatedPoint {
  double load_ratio = 0, sigma_s = 0;  // applied [Pa or simulation units]
  ReplicaStat tau_y, sigma_at_peak, paused_sigma, tau_steady, nu_at_peak;
  int peaks = 0;  // replicas in which tau_y was a peak (the others: their plateau)
  int load_missed = 0;  // replicas whose stage missed sigma_S by more than max(5%, 3 s.e.)
  std::vector<double> tau_y_values;
};

struct SimulatedYieldLocus {
  double stress_scale = 1;  // [Pa] per simulation stress unit (1: none given)
  std::string stress_unit = "rho d^2 gamma^2";
  double sigma_p = 0;
  ReplicaStat tau_p, sigma_p_measured, nu, rho_b;
  std::vector<SimulatedPoint> points;
  YieldLocusPoints locus_points;
  std::optional<YieldLocus> locus;
  std::string locus_error;  // why no locus (evaluate_yield_locus refused the points)
  std::vector<engine::ShearTestResult> replicas;
  bool ok = false;
  std::string reason;
};

// Runs the replicas (jobs at once) and assembles them. hooks go to every run of every replica
// (called from several threads where jobs > 1).
SimulatedYieldLocus simulate_yield_locus(const SimulatedYieldLocusRequest& request,
                                         const engine::RunHooks& hooks = {});
// The assembly alone, from replicas run elsewhere (a worker each, say), in seed order.
SimulatedYieldLocus assemble_yield_locus(const SimulatedYieldLocusRequest& request,
                                         std::vector<engine::ShearTestResult> replicas);

// What a tester reports, per point with its error; traces left out unless with_traces.
nlohmann::json simulated_yield_locus_json(const SimulatedYieldLocus& y, bool with_traces = false);

}  // namespace regimemap::calibrate
