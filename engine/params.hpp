// Run parameters in simulation units (d = 1, rho = 1, gamma = 1; see docs/ARCHITECTURE.md).
#pragma once
#include <cstdint>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>

namespace regimemap::engine {

enum class Mode { volume, stress };

struct RunParams {
  Mode mode = Mode::volume;
  double nu = 0.6;              // solid fraction (volume mode)
  double tstar = 0.0;           // tau0 d^(2-n) / k_n (stress mode)
  double kstar = 1e5;           // k_n / (rho d^(4-n) gamma^2); equals k_n in simulation units
  double mu = 0.5;              // surface friction coefficient
  double eps = 0.7;             // normal restitution coefficient
  std::string law = "linear";   // normal sub-model: linear | hertz | power
  double exponent = 1.0;        // n in F_n = k_n delta^n (fixed by law except for power)
  std::string damping = "";     // linear | tsuji ("" = linear for n = 1, tsuji otherwise)
  std::string tangential = "";  // linear_history | mindlin | mindlin_rescale_force ("" =
                                // linear_history for n = 1, else mindlin)
  std::string friction = "coulomb";          // coulomb | load_dependent
  std::string torque_arm = "contact_point";  // contact_point (R - delta/2) | radius (R)
  std::string coulomb_cap = "abs";  // coulomb: slider load |F_n| (LAMMPS) | positive: max(F_n, 0)
  std::string cohesion = "none";    // none | constant | capillary
  std::string rolling = "none";     // none | constant_torque
  // The contact sub-models' own coefficients (friction_alpha, cohesion_force, rolling_mu, ...),
  // by the names their headers in engine/contact/ declare, in the units declared there
  // (relative to k_n d^n for forces). One not given is at its declared default: read them with
  // coefficient(), write them with set_coefficient().
  std::map<std::string, double, std::less<>> coefficients;
  double kt_ratio = 2.0 / 7.0;  // kappa: tangential / normal (secant) stiffness
  int particles = 1000;
  double polydispersity = 0.0;  // half-width of uniform diameter distribution, relative to d
  std::uint64_t seed = 1;
  double target_se = 0.03;  // relative standard error target for tau_yy and tau_xy
  // stress mode: absolute standard error target for nu (a relative target of 3% is +-0.018 in
  // nu and never decided when a run stops); see docs/RHEOLOGY.md "Stopping a stress-mode run"
  double target_se_nu = 5e-4;
  double max_strain = 200.0;  // strain limit of the shear phase
  // Numerical settings (part of the canonical parameters: they change results).
  double dt_fraction = 0.02;         // time step / binary collision time (<= 1/50)
  double growth_strain = 3.0;        // strain over which particles grow to their final size
  double block_strain = 1.0;         // batch-means block length (strain)
  int min_blocks = 8;                // steady-state blocks needed before convergence is judged
  double skin = 0.1;                 // Verlet skin / d
  double overlap_mean_limit = 0.05;  // failure bound on mean overlap / d
  double overlap_max_limit = 0.25;   // failure bound on max overlap / d
  // Execution (not part of the canonical key: results are statistically equivalent).
  int threads = 1;
  // Reorder particles by cell at each neighbour-list build: auto (from 1024 particles on, where
  // memory locality pays), on, off. Changes the floating-point trajectory, not the physics.
  std::string spatial_sort = "auto";

  // A sub-model coefficient as given, or its declared default; ParamError for a name no
  // sub-model declares.
  double coefficient(std::string_view name) const;
  void set_coefficient(std::string_view name, double value);  // ParamError as coefficient()
};

// A rejected parameter: field names it as the user wrote it, what() says the allowed range.
struct ParamError : std::invalid_argument {
  std::string field;
  ParamError(std::string f, const std::string& what)
      : std::invalid_argument(what), field(std::move(f)) {}
};

// Checks every field against its allowed range (the parameter table, engine/param_table.hpp) and
// the contact sub-models' own checks; throws ParamError naming the first bad one.
void validate(const RunParams& p);

namespace contact {
struct ContactSpec;
}
// The contact sub-models and coefficients a run uses (defaults resolved: damping linear for
// n = 1 and tsuji otherwise, tangential linear_history for n = 1 and mindlin otherwise);
// alpha is the damping coefficient. validate() checks it with the sub-models' own checks.
contact::ContactSpec resolve_contact(const RunParams& p, double alpha);

// The particle count from which the neighbour list sorts particles by cell (spatial_sort).
int spatial_sort_threshold(const std::string& spatial_sort);

// The normal-law exponent a law implies (linear 1, hertz 1.5, power: p.exponent).
double law_exponent(const RunParams& p);

// A contact's force F / (k_n d^n) at the overlap bound: overlap_mean_limit^n (n = 1 while the law
// gives none). The one upper bound of every force coefficient whose equilibrium overlap must lie
// inside the bound (pull-off forces), and, times the packing's factor, of t*.
double overlap_bound_force(const RunParams& p);

// The damping and tangential sub-models in effect: as given, or the law's default (linear and
// linear_history for n = 1, tsuji and mindlin otherwise).
std::string damping_name(const RunParams& p);
std::string tangential_name(const RunParams& p);

}  // namespace regimemap::engine
