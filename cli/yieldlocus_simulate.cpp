#include "cli/yieldlocus_simulate.hpp"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <mutex>
#include <sstream>

#include "calibrate/simulated_yield_locus.hpp"
#include "engine/rate_independent_limit.hpp"
#include "engine/shear_test.hpp"
#include "engine/units.hpp"
#include "schema/canonical.hpp"

namespace regimemap::cli {

namespace {

// A file written aside and renamed into place: a reader sees the old one or the whole new one.
bool write_whole(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) return false;
  const bool written = std::fputs(text.c_str(), f) >= 0;
  if (std::fclose(f) != 0 || !written) return false;
  return std::rename(tmp.c_str(), path.c_str()) == 0;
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

namespace {

using Kind = SettingKind;

YieldLocusSetting number(std::string name, std::string flag, std::string unit, std::string help,
                         std::function<double*(YieldLocusSimulateOptions&)> at, double lo,
                         bool lo_open, double hi, bool hi_open, bool optional = false) {
  YieldLocusSetting s;
  s.name = std::move(name), s.flag = std::move(flag), s.unit = std::move(unit);
  s.help = std::move(help), s.real = std::move(at);
  s.lo = lo, s.lo_open = lo_open, s.hi = hi, s.hi_open = hi_open, s.optional = optional;
  return s;
}

YieldLocusSetting list(std::string name, std::string flag, std::string unit, std::string help,
                       std::function<std::string*(YieldLocusSimulateOptions&)> at, double lo,
                       double hi, bool hi_open) {
  YieldLocusSetting s;
  s.name = std::move(name), s.flag = std::move(flag), s.kind = Kind::list;
  s.unit = std::move(unit), s.help = std::move(help), s.text = std::move(at);
  s.lo = lo, s.lo_open = true, s.hi = hi, s.hi_open = hi_open, s.optional = true;
  return s;
}

// A setting of the shear-cell protocol: its field in engine::ShearTestParams as well
YieldLocusSetting protocol(YieldLocusSetting s, double engine::ShearTestParams::*field) {
  s.protocol = field;
  return s;
}

YieldLocusSetting switch_(std::string name, std::string flag, std::string help,
                          std::function<bool*(YieldLocusSimulateOptions&)> at) {
  YieldLocusSetting s;
  s.name = std::move(name), s.flag = std::move(flag), s.kind = Kind::flag;
  s.help = std::move(help), s.on = std::move(at);
  return s;
}

std::string fmt(double v) {
  if (std::isinf(v)) return "inf";
  return engine::format_number(v);
}

// The range of a number, or of each item of a list, as ParamError says it.
void check_in_range(const YieldLocusSetting& s, double v) {
  const bool ok = std::isfinite(v) && (s.lo_open ? v > s.lo : v >= s.lo) &&
                  (std::isinf(s.hi) || (s.hi_open ? v < s.hi : v <= s.hi));
  if (!ok)
    throw engine::ParamError(
        s.name, s.name + " (" + s.flag + ") must be " +
                    (s.kind == Kind::list ? "a list of numbers each in " : "in ") +
                    setting_range_text(s) + (s.unit != "1" ? " [" + s.unit + "]" : "") + ", got " +
                    fmt(v));
}

std::vector<double> number_list(const YieldLocusSetting& s, const std::string& text) {
  std::vector<double> v;
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, ','))
    if (!item.empty()) v.push_back(parse_number(s.name, item));
  if (v.empty()) throw engine::ParamError(s.name, s.name + " needs a comma-separated list");
  for (double x : v) check_in_range(s, x);
  return v;
}

const YieldLocusSetting& setting(const std::string& name) {
  for (const YieldLocusSetting& s : yieldlocus_settings())
    if (s.name == name) return s;
  throw std::logic_error("no yieldlocus setting " + name);
}

// A number as a flag's text, exactly (the API's request parsed back to the same double).
std::string exact(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

}  // namespace

const std::vector<YieldLocusSetting>& yieldlocus_settings() {
  using O = YieldLocusSimulateOptions;
  static const std::vector<YieldLocusSetting> table = [] {
    std::vector<YieldLocusSetting> t;
    YieldLocusSetting material;
    material.name = "material", material.flag = "--material", material.kind = Kind::name;
    material.help =
        "material preset (physical units: stresses in Pa; sets law, exponent, mu, eps unless "
        "given)";
    for (const engine::Material& m : engine::material_presets()) material.choices.push_back(m.name);
    material.optional = true;
    t.push_back(material);
    t.push_back(number("shear_rate", "--shear-rate", "1/s",
                       "the preshear's shear rate with material: gives k*", nullptr, 0, true,
                       INFINITY, false, true));
    t.push_back(number(
        "sigma_p_pa", "--sigma-p", "Pa", "preshear normal stress (with a material)",
        [](O& o) { return &o.sigma_p_pa; }, 0, true, INFINITY, false, true));
    t.push_back(list(
        "sigma_s_pa", "--sigma-s", "Pa", "shear-to-failure normal stresses (with a material)",
        [](O& o) { return &o.sigma_s_pa; }, 0, INFINITY, false));
    t.push_back(list(
        "load_ratios", "--load-ratios", "1",
        "sigma_S / sigma_p of each shear to failure (instead of the stresses in Pa)",
        [](O& o) { return &o.load_ratios; }, 0, 1, true));
    t.push_back(number(
        "tstar_sim", "--tstar-sim", "1",
        "simulate the preshear at this t* instead of the material's (stress "
        "ratios kept; the rate-independent limit, docs/CALIBRATION.md)",
        [](O& o) { return &o.tstar_sim; }, 0, true, INFINITY, false, true));
    t.push_back(number(
        "inertial_sim", "--inertial-sim", "1",
        "simulate the preshear at this inertial number I = 1/sqrt(k* t*) (k* "
        "follows)",
        [](O& o) { return &o.inertial_sim; }, 0, true, INFINITY, false, true));
    t.push_back(switch_("own_rate", "--own-rate",
                        "with material: run at the material's own t* and I even below the "
                        "rate-independent limit (by default the preshear is simulated inside it)",
                        [](O& o) { return &o.own_rate; }));
    t.push_back(
        protocol(number(
                     "failure_rate", "--failure-rate", "1",
                     "shear rate of the shear to failure / that of the preshear (I scales with "
                     "it)",
                     [](O& o) { return &o.test.failure_rate; }, 0, true, INFINITY, false),
                 &engine::ShearTestParams::failure_rate));
    t.push_back(
        protocol(number(
                     "pause_strain", "--pause-strain", "1",
                     "the pause at the lowered load, shear stopped, in preshear strain units",
                     [](O& o) { return &o.test.pause_strain; }, 0, false, INFINITY, false),
                 &engine::ShearTestParams::pause_strain));
    t.push_back(
        protocol(number(
                     "failure_strain", "--failure-strain", "1", "strain of each shear to failure",
                     [](O& o) { return &o.test.failure_strain; }, 0, true, INFINITY, false),
                 &engine::ShearTestParams::failure_strain));
    t.push_back(
        protocol(number(
                     "smoothing_strain", "--smoothing-strain", "1",
                     "moving-average window of the peak rule (strain)",
                     [](O& o) { return &o.test.smoothing_strain; }, 0, true, INFINITY, false),
                 &engine::ShearTestParams::smoothing_strain));
    t.push_back(
        protocol(number(
                     "peak_search_strain", "--peak-search-strain", "1",
                     "the peak is sought in this first strain of each shear to failure",
                     [](O& o) { return &o.test.peak_search_strain; }, 0, true, INFINITY, false),
                 &engine::ShearTestParams::peak_search_strain));
    YieldLocusSetting replicas;
    replicas.name = "replicas", replicas.flag = "--replicas", replicas.kind = Kind::integer;
    replicas.help = "independent packings (seeds seed, seed+1, ...); 2 or more for errors";
    replicas.lo = 1, replicas.hi = 1000;
    replicas.integer = [](O& o) { return &o.replicas; };
    t.push_back(replicas);
    YieldLocusSetting jobs = replicas;
    jobs.name = "jobs", jobs.flag = "--jobs", jobs.help = "replicas run at once (threads)";
    jobs.hi = 64;
    jobs.integer = [](O& o) { return &o.jobs; };
    t.push_back(jobs);
    t.push_back(switch_("traces", "--traces",
                        "with JSON: each shear to failure's tau(strain) in the result",
                        [](O& o) { return &o.traces; }));
    return t;
  }();
  return table;
}

std::string setting_range_text(const YieldLocusSetting& s) {
  if (s.kind == Kind::name) {
    std::string r = "one of ";
    for (std::size_t i = 0; i < s.choices.size(); ++i) r += (i ? ", " : "") + s.choices[i];
    return r;
  }
  if (s.kind == Kind::flag) return "true or false";
  return std::string(s.lo_open ? "(" : "[") + fmt(s.lo) + ", " + fmt(s.hi) +
         (s.hi_open || std::isinf(s.hi) ? ")" : "]");
}

bool yieldlocus_takes_run_param(const engine::ParamSpec& s) {
  // not the execution's rows (threads): a study's replicas run one thread each, `jobs` at once,
  // so a request cannot ask for more of the machine than its jobs
  return s.in_requests && s.kind != engine::ParamKind::mode && s.owner != "execution";
}

namespace {
std::string flag_help(const YieldLocusSetting& s) {
  std::string help = s.help;
  if (s.unit != "1") help += " [" + s.unit + "]";
  if (s.kind == Kind::list) help += ", comma-separated, each in " + setting_range_text(s);
  if (s.kind == Kind::real || s.kind == Kind::integer) help += ", " + setting_range_text(s);
  return help;
}
}  // namespace

void add_shear_protocol_options(CLI::App* c, engine::ShearTestParams& t) {
  for (const YieldLocusSetting& s : yieldlocus_settings())
    if (s.protocol) c->add_option(s.flag, t.*s.protocol, flag_help(s))->capture_default_str();
}

void add_yieldlocus_simulate_options(CLI::App* c, YieldLocusSimulateOptions& o) {
  add_run_options(c, o.run);  // the run parameters' flags, --material and --shear-rate
  for (const YieldLocusSetting& s : yieldlocus_settings()) {
    const std::string help = flag_help(s);
    if (s.real) {
      CLI::Option* opt = c->add_option(s.flag, *s.real(o), help);
      if (!s.optional) opt->capture_default_str();
    } else if (s.integer) {
      c->add_option(s.flag, *s.integer(o), help)->capture_default_str();
    } else if (s.text) {
      c->add_option(s.flag, *s.text(o), help);
    } else if (s.on) {
      c->add_flag(s.flag, *s.on(o), help);
    }
  }
  c->add_flag("--json", o.json, "print JSON instead of the tester's table");
  c->add_option("--json-file", o.json_file,
                "write the JSON to this file instead (whole: written aside, then renamed)");
  c->add_option("--progress-file", o.progress_file,
                "keep the latest progress as JSON in this file (the server polls it)");
  c->add_flag("--quiet", o.quiet, "no progress on stderr");
}

YieldLocusSimulatePlan plan_yieldlocus_simulate(YieldLocusSimulateOptions& o) {
  // every setting in its range, named as the API names it (the flag beside it)
  for (const YieldLocusSetting& s : yieldlocus_settings()) {
    if (s.real && !(s.optional && *s.real(o) == 0)) check_in_range(s, *s.real(o));
    if (s.integer) check_in_range(s, *s.integer(o));
  }
  YieldLocusSimulatePlan plan;
  RunOptions& ro = o.run;
  ro.mode = "stress";
  const bool physical = !ro.material.empty();
  if (physical) {
    if (!(o.sigma_p_pa > 0))
      throw engine::ParamError("sigma_p_pa", "--material needs --sigma-p [Pa], > 0");
    ro.tau0_pa = o.sigma_p_pa;
  } else if (o.sigma_p_pa > 0 || !o.sigma_s_pa.empty()) {
    throw engine::ParamError("sigma_p_pa",
                             "--sigma-p and --sigma-s need --material (physical "
                             "units); give --tstar and --load-ratios instead");
  }
  finish_run_options(ro);
  engine::RunParams pre = ro.params;
  if (ro.params.threads > 1 && !ro.given("--threads")) pre.threads = 1;  // replicas in parallel
  std::vector<double> ratios;
  if (!o.sigma_s_pa.empty() && !o.load_ratios.empty())
    throw engine::ParamError("sigma_s_pa", "give --sigma-s or --load-ratios, not both");
  if (!o.sigma_s_pa.empty()) {
    for (double s : number_list(setting("sigma_s_pa"), o.sigma_s_pa))
      ratios.push_back(s / o.sigma_p_pa);
  } else if (!o.load_ratios.empty()) {
    ratios = number_list(setting("load_ratios"), o.load_ratios);
  } else {
    throw engine::ParamError("load_ratios", "give --sigma-s [Pa] or --load-ratios");
  }
  // The conditions simulated. A tester's (gamma ~ 3e-3 /s, kPa) give t* ~ 1e-7 and I ~ 1e-6,
  // ~1e9 steps per strain: the cost check refuses them. Below the rate-independent limit the
  // preshear runs inside it, its force coefficients kept at their Bond numbers
  // (engine/rate_independent_limit.hpp); each shear to failure follows at sigma_S / sigma_p of
  // its t*. --tstar-sim and --inertial-sim place it by hand instead.
  if (physical && !o.own_rate && !(o.tstar_sim > 0) && !(o.inertial_sim > 0)) {
    const engine::LimitMapping lm = engine::map_into_rate_independent_limit(pre);
    if (lm.mapped) plan.mapping_note = lm.why;
  }
  if (o.tstar_sim > 0) {
    if (!o.quiet && (ro.params.cohesion != "none" || ro.params.friction != "coulomb"))
      std::fprintf(stderr,
                   "yieldlocus: note: --tstar-sim keeps the contact coefficients as given "
                   "(relative to k_n d^n); a cohesion force or load-dependent friction is not "
                   "rescaled to the new t*\n");
    pre.tstar = o.tstar_sim;
  }
  if (o.inertial_sim > 0) pre.kstar = 1.0 / (o.inertial_sim * o.inertial_sim * pre.tstar);
  calibrate::SimulatedYieldLocusRequest& rq = plan.request;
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
  for (int k = 0; k < o.replicas; ++k) {
    engine::RunParams p = pre;
    p.seed = pre.seed + static_cast<std::uint64_t>(k);
    plan.runs.push_back(p);
    for (double r : ratios) {
      engine::RunParams s = p;
      s.tstar = r * pre.tstar;
      s.max_strain =
          o.test.failure_strain * std::max(1.0, o.test.failure_rate) + o.test.pause_strain;
      s.growth_strain = 0;
      plan.runs.push_back(s);
    }
  }
  engine::validate(pre);
  return plan;
}

void run_yieldlocus_simulate(YieldLocusSimulateOptions& o) {
  const YieldLocusSimulatePlan plan = plan_yieldlocus_simulate(o);
  if (!plan.mapping_note.empty() && !o.quiet)
    std::fprintf(stderr, "yieldlocus: preshear %s\n", plan.mapping_note.c_str());
  RunOptions& ro = o.run;
  const bool physical = !ro.material.empty();
  const calibrate::SimulatedYieldLocusRequest& rq = plan.request;
  const engine::RunParams& pre = rq.test.preshear;
  try {
    check_run_cost(plan.runs, ro.max_cpu_hours, o.quiet, "yieldlocus");
  } catch (const engine::ParamError& e) {
    if (e.field != "cost") throw;
    throw engine::ParamError("cost", std::string(e.what()) +
                                         ". A tester's conditions are simulated in the "
                                         "rate-independent limit unless --own-rate is given "
                                         "(docs/CALIBRATION.md)");
  }
  engine::RunHooks hooks;
  const bool tty = isatty(STDERR_FILENO);
  const bool say = !o.quiet;
  const std::string pf = o.progress_file;
  // the replicas' runs report from several threads (jobs > 1): one writer at a time, the file
  // at most twice a second, written whole and renamed so that a reader never sees half of it
  auto mu = std::make_shared<std::mutex>();
  const auto t0 = std::chrono::steady_clock::now();
  auto last = std::make_shared<double>(-1);
  const std::size_t runs_total = plan.runs.size();
  if (say || !pf.empty())
    hooks.progress = [=](const engine::Progress& pr) {
      std::lock_guard<std::mutex> l(*mu);
      if (say)
        std::fprintf(stderr, "%s%s strain %.2f/%.0f tau0 %.4g%s", tty ? "\r" : "", pr.phase.c_str(),
                     pr.strain, pr.max_strain, pr.tau0, tty ? "   " : "\n");
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (!pf.empty() && t - *last >= 0.5) {
        *last = t;
        const nlohmann::json j = {{"phase", pr.phase},           {"strain", pr.strain},
                                  {"max_strain", pr.max_strain}, {"tau0", pr.tau0},
                                  {"runs_total", runs_total},    {"elapsed_seconds", t}};
        write_whole(pf, j.dump());
      }
      return true;
    };
  const calibrate::SimulatedYieldLocus y = calibrate::simulate_yield_locus(rq, hooks);
  if (!o.quiet) std::fprintf(stderr, "\n");
  nlohmann::json j = calibrate::simulated_yield_locus_json(y, o.traces);
  j["simulated"] = {{"tstar", pre.tstar},
                    {"kstar", pre.kstar},
                    {"inertial_number", 1.0 / std::sqrt(pre.kstar * pre.tstar)},
                    {"failure_rate", o.test.failure_rate},
                    {"particles", pre.particles},
                    {"replicas", o.replicas},
                    {"first_seed", pre.seed},
                    // what reproduces it: the engine, the preshear's every parameter (seed the
                    // first replica's) and the protocol's stage-2 settings
                    {"engine_version", engine::engine_version()},
                    {"preshear", schema::canonical_params(pre)},
                    {"protocol",
                     {{"load_ratios", rq.test.load_ratios},
                      {"pause_strain", rq.test.pause_strain},
                      {"failure_strain", rq.test.failure_strain},
                      {"failure_block_strain", rq.test.failure_block_strain},
                      {"failure_min_blocks", rq.test.failure_min_blocks},
                      {"stress_relax_collisions", rq.test.stress_relax_collisions},
                      {"smoothing_strain", rq.test.smoothing_strain},
                      {"peak_search_strain", rq.test.peak_search_strain}}}};
  if (physical)
    j["material"] = {{"name", ro.resolved->name},
                     {"tstar", ro.params.tstar},
                     {"kstar", ro.params.kstar},
                     {"inertial_number", 1.0 / std::sqrt(ro.params.kstar * ro.params.tstar)}};
  if (!o.json_file.empty()) {
    // only a study that ran to its end leaves a result (the server reads it as done)
    if (y.ok && !write_whole(o.json_file, j.dump(2) + "\n"))
      throw std::runtime_error("yieldlocus: cannot write " + o.json_file);
  } else if (o.json) {
    std::cout << j.dump(2) << std::endl;
  } else {
    const std::string& u = y.stress_unit;
    std::printf(
        "yield locus by the shear-cell protocol (periodic cell: homogeneous shear, no "
        "shear zone)\n");
    std::printf(
        "simulated: t* %.3g, k* %.3g, I %.3g (shear to failure x%g), N %d, %d replicas "
        "from seed %llu\n",
        pre.tstar, pre.kstar, 1.0 / std::sqrt(pre.kstar * pre.tstar), o.test.failure_rate,
        pre.particles, o.replicas, static_cast<unsigned long long>(pre.seed));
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

// ---- the API's view of the same settings (server/yield_loci.cpp) ----------------------------

// Each value in --flag=value form: a negative number is then a value, never taken for a flag.
std::vector<std::string> yieldlocus_simulate_flags(const nlohmann::json& simulate) {
  if (!simulate.is_object())
    throw engine::ParamError("simulate", "simulate must be an object of settings");
  std::vector<std::string> flags;
  for (auto it = simulate.begin(); it != simulate.end(); ++it) {
    const std::string& k = it.key();
    const nlohmann::json& v = it.value();
    auto wrong = [&](const std::string& want) {
      return engine::ParamError(k, k + " must be " + want + ", got " + v.dump());
    };
    const YieldLocusSetting* s = nullptr;
    for (const YieldLocusSetting& x : yieldlocus_settings())
      if (x.name == k) s = &x;
    if (s) {
      switch (s->kind) {
        case Kind::real:  // an optional one given is in its range too (0 is not "unset")
          if (!v.is_number()) throw wrong("a number in " + setting_range_text(*s));
          check_in_range(*s, v.get<double>());
          flags.push_back(s->flag + "=" + exact(v.get<double>()));
          break;
        case Kind::integer:
          if (!v.is_number_integer()) throw wrong("an integer in " + setting_range_text(*s));
          check_in_range(*s, static_cast<double>(v.get<long long>()));
          flags.push_back(s->flag + "=" + std::to_string(v.get<long long>()));
          break;
        case Kind::list: {
          if (!v.is_array() || v.empty())
            throw wrong("a non-empty array of numbers each in " + setting_range_text(*s));
          std::string text;
          for (const nlohmann::json& x : v) {
            if (!x.is_number())
              throw wrong("a non-empty array of numbers each in " + setting_range_text(*s));
            check_in_range(*s, x.get<double>());
            text += (text.empty() ? "" : ",") + exact(x.get<double>());
          }
          flags.push_back(s->flag + "=" + text);
          break;
        }
        case Kind::flag:
          if (!v.is_boolean()) throw wrong("true or false");
          if (v.get<bool>()) flags.push_back(s->flag);
          break;
        case Kind::name:
          if (!v.is_string() || std::find(s->choices.begin(), s->choices.end(),
                                          v.get<std::string>()) == s->choices.end())
            throw wrong(setting_range_text(*s));
          flags.push_back(s->flag + "=" + v.get<std::string>());
          break;
      }
      continue;
    }
    const engine::ParamSpec* p = engine::find_param(k);
    if (!p || !yieldlocus_takes_run_param(*p))
      throw engine::ParamError(k, "unknown field '" + k +
                                      "': not a setting of the simulated test nor a run "
                                      "parameter it takes (the OpenAPI document lists them)");
    switch (p->kind) {
      case engine::ParamKind::real:
        if (!v.is_number()) throw wrong("a number in " + engine::range_text(*p));
        flags.push_back(engine::flag_of(*p) + "=" + exact(v.get<double>()));
        break;
      case engine::ParamKind::integer:
        if (!v.is_number_integer()) throw wrong("an integer in " + engine::range_text(*p));
        flags.push_back(engine::flag_of(*p) + "=" + std::to_string(v.get<long long>()));
        break;
      case engine::ParamKind::seed:
        if (!v.is_number_unsigned()) throw wrong("an integer >= 0");
        flags.push_back(engine::flag_of(*p) + "=" + std::to_string(v.get<std::uint64_t>()));
        break;
      case engine::ParamKind::choice:
      case engine::ParamKind::mode:
        if (!v.is_string()) throw wrong(engine::range_text(*p));
        flags.push_back(engine::flag_of(*p) + "=" + v.get<std::string>());
        break;
    }
  }
  return flags;
}

std::string api_field(const std::string& field) {
  for (const YieldLocusSetting& s : yieldlocus_settings())
    if (s.flag == "--" + field) return s.name;
  for (const engine::ParamSpec& p : engine::param_table())
    if (engine::flag_of(p) == "--" + field) return p.name;
  return field;
}

YieldLocusSimulatePlan plan_from_flags(const std::vector<std::string>& flags) {
  CLI::App app;
  YieldLocusSimulateOptions o;
  add_yieldlocus_simulate_options(&app, o);
  std::vector<std::string> args(flags.rbegin(), flags.rend());  // CLI11 takes them reversed
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    throw engine::ParamError("simulate", e.what());
  }
  o.quiet = true;
  return plan_yieldlocus_simulate(o);  // while app lives: RunOptions::given asks it
}

nlohmann::json yieldlocus_settings_openapi() {
  nlohmann::json props = nlohmann::json::object();
  const YieldLocusSimulateOptions defaults;
  for (const YieldLocusSetting& s : yieldlocus_settings()) {
    nlohmann::json p;
    nlohmann::json bounds;
    if (s.kind == Kind::real || s.kind == Kind::integer || s.kind == Kind::list) {
      auto bound = [&s](double v) {
        return s.kind == Kind::integer ? nlohmann::json(static_cast<long long>(v))
                                       : nlohmann::json(v);
      };
      bounds["type"] = s.kind == Kind::integer ? "integer" : "number";
      bounds["minimum"] = bound(s.lo);
      if (s.lo_open) bounds["exclusiveMinimum"] = true;  // OpenAPI 3.0's open ends
      if (std::isfinite(s.hi)) {
        bounds["maximum"] = bound(s.hi);
        if (s.hi_open) bounds["exclusiveMaximum"] = true;
      }
    }
    if (s.kind == Kind::list) {
      p = {{"type", "array"}, {"items", bounds}, {"minItems", 1}};
    } else if (s.kind == Kind::flag) {
      p = {{"type", "boolean"}, {"default", false}};
    } else if (s.kind == Kind::name) {
      p = {{"type", "string"}, {"enum", s.choices}};
    } else {
      p = bounds;
    }
    YieldLocusSimulateOptions d = defaults;
    if (!s.optional && s.real) p["default"] = *s.real(d);
    if (!s.optional && s.integer) p["default"] = *s.integer(d);
    p["description"] = s.help + (s.unit != "1" ? " [" + s.unit + "]" : "");
    p["x-unit"] = s.unit;
    p["x-flag"] = s.flag;
    props[s.name] = p;
  }
  return props;
}

}  // namespace regimemap::cli
