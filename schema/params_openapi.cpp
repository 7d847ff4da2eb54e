// The OpenAPI schema of run parameters, produced from the parameter table so the document the
// server serves cannot drift from what it accepts.
#include <cmath>
#include <variant>

#include "engine/param_table.hpp"
#include "schema/canonical.hpp"

namespace regimemap::schema {

using nlohmann::json;

namespace {

json property(const engine::ParamSpec& s) {
  json p;
  std::string d = s.help;
  if (s.unit != "1") d += " [" + s.unit + "]";
  switch (s.kind) {
    case engine::ParamKind::real:
      p["type"] = "number";
      break;
    case engine::ParamKind::integer:
    case engine::ParamKind::seed:
      p["type"] = "integer";
      break;
    case engine::ParamKind::choice:
    case engine::ParamKind::mode:
      p["type"] = "string";
      p["enum"] = s.choices;
      break;
  }
  if (s.kind != engine::ParamKind::choice && s.kind != engine::ParamKind::mode) {
    // integers get integer bounds, so a generated client sees 50, not 50.0
    auto bound = [&s](double v) {
      return s.kind == engine::ParamKind::real ? json(v) : json(static_cast<long long>(v));
    };
    // OpenAPI 3.0 (the document's version): an open end is the bound plus a true flag
    p["minimum"] = bound(s.lo);
    if (s.lo_open) p["exclusiveMinimum"] = true;
    if (s.kind == engine::ParamKind::seed) {
      p["maximum"] = 9223372036854775807LL;  // 2^63 - 1, the largest JSON integer accepted
    } else if (s.hi_of) {
      d += "; at most " + s.hi_text;  // a bound that depends on other parameters
    } else if (std::isfinite(s.hi)) {
      p["maximum"] = bound(s.hi);
      if (s.hi_open) p["exclusiveMaximum"] = true;
    }
  }
  const engine::RunParams defaults;
  const engine::ParamValue dv = engine::value_as_given(s, defaults);
  if (!s.default_rule.empty() && std::holds_alternative<std::string>(dv) &&
      std::get<std::string>(dv).empty())
    d += "; default: " + s.default_rule;
  else if (!s.required)
    p["default"] = param_value_json(dv);
  if (!s.reason.empty()) d += " (" + s.reason + ")";
  if (s.mode != engine::ParamMode::any)
    d += std::string("; ") + (s.mode == engine::ParamMode::volume ? "volume" : "stress") +
         " mode only, refused in the other (" + s.unused_note + ")";
  if (s.required) d += "; required";
  p["description"] = d;
  p["x-unit"] = s.unit;
  p["x-owner"] = s.owner;
  p["x-in-run-key"] = s.in_key;
  return p;
}

}  // namespace

json run_params_openapi() {
  json props = json::object();
  for (const engine::ParamSpec& s : engine::param_table())
    if (s.in_requests) props[s.name] = property(s);
  return {{"type", "object"},
          {"additionalProperties", false},
          {"description",
           "Run parameters in simulation units (d = rho = gamma = 1); unknown fields, and the "
           "other mode's fields, are refused with 400 naming the field. Generated from the "
           "engine's parameter table (engine/param_table.cpp): the same rows give the CLI flags "
           "(regimemap point --help) and the HDF5 /parameters attributes. x-owner: the contact "
           "slot or sub-model that declares the parameter; x-in-run-key: whether it enters the "
           "canonical parameters and so the run key."},
          {"properties", props}};
}

}  // namespace regimemap::schema
