// Flags shared by every subcommand that describes a run (point, map, classify, rheology).
#pragma once
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "engine/param_table.hpp"
#include "engine/params.hpp"
#include "engine/run_cost.hpp"
#include "engine/units.hpp"

namespace regimemap::cli {

struct RunOptions {
  engine::RunParams params;
  std::string mode = "volume";
  // physical units in: a material preset and a shear rate [1/s] (and tau0 [Pa] in stress mode)
  std::string material;
  std::string shear_rate;  // one value (point) or, for map, min:max:count
  double tau0_pa = 0;
  double max_cpu_hours = engine::kDefaultMaxRunCpuHours;  // one run's estimated cost at most
  std::optional<engine::Material> resolved;  // set by finish_run_options when --material given
  CLI::App* app = nullptr;                   // the subcommand, to ask which flags were given
  bool given(const char* flag) const {
    const CLI::Option* o = app ? app->get_option_no_throw(flag) : nullptr;
    return o && o->count() > 0;
  }
};

// "solid fraction, (0, 0.74), volume mode" from the parameter's table row.
inline std::string flag_help(const engine::ParamSpec& s) {
  std::string h = s.help;
  if (s.unit != "1") h += " [" + s.unit + "]";
  h += ", " + engine::range_text(s);
  if (!s.default_rule.empty() && s.kind == engine::ParamKind::choice)
    h += " (default: " + s.default_rule + ")";
  if (s.mode == engine::ParamMode::volume) h += "; volume mode";
  if (s.mode == engine::ParamMode::stress) h += "; stress mode";
  return h;
}

// One flag per row of the parameter table (--name with '-' for '_'), bound to its RunParams
// field, plus the physical-unit inputs. Ranges are checked by engine::validate, which names the
// parameter, after parsing.
inline void add_run_options(CLI::App* c, RunOptions& o) {
  auto& p = o.params;
  o.app = c;
  p.threads = 2;  // the CLI's own default: two threads per run
  for (const engine::ParamSpec& s : engine::param_table()) {
    CLI::Option* opt = nullptr;
    std::visit(
        [&](auto field) {
          if constexpr (std::is_same_v<decltype(field), engine::StoredCoefficient>) {
            // bound to its entry in the store (a map's entries stay where they are)
            double& v = p.coefficients[s.name] = s.default_value;
            opt = c->add_option(engine::flag_of(s), v, flag_help(s))->capture_default_str();
          } else {
            using T = std::decay_t<decltype(p.*field)>;
            if constexpr (std::is_same_v<T, engine::Mode>)
              opt = c->add_option(engine::flag_of(s), o.mode, flag_help(s));
            else
              opt = c->add_option(engine::flag_of(s), p.*field, flag_help(s));
            if constexpr (std::is_same_v<T, std::string>) {
              if (!(p.*field).empty()) opt->capture_default_str();
            } else {
              opt->capture_default_str();
            }
          }
        },
        s.field);
  }
  c->add_option("--material", o.material,
                "material preset (physical units; sets law, exponent, mu, eps unless given): " +
                    engine::material_preset_names());
  c->add_option("--shear-rate", o.shear_rate, "shear rate [1/s] with --material: gives k*");
  c->add_option("--tau0", o.tau0_pa, "applied normal stress [Pa] with --material (stress mode)");
  c->add_option("--max-cpu-hours", o.max_cpu_hours,
                "refuse (exit 2) a run whose estimated cost, up to its strain limit at this "
                "build's measured speed, is over this many CPU-hours")
      ->capture_default_str()
      ->check(CLI::Range(1e-6, 1e12));
}

// The estimated cost of a command's runs (each at most: up to its strain limit) on stderr
// unless quiet; a run over max_cpu_hours, or one no limit lets start, is refused before
// anything runs: ParamError naming cost (exit 2), with the estimate, the limit, the way out.
inline void check_run_cost(const std::vector<engine::RunParams>& runs, double max_cpu_hours,
                           bool quiet, const char* command) {
  engine::RunCostEstimator estimate;
  engine::RunCost dearest, total;
  for (const engine::RunParams& p : runs) {
    const engine::RunCost c = estimate(p);
    total.steps += c.steps;
    total.particle_steps += c.particle_steps;
    total.cpu_hours += c.cpu_hours;
    if (!(c.cpu_hours <= dearest.cpu_hours)) dearest = c;
  }
  engine::check_step_count(dearest);
  char limit[32];
  std::snprintf(limit, sizeof limit, "%g", max_cpu_hours);
  if (!(dearest.cpu_hours <= max_cpu_hours))
    throw engine::ParamError(
        "cost", "a run needs an estimated " + engine::cost_text(dearest) +
                    ", over --max-cpu-hours " + limit +
                    ". Give fewer --particles or a lower --max-strain, a higher --max-cpu-hours "
                    "if you mean it, or, for stiff particles, the rate-independent limit: a "
                    "smaller --kstar where the flow is already quasistatic gives the same scaled "
                    "stresses (docs/REGIMES.md, \"Stiff particles\")");
  if (!quiet) {  // (a refusal is one line: the error, which has the estimate)
    if (runs.size() == 1)
      std::fprintf(stderr, "%s: estimated cost at most %s\n", command,
                   engine::cost_text(dearest).c_str());
    else
      std::fprintf(stderr,
                   "%s: estimated cost of %zu runs at most %.3g particle-steps, %.3g CPU-hours "
                   "(the dearest run %.3g; at %g ns per particle-step)\n",
                   command, runs.size(), total.particle_steps, total.cpu_hours, dearest.cpu_hours,
                   engine::kNsPerParticleStep);
  }
}

// A number as the user typed it; trailing spaces allowed, nothing else.
inline double parse_number(const std::string& field, const std::string& text) {
  std::size_t pos = 0;
  double v = 0;
  try {
    v = std::stod(text, &pos);
  } catch (const std::exception&) {
    pos = 0;
  }
  while (pos < text.size() && text[pos] == ' ') ++pos;
  if (text.empty() || pos != text.size() || !std::isfinite(v))
    throw engine::ParamError(field, field + ": '" + text + "' is not a number");
  return v;
}

inline double parse_positive(const std::string& field, const std::string& text) {
  const double v = parse_number(field, text);
  if (!(v > 0))
    throw engine::ParamError(field, field + " must be a number > 0, got '" + text + "'");
  return v;
}

// Turns the mode string into params.mode and applies --material/--shear-rate/--tau0; run after
// parsing. With a material, k* (and t*) come from the physical values; explicitly given --mu,
// --eps, --law, --exponent override the preset. A shear-rate range (map) leaves k* to the caller.
inline void finish_run_options(RunOptions& o) {
  auto& p = o.params;
  p.mode = engine::mode_named(o.mode);
  const bool given_rate = !o.shear_rate.empty();
  if (o.material.empty()) {
    if (given_rate || o.tau0_pa != 0)
      throw engine::ParamError(given_rate ? "shear-rate" : "tau0",
                               std::string(given_rate ? "--shear-rate" : "--tau0") +
                                   " needs --material (physical units)");
    return;
  }
  auto m = engine::material_preset(o.material);
  if (!m)
    throw engine::ParamError("material", "material must be one of " +
                                             engine::material_preset_names() + "; got '" +
                                             o.material + "'");
  if (o.given("--mu")) m->mu = p.mu;
  if (o.given("--eps")) m->eps = p.eps;
  if (o.given("--exponent")) m->exponent = p.exponent;
  m->polydispersity = p.polydispersity;  // presets say nothing of the sample's size spread
  if (o.given("--kstar"))
    throw engine::ParamError("kstar", "give --kstar or --material with --shear-rate, not both");
  if (!given_rate)
    throw engine::ParamError("shear-rate", "--material needs --shear-rate [1/s], > 0");
  o.resolved = m;
  const std::string law = p.law;
  const bool is_range = o.shear_rate.find(':') != std::string::npos;
  const double g = is_range ? 1.0 : parse_positive("shear-rate", o.shear_rate);
  engine::apply_material(p, *m, g);
  if (o.given("--law")) p.law = law;
  if (p.mode == engine::Mode::stress) {
    if (o.given("--tstar"))
      throw engine::ParamError("tstar", "give --tstar or --material with --tau0 [Pa], not both");
    if (!(o.tau0_pa > 0))
      throw engine::ParamError("tau0", "stress mode with --material needs --tau0 [Pa], > 0");
    p.tstar = engine::tstar_of(*m, o.tau0_pa);
  }
}

}  // namespace regimemap::cli
