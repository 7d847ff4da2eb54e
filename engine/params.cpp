#include "engine/params.hpp"

#include <cmath>
#include <limits>
#include <variant>

#include "engine/contact/registry.hpp"
#include "engine/neighbor_list.hpp"
#include "engine/param_table.hpp"

namespace regimemap::engine {
contact::ContactSpec resolve_contact(const RunParams& p, double alpha) {
  contact::ContactSpec s;
  s.normal = p.law;
  s.exponent = law_exponent(p);
  s.damping = damping_name(p);
  s.tangential = tangential_name(p);
  s.friction = p.friction;
  s.coulomb_cap = p.coulomb_cap;
  s.k = p.kstar;
  s.alpha = alpha;
  s.kappa = p.kt_ratio;
  s.mu = p.mu;
  s.cohesion = p.cohesion;
  s.rolling = p.rolling;
  for (const ParamSpec& c : param_table())
    if (std::holds_alternative<StoredCoefficient>(c.field))
      s.coefficients[c.name] = to_simulation_units(c, p.coefficient(c.name), p.kstar);
  return s;
}

namespace {
const ParamSpec& stored_coefficient(std::string_view name) {
  const ParamSpec* s = find_param(name);
  if (!s || !std::holds_alternative<StoredCoefficient>(s->field))
    throw ParamError(std::string(name),
                     "no contact sub-model has a coefficient named '" + std::string(name) + "'");
  return *s;
}
}  // namespace

double RunParams::coefficient(std::string_view name) const {
  const auto it = coefficients.find(name);
  return it != coefficients.end() ? it->second : stored_coefficient(name).default_value;
}

void RunParams::set_coefficient(std::string_view name, double value) {
  coefficients[stored_coefficient(name).name] = value;
}

double law_exponent(const RunParams& p) {
  const double fixed = contact::NormalModels::fixed_exponent(p.law);
  return fixed > 0 ? fixed : p.exponent;
}

double overlap_bound_force(const RunParams& p) {
  const double n = law_exponent(p) > 0 ? law_exponent(p) : 1.0;
  return std::pow(p.overlap_mean_limit, n);
}

// The one place the default sub-models of a law are chosen: at n = 1 the Tsuji dashpot and the
// Mindlin spring reduce to the linear ones, so the linear names are the defaults there.
std::string damping_name(const RunParams& p) {
  if (!p.damping.empty()) return p.damping;
  return law_exponent(p) == 1.0 ? contact::DampingLinear::name : contact::DampingTsuji::name;
}
std::string tangential_name(const RunParams& p) {
  if (!p.tangential.empty()) return p.tangential;
  return law_exponent(p) == 1.0 ? contact::TangentialLinearHistory::name
                                : contact::TangentialMindlin::name;
}

void validate(const RunParams& p) {
  for (const ParamSpec& s : param_table()) check_param(s, p);
  // the sub-models' own checks (combinations such as Hertz with linear damping)
  contact::validate(resolve_contact(p, 0.0));
}

int spatial_sort_threshold(const std::string& spatial_sort) {
  if (spatial_sort == "on") return 0;
  if (spatial_sort == "off") return std::numeric_limits<int>::max();
  return NeighborList::kSortMinParticlesAuto;
}

}  // namespace regimemap::engine
