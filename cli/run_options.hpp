// Flags shared by every subcommand that describes a run (point, bench, and later map).
#pragma once
#include <CLI/CLI.hpp>
#include <string>

#include "engine/params.hpp"

namespace regimemap::cli {

struct RunOptions {
  engine::RunParams params;
  std::string mode = "volume";
};

inline void add_run_options(CLI::App* c, RunOptions& o) {
  auto& p = o.params;
  c->add_option("--mode", o.mode, "volume (fixed nu) or stress (fixed tstar)")
      ->check(CLI::IsMember({"volume", "stress"}));
  c->add_option("--nu", p.nu, "solid fraction, (0, 0.74)");
  c->add_option("--tstar", p.tstar, "applied stress tau0 d^(2-n)/k_n, (0, 0.05]");
  c->add_option("--kstar", p.kstar, "stiffness k_n/(rho d^(4-n) gamma^2), > 0");
  c->add_option("--mu", p.mu, "surface friction, >= 0");
  c->add_option("--eps", p.eps, "normal restitution, (0, 1]");
  c->add_option("--law", p.law, "normal contact law: linear | hertz | power");
  c->add_option("--exponent", p.exponent, "n for --law power, > 0");
  c->add_option("--damping", p.damping, "linear | tsuji (default: linear for n = 1, else tsuji)");
  c->add_option("--tangential", p.tangential,
                "linear_history | mindlin (default: linear_history for n = 1, else mindlin)");
  c->add_option("--friction", p.friction, "friction law: coulomb | load_dependent");
  c->add_option("--friction-alpha", p.friction_alpha,
                "load_dependent: mu = mu (F_n/F_ref)^(alpha-1), alpha in (0, 2]");
  c->add_option("--friction-fref", p.friction_fref,
                "load_dependent: reference force F_ref/(k_n d^n), (0, 1]");
  c->add_option("--cohesion", p.cohesion, "adhesion: none | constant");
  c->add_option("--cohesion-force", p.cohesion_force,
                "constant: pull-off force F_c/(k_n d^n), [0, 0.05^n]");
  c->add_option("--rolling", p.rolling, "rolling resistance: none | constant_torque");
  c->add_option("--rolling-mu", p.rolling_mu, "constant_torque: M_r = mu_r R* F_n, [0, 1]");
  c->add_option("--kt-ratio", p.kt_ratio, "tangential/normal stiffness kappa, (0, 10]");
  c->add_option("--particles", p.particles, "number of spheres, >= 50");
  c->add_option("--polydispersity", p.polydispersity,
                "half-width of the uniform diameter distribution / d, [0, 0.5)");
  c->add_option("--seed", p.seed, "random seed");
  c->add_option("--target-se", p.target_se, "relative standard error target, (0, 1)");
  c->add_option("--max-strain", p.max_strain, "strain limit of the shear phase");
  c->add_option("--dt-fraction", p.dt_fraction, "time step / binary collision time, <= 0.02");
  c->add_option("--growth-strain", p.growth_strain, "strain of the start-up growth");
  c->add_option("--skin", p.skin, "Verlet skin / d");
  p.threads = 2;
  c->add_option("--threads", p.threads, "OpenMP threads (results depend on seed and threads)");
}

// Turns the mode string into params.mode; run after parsing.
inline void finish_run_options(RunOptions& o) {
  o.params.mode = o.mode == "stress" ? engine::Mode::stress : engine::Mode::volume;
}

}  // namespace regimemap::cli
