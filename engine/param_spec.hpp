// The description of one run parameter: its name, type, unit, default (RunParams{}), allowed
// range and why, help text, whether it enters the run key, and which sub-model owns it. The
// table of them (engine/param_table.hpp) is the one place a parameter is described; validation,
// canonical JSON and run keys, request parsing, CLI flags, HDF5 attributes and the OpenAPI
// schema are all produced from it.
#pragma once
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "engine/params.hpp"

namespace regimemap::engine {

enum class ParamKind { real, integer, seed, choice, mode };
enum class ParamMode { any, volume, stress };  // the control mode a parameter is used in

// A sub-model's own coefficient has no RunParams field: it lives in RunParams::coefficients under
// its table name, so a new sub-model declares its coefficients in its own header and nothing else.
struct StoredCoefficient {};
using ParamField = std::variant<double RunParams::*, int RunParams::*, std::uint64_t RunParams::*,
                                std::string RunParams::*, Mode RunParams::*, StoredCoefficient>;
// A parameter's value: real, integer, seed, or a name (choice, mode).
using ParamValue = std::variant<double, long long, std::uint64_t, std::string>;

struct ParamSpec {
  std::string name;  // JSON key and HDF5 attribute; the CLI flag is --name with '-' for '_'
  ParamKind kind = ParamKind::real;
  ParamField field;
  std::string unit = "1";  // scaling in simulation units (d = rho = gamma = 1); "1": a pure number
  // a stored coefficient's default (a field's default is RunParams{}'s); its unit says how it
  // becomes simulation units: "1" and "d" as it is, "k_n d^n" times k_n (to_simulation_units)
  double default_value = 0;
  std::string owner = "run";  // "run", "numerics", "execution", a slot ("friction") or a
                              // sub-model ("friction load_dependent")
  std::string help;
  // numbers: [lo, hi] with open ends as flagged; hi_of replaces hi where the bound depends on
  // other parameters (hi_text says it in words for documents that have no run to evaluate)
  double lo = 0, hi = INFINITY;
  bool lo_open = false, hi_open = false;
  std::function<double(const RunParams&)> hi_of;
  std::string hi_text;
  std::string reason;  // why the range is what it is
  // names
  std::vector<std::string> choices;
  std::string default_rule;  // how an empty default resolves ("linear for n = 1, else tsuji")
  // the value that enters the canonical parameters, where it is not the field as given
  // (a resolved default, the exponent a law implies)
  std::function<ParamValue(const RunParams&)> canonical;
  bool in_key = true;               // in the canonical parameters and so the run key
  ParamMode mode = ParamMode::any;  // other mode: refused in requests, left out of the key
  std::string unused_note;          // why it is refused in the other mode
  bool required = false;            // requests must give it (in its mode)
  bool in_requests = true;          // accepted by request bodies (not: worker-side settings)
  std::function<bool(const RunParams&)> checked_if;  // the range applies only when this holds

  // Fluent set-up, so a table row reads as one sentence.
  ParamSpec& range(double l, bool l_open, double h, bool h_open) {
    lo = l, lo_open = l_open, hi = h, hi_open = h_open;
    return *this;
  }
  ParamSpec& upper(std::function<double(const RunParams&)> f, std::string text) {
    hi_of = std::move(f), hi_text = std::move(text);
    return *this;
  }
  ParamSpec& why(std::string r) {
    reason = std::move(r);
    return *this;
  }
  ParamSpec& unit_of(std::string u) {
    unit = std::move(u);
    return *this;
  }
  ParamSpec& owned_by(std::string o) {
    owner = std::move(o);
    return *this;
  }
  ParamSpec& only_in(ParamMode m, std::string note) {
    mode = m, unused_note = std::move(note);
    return *this;
  }
  ParamSpec& must_give() {
    required = true;
    return *this;
  }
  ParamSpec& not_in_key() {
    in_key = false;
    return *this;
  }
  ParamSpec& resolves(std::function<ParamValue(const RunParams&)> f, std::string rule = {}) {
    canonical = std::move(f), default_rule = std::move(rule);
    return *this;
  }
  ParamSpec& when(std::function<bool(const RunParams&)> f) {
    checked_if = std::move(f);
    return *this;
  }
};

inline ParamSpec real_param(std::string name, double RunParams::*f, std::string help) {
  ParamSpec s;
  s.name = std::move(name), s.kind = ParamKind::real, s.field = f, s.help = std::move(help);
  return s;
}
// A sub-model's coefficient, stored by name (RunParams::coefficient), with its default.
inline ParamSpec coefficient_param(std::string name, double default_value, std::string help) {
  ParamSpec s;
  s.name = std::move(name), s.kind = ParamKind::real, s.field = StoredCoefficient{};
  s.default_value = default_value, s.help = std::move(help);
  return s;
}
inline ParamSpec integer_param(std::string name, int RunParams::*f, std::string help) {
  ParamSpec s;
  s.name = std::move(name), s.kind = ParamKind::integer, s.field = f, s.help = std::move(help);
  return s;
}
inline ParamSpec choice_param(std::string name, std::string RunParams::*f,
                              std::vector<std::string> choices, std::string help) {
  ParamSpec s;
  s.name = std::move(name), s.kind = ParamKind::choice, s.field = f, s.help = std::move(help);
  s.choices = std::move(choices);
  return s;
}

}  // namespace regimemap::engine
