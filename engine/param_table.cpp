#include "engine/param_table.hpp"

#include <algorithm>
#include <limits>
#include <sstream>

#include "engine/contact/registry.hpp"

namespace regimemap::engine {

namespace contact {

std::vector<ParamSpec> contact_params() {
  auto names = [](auto models) { return decltype(models)::names(); };
  std::vector<ParamSpec> rows;
  auto add = [&rows](std::vector<ParamSpec> more) {
    for (ParamSpec& r : more) rows.push_back(std::move(r));
  };
  rows.push_back(choice_param("law", &RunParams::law, names(NormalModels{}),
                              "normal contact law F_n = k_n delta^n")
                     .owned_by("normal"));
  add(NormalModels::coefficients("normal"));
  rows.push_back(choice_param("damping", &RunParams::damping, names(DampingModels{}),
                              "normal dashpot, its coefficient set by eps")
                     .owned_by("damping")
                     .resolves([](const RunParams& p) { return damping_name(p); },
                               "linear for n = 1, tsuji otherwise"));
  add(DampingModels::coefficients("damping"));
  rows.push_back(choice_param("tangential", &RunParams::tangential, names(TangentialModels{}),
                              "tangential spring with history")
                     .owned_by("tangential")
                     .resolves([](const RunParams& p) { return tangential_name(p); },
                               "linear_history for n = 1, mindlin otherwise"));
  rows.push_back(
      real_param("kt_ratio", &RunParams::kt_ratio, "kappa: tangential / normal (secant) stiffness")
          .owned_by("tangential")
          .range(0, true, 10, false)
          .why("elastic spheres have 2/3 to 1 (Mindlin); 10 is far beyond any solid"));
  add(TangentialModels::coefficients("tangential"));
  rows.push_back(choice_param("torque_arm", &RunParams::torque_arm, {"contact_point", "radius"},
                              "lever arm of the tangential force about each centre: "
                              "contact_point (R - delta/2, LAMMPS pair granular) or radius "
                              "(R, LAMMPS gran/hooke/history); docs/PEER.md")
                     .owned_by("tangential"));
  rows.push_back(choice_param("friction", &RunParams::friction, names(FrictionModels{}),
                              "slider limit of the tangential force: coulomb (mu fixed) or "
                              "load_dependent (mu (F_n/F_ref)^(alpha-1))")
                     .owned_by("friction"));
  rows.push_back(choice_param("coulomb_cap", &RunParams::coulomb_cap, kCoulombCaps,
                              "load of the slider where the dashpot pulls (F_n < 0): abs, "
                              "mu |F_n| (LAMMPS); positive, mu max(F_n, 0); docs/PEER.md")
                     .owned_by("friction"));
  add(FrictionModels::coefficients("friction"));
  rows.push_back(choice_param("cohesion", &RunParams::cohesion, names(CohesionModels{}),
                              "adhesion: constant (a pull-off while surfaces touch) or capillary "
                              "(liquid bridges that outlive the contact up to their rupture gap)")
                     .owned_by("cohesion"));
  add(CohesionModels::coefficients("cohesion"));
  rows.push_back(
      choice_param("rolling", &RunParams::rolling, names(RollingModels{}), "rolling resistance")
          .owned_by("rolling"));
  add(RollingModels::coefficients("rolling"));
  return rows;
}

}  // namespace contact

namespace {

std::vector<ParamSpec> build_table() {
  std::vector<ParamSpec> t;
  ParamSpec mode;
  mode.name = "mode", mode.kind = ParamKind::mode, mode.field = &RunParams::mode;
  mode.choices = {"volume", "stress"};
  mode.help = "volume: solid fraction nu held; stress: normal stress t* held, nu measured";
  t.push_back(mode);
  t.push_back(real_param("nu", &RunParams::nu, "solid fraction")
                  .range(0, true, 0.74, true)
                  .why("0.74 is the densest packing of equal spheres")
                  .only_in(ParamMode::volume, "nu is measured there; give tstar")
                  .must_give());
  t.push_back(
      real_param("tstar", &RunParams::tstar, "applied normal stress tau0 d^(2-n) / k_n")
          .range(0, true, INFINITY, false)
          .upper(
              [](const RunParams& p) { return 1.15 * overlap_bound_force(p); },
              "1.15 overlap_mean_limit^n")
          .why("the mean overlap (pi t* / (Z nu))^(1/n), Z nu ~ 3.6, must stay inside "
               "overlap_mean_limit; 0.0575 for linear, 0.0129 for hertz at the default limit")
          .only_in(ParamMode::stress,
                   "nu is held there; give mode \"stress\" to hold the stress instead")
          .must_give());
  t.push_back(real_param("kstar", &RunParams::kstar,
                         "stiffness k_n / (rho d^(4-n) gamma^2); k_n in simulation units")
                  .range(0, true, 1e20, false)
                  .why("at 1e20 one unit of strain takes 2.7e9 steps for hertz and 3e11 for "
                       "linear; stiffer particles flow in the rate-independent limit, which a "
                       "smaller kstar reaches (docs/REGIMES.md)")
                  .must_give());
  t.push_back(real_param("mu", &RunParams::mu, "surface friction coefficient")
                  .owned_by("friction")
                  .range(0, false, INFINITY, true)
                  .must_give());
  t.push_back(real_param("eps", &RunParams::eps, "normal restitution coefficient")
                  .owned_by("damping")
                  .range(0, true, 1, false)
                  .why("a collision cannot return more energy than it had")
                  .must_give());
  for (ParamSpec& c : contact::contact_params()) t.push_back(std::move(c));
  t.push_back(integer_param("particles", &RunParams::particles, "number of spheres")
                  .range(50, false, 2000000, false)
                  .why("below 50 the periodic cell is smaller than the shear band structure; "
                       "2e6 bounds one run's memory"));
  t.push_back(real_param("polydispersity", &RunParams::polydispersity,
                         "half-width of the uniform diameter distribution")
                  .unit_of("d")
                  .range(0, false, 0.5, true)
                  .why("at 0.5 the smallest sphere has zero size"));
  {
    ParamSpec seed;
    seed.name = "seed", seed.kind = ParamKind::seed, seed.field = &RunParams::seed;
    seed.help = "random seed of the packing and of the start-up";
    seed.range(0, false, 9223372036854775808.0, true);
    seed.hi_text = "2^63";
    seed.reason = "stored as a signed 64-bit integer (JSON, SQLite)";
    t.push_back(seed);
  }
  t.push_back(real_param("target_se", &RunParams::target_se,
                         "relative standard error target of tau_yy and tau_xy")
                  .range(0, true, 1, true));
  t.push_back(
      real_param("target_se_nu", &RunParams::target_se_nu,
                 "absolute standard error target of nu (a run also needs no significant drift "
                 "of nu to converge)")
          .range(0, true, 0.1, false)
          .only_in(ParamMode::stress, "nu is held there, not measured"));
  t.push_back(real_param("max_strain", &RunParams::max_strain, "strain limit of the shear phase")
                  .range(0, true, 1e5, false));
  auto numerics = [&t](ParamSpec s) { t.push_back(s.owned_by("numerics")); };
  numerics(real_param("dt_fraction", &RunParams::dt_fraction, "time step / binary collision time")
               .range(0, true, 0.02, false)
               .why("at least 50 steps per collision keep the restitution error below 3%"));
  numerics(real_param("growth_strain", &RunParams::growth_strain,
                      "strain over which particles grow to full size at start-up")
               .range(0, false, 1e3, false));
  numerics(real_param("block_strain", &RunParams::block_strain, "batch-means block length (strain)")
               .range(0, true, 1e3, false));
  numerics(integer_param("min_blocks", &RunParams::min_blocks,
                         "steady-state blocks needed before convergence is judged")
               .range(4, false, 1000, false)
               .why("fewer than 4 blocks give no batch-means error"));
  numerics(
      real_param("skin", &RunParams::skin, "Verlet skin").unit_of("d").range(0, true, 1, false));
  numerics(real_param("overlap_mean_limit", &RunParams::overlap_mean_limit,
                      "a run fails when the mean overlap exceeds this")
               .unit_of("d")
               .range(0, true, 1, false));
  numerics(real_param("overlap_max_limit", &RunParams::overlap_max_limit,
                      "a run fails when the largest overlap exceeds this")
               .unit_of("d")
               .range(0, true, 1, false));
  t.push_back(integer_param("threads", &RunParams::threads,
                            "OpenMP threads (the trajectory depends on seed and threads; "
                            "results are statistically equivalent, so not in the run key; "
                            "the server's workers choose their own)")
                  .owned_by("execution")
                  .range(1, false, 1024, false)
                  .not_in_key());
  {
    ParamSpec sort = choice_param("spatial_sort", &RunParams::spatial_sort, {"auto", "on", "off"},
                                  "reorder particles by cell at each neighbour-list build: auto "
                                  "(from 1024 particles on), on, off; changes the floating-point "
                                  "trajectory, not the physics")
                         .owned_by("execution")
                         .not_in_key();
    sort.in_requests = false;  // a worker-side setting
    t.push_back(sort);
  }
  return t;
}

}  // namespace

const std::vector<ParamSpec>& param_table() {
  static const std::vector<ParamSpec> table = build_table();
  return table;
}

const ParamSpec* find_param(std::string_view name) {
  for (const ParamSpec& s : param_table())
    if (s.name == name) return &s;
  return nullptr;
}

std::string flag_of(const ParamSpec& s) {
  std::string f = "--" + s.name;
  for (char& c : f)
    if (c == '_') c = '-';
  return f;
}

bool coefficient_in_use(const ParamSpec& s, const RunParams& p) {
  if (!std::holds_alternative<StoredCoefficient>(s.field)) return false;
  const std::size_t space = s.owner.find(' ');
  if (space == std::string::npos) return false;
  const std::string slot = s.owner.substr(0, space), model = s.owner.substr(space + 1);
  if (slot == "normal") return p.law == model;
  if (slot == "damping") return damping_name(p) == model;
  if (slot == "tangential") return tangential_name(p) == model;
  if (slot == "friction") return p.friction == model;
  if (slot == "cohesion") return p.cohesion == model;
  if (slot == "rolling") return p.rolling == model;
  throw std::logic_error("coefficient_in_use: no slot '" + slot + "' (owner of " + s.name + ")");
}

bool used_in_mode(const ParamSpec& s, Mode m) {
  return s.mode == ParamMode::any || (s.mode == ParamMode::volume) == (m == Mode::volume);
}

ParamValue value_as_given(const ParamSpec& s, const RunParams& p) {
  return std::visit(
      [&](auto field) -> ParamValue {
        if constexpr (std::is_same_v<decltype(field), StoredCoefficient>) {
          return p.coefficient(s.name);
        } else {
          const auto& v = p.*field;
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, Mode>)
            return std::string(v == Mode::volume ? "volume" : "stress");
          else if constexpr (std::is_same_v<T, int>)
            return static_cast<long long>(v);
          else
            return v;
        }
      },
      s.field);
}

ParamValue canonical_value(const ParamSpec& s, const RunParams& p) {
  return s.canonical ? s.canonical(p) : value_as_given(s, p);
}

// A number of any of ParamValue's kinds as a double.
static double as_real(const ParamValue& v) {
  return std::holds_alternative<double>(v)      ? std::get<double>(v)
         : std::holds_alternative<long long>(v) ? static_cast<double>(std::get<long long>(v))
                                                : static_cast<double>(std::get<std::uint64_t>(v));
}

void assign(const ParamSpec& s, RunParams& p, const ParamValue& v) {
  std::visit(
      [&](auto field) {
        if constexpr (std::is_same_v<decltype(field), StoredCoefficient>) {
          p.coefficients[s.name] = as_real(v);
        } else {
          auto& dst = p.*field;
          using T = std::decay_t<decltype(dst)>;
          if constexpr (std::is_same_v<T, Mode>)
            dst = std::get<std::string>(v) == "stress" ? Mode::stress : Mode::volume;
          else if constexpr (std::is_same_v<T, std::string>)
            dst = std::get<std::string>(v);
          else if constexpr (std::is_same_v<T, double>)
            dst = as_real(v);
          else if constexpr (std::is_same_v<T, int>)
            dst = static_cast<int>(std::get<long long>(v));
          else
            dst = std::holds_alternative<std::uint64_t>(v)
                      ? std::get<std::uint64_t>(v)
                      : static_cast<std::uint64_t>(std::get<long long>(v));
        }
      },
      s.field);
}

double to_simulation_units(const ParamSpec& s, double value, double k_n) {
  if (s.unit == "1" || s.unit == "d" || s.unit == "d^3") return value;  // d = 1
  if (s.unit == "k_n d^n") return value * k_n;  // a force on the elastic scale
  throw std::logic_error("coefficient " + s.name + " has unit '" + s.unit +
                         "', which resolve_contact cannot turn into simulation units");
}

std::string format_number(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  if (v == std::floor(v) && std::abs(v) < 1e15) return std::to_string(static_cast<long long>(v));
  std::ostringstream o;
  o << v;
  return o.str();
}

Mode mode_named(const std::string& name) {
  const ParamSpec& s = *find_param("mode");
  if (std::find(s.choices.begin(), s.choices.end(), name) == s.choices.end())
    throw ParamError(s.name, s.name + " must be " + range_text(s) + ", got '" + name + "'");
  return name == "stress" ? Mode::stress : Mode::volume;
}

std::string range_text(const ParamSpec& s, const RunParams* p) {
  if (s.kind == ParamKind::choice || s.kind == ParamKind::mode) {
    std::string out = "one of ";
    for (std::size_t i = 0; i < s.choices.size(); ++i) out += (i ? ", " : "") + s.choices[i];
    return out;
  }
  std::string hi = s.hi_text;
  if (s.hi_of && p) hi = format_number(s.hi_of(*p));
  if (hi.empty()) hi = format_number(s.hi);
  return std::string(s.lo_open ? "(" : "[") + format_number(s.lo) + ", " + hi +
         (s.hi_open ? ")" : "]");
}

void check_param(const ParamSpec& s, const RunParams& p) {
  if (!used_in_mode(s, p.mode) || (s.checked_if && !s.checked_if(p))) return;
  const ParamValue v = value_as_given(s, p);
  auto fail = [&](const std::string& got) {
    throw ParamError(s.name, s.name + " must be " + (s.choices.empty() ? "in " : "") +
                                 range_text(s, &p) + ", got " + got +
                                 (s.reason.empty() ? "" : " (" + s.reason + ")"));
  };
  if (s.kind == ParamKind::choice || s.kind == ParamKind::mode) {
    const std::string& name = std::get<std::string>(v);
    if (name.empty() && s.canonical) return;  // resolved by its default rule
    for (const std::string& c : s.choices)
      if (c == name) return;
    fail("'" + name + "'");
  }
  const double x = as_real(v);
  const double hi = s.hi_of ? s.hi_of(p) : s.hi;
  const bool ok =
      std::isfinite(x) && (s.lo_open ? x > s.lo : x >= s.lo) && (s.hi_open ? x < hi : x <= hi);
  if (ok) return;
  if (std::holds_alternative<std::uint64_t>(v)) fail(std::to_string(std::get<std::uint64_t>(v)));
  if (std::holds_alternative<long long>(v)) fail(std::to_string(std::get<long long>(v)));
  fail(format_number(x));
}

}  // namespace regimemap::engine
