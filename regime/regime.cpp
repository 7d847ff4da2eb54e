#include "regime/regime.hpp"

namespace regimemap::regime {

namespace {
constexpr Regime kAll[] = {
    Regime::elastic_quasistatic,     Regime::elastic_inertial, Regime::inertial_collisional,
    Regime::inertial_noncollisional, Regime::uncertain,        Regime::failed};
}

const char* regime_name(Regime r) {
  switch (r) {
    case Regime::elastic_quasistatic:
      return "elastic_quasistatic";
    case Regime::elastic_inertial:
      return "elastic_inertial";
    case Regime::inertial_collisional:
      return "inertial_collisional";
    case Regime::inertial_noncollisional:
      return "inertial_noncollisional";
    case Regime::uncertain:
      return "uncertain";
    case Regime::failed:
      return "failed";
  }
  return "failed";
}

std::optional<Regime> regime_from_name(const std::string& name) {
  for (Regime r : kAll)
    if (name == regime_name(r)) return r;
  return std::nullopt;
}

const char* regime_family(Regime r) {
  return is_inertial(r) ? "inertial" : regime_name(r);
}

}  // namespace regimemap::regime
