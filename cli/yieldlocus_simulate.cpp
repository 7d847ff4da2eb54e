#include "cli/yieldlocus_simulate.hpp"

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

#include "calibrate/simulated_yield_locus.hpp"
#include "engine/rate_independent_limit.hpp"
#include "engine/shear_test.hpp"
#include "engine/units.hpp"

namespace regimemap::cli {

namespace {

std::vector<double> number_list(const std::string& field, const std::string& s) {
  std::vector<double> v;
  std::string item;
  std::istringstream in(s);
  while (std::getline(in, item, ','))
    if (!item.empty()) v.push_back(parse_number(field, item));
  if (v.empty()) throw engine::ParamError(field, field + " needs a comma-separated list");
  return v;
}

// "712 ± 9" with the s.e., or the value alone where there is none
std::string pm(double v, double se, int prec = 4) {
  char b[96];
  if (std::isfinite(se))
    std::snprintf(b, sizeof b, "%.*g ± %.2g", prec, v, se);
  else
    std::snprintf(b, sizeof b, "%.*g", prec, v);
  return b;
}

}  // namespace

void add_shear_protocol_options(CLI::App* c, engine::ShearTestParams& t) {
  c->add_option("--failure-rate", t.failure_rate,
                "shear rate of the shear to failure / that of the preshear (I scales with it)")
      ->capture_default_str();
  c->add_option("--pause-strain", t.pause_strain,
                "the pause at the lowered load, shear stopped, in preshear strain units")
      ->capture_default_str();
  c->add_option("--failure-strain", t.failure_strain, "strain of each shear to failure")
      ->capture_default_str();
  c->add_option("--smoothing-strain", t.smoothing_strain,
                "moving-average window of the peak rule (strain)")
      ->capture_default_str();
  c->add_option("--peak-search-strain", t.peak_search_strain,
                "the peak is sought in this first strain of each shear to failure")
      ->capture_default_str();
}

void add_yieldlocus_simulate_options(CLI::App* c, YieldLocusSimulateOptions& o) {
  add_run_options(c, o.run);
  c->add_option("--sigma-p", o.sigma_p_pa, "preshear normal stress [Pa] (with --material)");
  c->add_option("--sigma-s", o.sigma_s_pa,
                "shear-to-failure normal stresses [Pa], comma-separated (with --material)");
  c->add_option("--load-ratios", o.load_ratios,
                "sigma_S / sigma_p, comma-separated, each in (0, 1) (instead of --sigma-s)");
  c->add_option("--tstar-sim", o.tstar_sim,
                "simulate the preshear at this t* instead of the material's (stress ratios "
                "kept; the rate-independent limit, docs/CALIBRATION.md)");
  c->add_option("--inertial-sim", o.inertial_sim,
                "simulate the preshear at this inertial number I = 1/sqrt(k* t*) (k* follows)");
  c->add_flag("--own-rate", o.own_rate,
              "with --material: run at the material's own t* and I even below the "
              "rate-independent limit (by default the preshear is simulated inside it)");
  add_shear_protocol_options(c, o.test);
  c->add_option("--replicas", o.replicas, "independent packings (seeds seed, seed+1, ...)")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  c->add_option("--jobs", o.jobs, "replicas run at once")->capture_default_str();
  c->add_flag("--json", o.json, "print JSON instead of the tester's table");
  c->add_flag("--traces", o.traces, "with --json: each shear to failure's tau(strain)");
  c->add_flag("--quiet", o.quiet, "no progress on stderr");
}

void run_yieldlocus_simulate(YieldLocusSimulateOptions& o) {
  RunOptions& ro = o.run;
  ro.mode = "stress";
  const bool physical = !ro.material.empty();
  if (physical) {
    if (!(o.sigma_p_pa > 0))
      throw engine::ParamError("sigma-p", "--material needs --sigma-p [Pa], > 0");
    ro.tau0_pa = o.sigma_p_pa;
  } else if (o.sigma_p_pa > 0 || !o.sigma_s_pa.empty()) {
    throw engine::ParamError("sigma-p",
                             "--sigma-p and --sigma-s need --material (physical "
                             "units); give --tstar and --load-ratios instead");
  }
  finish_run_options(ro);
  engine::RunParams pre = ro.params;
  if (ro.params.threads > 1 && !ro.given("--threads")) pre.threads = 1;  // replicas in parallel
  std::vector<double> ratios;
  if (!o.sigma_s_pa.empty() && !o.load_ratios.empty())
    throw engine::ParamError("sigma-s", "give --sigma-s or --load-ratios, not both");
  if (!o.sigma_s_pa.empty()) {
    for (double s : number_list("sigma-s", o.sigma_s_pa)) ratios.push_back(s / o.sigma_p_pa);
  } else if (!o.load_ratios.empty()) {
    ratios = number_list("load-ratios", o.load_ratios);
  } else {
    throw engine::ParamError("load-ratios", "give --sigma-s [Pa] or --load-ratios");
  }
  // The conditions simulated. A tester's (gamma ~ 3e-3 /s, kPa) give t* ~ 1e-7 and I ~ 1e-6,
  // ~1e9 steps per strain: the cost check refuses them. Below the rate-independent limit the
  // preshear runs inside it, its force coefficients kept at their Bond numbers
  // (engine/rate_independent_limit.hpp); each shear to failure follows at sigma_S / sigma_p of
  // its t*. --tstar-sim and --inertial-sim place it by hand instead.
  if (physical && !o.own_rate && !(o.tstar_sim > 0) && !(o.inertial_sim > 0)) {
    const engine::LimitMapping lm = engine::map_into_rate_independent_limit(pre);
    if (lm.mapped && !o.quiet) std::fprintf(stderr, "yieldlocus: preshear %s\n", lm.why.c_str());
  }
  if (o.tstar_sim > 0) {
    if (ro.params.cohesion != "none" || ro.params.friction != "coulomb")
      std::fprintf(stderr,
                   "yieldlocus: note: --tstar-sim keeps the contact coefficients as given "
                   "(relative to k_n d^n); a cohesion force or load-dependent friction is not "
                   "rescaled to the new t*\n");
    pre.tstar = o.tstar_sim;
  }
  if (o.inertial_sim > 0) pre.kstar = 1.0 / (o.inertial_sim * o.inertial_sim * pre.tstar);
  calibrate::SimulatedYieldLocusRequest rq;
  rq.test = o.test;
  rq.test.preshear = pre;
  rq.test.load_ratios = ratios;
  rq.replicas = o.replicas;
  rq.jobs = o.jobs;
  if (physical) {
    rq.sigma_p_pa = o.sigma_p_pa;
    rq.particle_density_kg_m3 = ro.resolved->density_kg_m3;
  }
  // the cost: each replica's preshear and its shears to failure, up to their strain limits
  std::vector<engine::RunParams> runs;
  for (int k = 0; k < o.replicas; ++k) {
    runs.push_back(pre);
    for (double r : ratios) {
      engine::RunParams s = pre;
      s.tstar = r * pre.tstar;
      s.max_strain = o.test.failure_strain * std::max(1.0, o.test.failure_rate) + o.test.pause_strain;
      s.growth_strain = 0;
      runs.push_back(s);
    }
  }
  engine::validate(pre);
  try {
    check_run_cost(runs, ro.max_cpu_hours, o.quiet, "yieldlocus");
  } catch (const engine::ParamError& e) {
    if (e.field != "cost") throw;
    throw engine::ParamError("cost", std::string(e.what()) +
                                         ". A tester's conditions are simulated in the "
                                         "rate-independent limit unless --own-rate is given "
                                         "(docs/CALIBRATION.md)");
  }
  engine::RunHooks hooks;
  if (!o.quiet) {
    const bool tty = isatty(STDERR_FILENO);
    hooks.progress = [tty](const engine::Progress& pr) {
      std::fprintf(stderr, "%s%s strain %.2f/%.0f tau0 %.4g%s", tty ? "\r" : "", pr.phase.c_str(),
                   pr.strain, pr.max_strain, pr.tau0, tty ? "   " : "\n");
      return true;
    };
  }
  const calibrate::SimulatedYieldLocus y = calibrate::simulate_yield_locus(rq, hooks);
  if (!o.quiet) std::fprintf(stderr, "\n");
  nlohmann::json j = calibrate::simulated_yield_locus_json(y, o.traces);
  j["simulated"] = {{"tstar", pre.tstar},
                    {"kstar", pre.kstar},
                    {"inertial_number", 1.0 / std::sqrt(pre.kstar * pre.tstar)},
                    {"failure_rate", o.test.failure_rate},
                    {"particles", pre.particles},
                    {"replicas", o.replicas},
                    {"first_seed", pre.seed}};
  if (physical)
    j["material"] = {{"name", ro.resolved->name},
                     {"tstar", ro.params.tstar},
                     {"kstar", ro.params.kstar},
                     {"inertial_number", 1.0 / std::sqrt(ro.params.kstar * ro.params.tstar)}};
  if (o.json) {
    std::cout << j.dump(2) << std::endl;
  } else {
    const std::string& u = y.stress_unit;
    std::printf(
        "yield locus by the shear-cell protocol (periodic cell: homogeneous shear, no "
        "shear zone)\n");
    std::printf(
        "simulated: t* %.3g, k* %.3g, I %.3g (shear to failure x%g), N %d, %d replicas "
        "from seed %llu\n",
        pre.tstar, pre.kstar, 1.0 / std::sqrt(pre.kstar * pre.tstar), o.test.failure_rate, pre.particles,
        o.replicas, static_cast<unsigned long long>(pre.seed));
    std::printf("preshear: sigma_p %.4g %s, tau_p %s %s, solid fraction %s", y.sigma_p, u.c_str(),
                pm(y.tau_p.mean, y.tau_p.se).c_str(), u.c_str(), pm(y.nu.mean, y.nu.se).c_str());
    if (y.rho_b.n > 0) std::printf(", rho_b %s kg/m^3", pm(y.rho_b.mean, y.rho_b.se).c_str());
    std::printf("\n  %-14s %-26s %-10s %-18s %s\n", ("sigma_S [" + u + "]").c_str(),
                ("tau_y ± s.e. [" + u + "]").c_str(), "95% ±", "tau_steady", "peaks (load missed)");
    for (const auto& p : y.points)
      std::printf("  %-14.4g %-26s %-10.2g %-18s %d/%d (%d)\n", p.sigma_s,
                  pm(p.tau_y.mean, p.tau_y.se).c_str(), p.tau_y.half_width_95,
                  pm(p.tau_steady.mean, p.tau_steady.se).c_str(), p.peaks, p.tau_y.n,
                  p.load_missed);
    for (const auto& p : y.points)
      if (p.sigma_at_peak.mean > 1.2 * p.sigma_s)
        std::printf(
            "  note: at sigma_S %.4g the measured sigma_yy at the peak was %.2f sigma_S: "
            "the cell lagged the sample's dilation and tau_y is high; shear to failure "
            "slower (--failure-rate, docs/CALIBRATION.md)\n",
            p.sigma_s, p.sigma_at_peak.mean / p.sigma_s);
    if (y.locus) {
      const calibrate::YieldLocus& l = *y.locus;
      std::printf(
          "tau_c %s %s, phi_lin %s deg, sigma_c %s %s, sigma_1 %s %s, ff_c %s, phi_e %s "
          "deg\n",
          pm(l.tau_c, l.tau_c_se).c_str(), u.c_str(), pm(l.phi_lin_deg, l.phi_lin_se_deg).c_str(),
          pm(l.sigma_c, l.sigma_c_se).c_str(), u.c_str(), pm(l.sigma_1, l.sigma_1_se).c_str(),
          u.c_str(), pm(l.ffc, l.ffc_se).c_str(), pm(l.phi_e_deg, l.phi_e_se_deg).c_str());
    } else {
      std::printf("no locus: %s\n", y.ok ? y.locus_error.c_str() : y.reason.c_str());
    }
  }
  if (!y.ok) throw std::runtime_error("yieldlocus: " + y.reason);
}

}  // namespace regimemap::cli
