#include "schema/canonical.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <type_traits>
#include <variant>

#include "engine/param_table.hpp"

namespace regimemap::schema {

using engine::ParamError;
using engine::RunParams;
using nlohmann::json;

json param_value_json(const engine::ParamValue& v) {
  return std::visit(
      [](const auto& x) {
        // -0.0 is 0: one run, one key (its JSON would be "-0.0")
        if constexpr (std::is_same_v<std::decay_t<decltype(x)>, double>)
          return json(x == 0 ? 0.0 : x);
        else
          return json(x);
      },
      v);
}

json canonical_params(const RunParams& p) {
  json j = json::object();
  for (const engine::ParamSpec& s : engine::param_table())
    if (s.in_key && engine::used_in_mode(s, p.mode))
      j[s.name] = param_value_json(engine::canonical_value(s, p));
  return j;
}

std::string canonical_params_string(const RunParams& p) {
  return canonical_params(p).dump();
}

std::string sha256_hex(const std::string& data) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(data.data(), data.size(), md, &len, EVP_sha256(), nullptr);
  std::string hex;
  char b[3];
  for (unsigned i = 0; i < len; ++i) {
    std::snprintf(b, sizeof b, "%02x", md[i]);
    hex += b;
  }
  return hex;
}

std::string run_key(const RunParams& p, const std::string& engine_version) {
  return sha256_hex(canonical_params_string(p) + "\n" + engine_version);
}

namespace {

double get_number(const json& j, const char* field) {
  const json& v = j.at(field);
  if (!v.is_number())
    throw ParamError(field, std::string(field) + " must be a number, got " + v.dump());
  return v.get<double>();
}
std::string get_string(const json& j, const char* field) {
  const json& v = j.at(field);
  if (!v.is_string())
    throw ParamError(field, std::string(field) + " must be a string, got " + v.dump());
  return v.get<std::string>();
}
long long get_integer(const json& j, const char* field) {
  const json& v = j.at(field);
  // reject before converting: a double beyond 2^53 (or 1e30) has no exact integer value
  if (v.is_number_float() && !(std::abs(v.get<double>()) < 9.0e15))
    throw ParamError(field, std::string(field) + " must be an integer below 9e15, got " + v.dump());
  if (!v.is_number_integer() && !(v.is_number() && v.get<double>() == std::floor(v.get<double>())))
    throw ParamError(field, std::string(field) + " must be an integer, got " + v.dump());
  return v.get<long long>();
}

}  // namespace

const std::set<std::string>& run_param_fields() {
  static const std::set<std::string> fields = [] {
    std::set<std::string> f;
    for (const engine::ParamSpec& s : engine::param_table())
      if (s.in_requests) f.insert(s.name);
    return f;
  }();
  return fields;
}

namespace {

// One field of a request body into p, typed by its table row. Integers are range-checked
// before they are narrowed, with the message validate() would give.
void read_field(const engine::ParamSpec& s, const json& j, RunParams& p) {
  const char* f = s.name.c_str();
  switch (s.kind) {
    case engine::ParamKind::real:
      // a field that is not a number at all is told its range too, as an out-of-range one is
      if (!j.at(f).is_number())
        throw ParamError(s.name, s.name + " must be a number in " + engine::range_text(s) +
                                     ", got " + j.at(f).dump());
      engine::assign(s, p, get_number(j, f));
      return;
    case engine::ParamKind::choice:
      engine::assign(s, p, get_string(j, f));
      return;
    case engine::ParamKind::mode:
      p.mode = engine::mode_named(get_string(j, f));  // a Mode holds no bad name
      return;
    case engine::ParamKind::integer:
    case engine::ParamKind::seed: {
      if (!j.at(f).is_number())  // "abc" for N: the range, not only the type
        throw ParamError(s.name, s.name + " must be an integer in " + engine::range_text(s) +
                                     ", got " + j.at(f).dump());
      const long long v = get_integer(j, f);
      if (v < s.lo || (s.hi_open ? v >= s.hi : v > s.hi))
        throw ParamError(
            s.name, s.name + " must be in " + engine::range_text(s) + ", got " + std::to_string(v));
      engine::assign(s, p, v);
      return;
    }
  }
}

}  // namespace

RunParams params_from_json(const json& j) {
  if (!j.is_object()) throw ParamError("body", "request body must be a JSON object");
  const std::set<std::string>& known = run_param_fields();
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known.count(it.key())) throw ParamError(it.key(), "unknown field '" + it.key() + "'");
  RunParams p;
  const engine::ParamSpec& mode = *engine::find_param("mode");
  if (j.contains("mode")) read_field(mode, j, p);  // first: the mode decides which fields belong
  const char* mode_name = p.mode == engine::Mode::volume ? "volume" : "stress";
  // what the mode needs is said first (a stress request that still carries nu lacks tstar)
  for (const engine::ParamSpec& s : engine::param_table())
    if (s.in_requests && s.required && engine::used_in_mode(s, p.mode) && !j.contains(s.name))
      throw ParamError(s.name, s.name + " is required" +
                                   (s.mode == engine::ParamMode::any
                                        ? std::string()
                                        : std::string(" in ") + mode_name + " mode") +
                                   ", range " + engine::range_text(s));
  for (const engine::ParamSpec& s : engine::param_table()) {
    if (!s.in_requests || s.kind == engine::ParamKind::mode || !j.contains(s.name)) continue;
    // the other mode's field would be silently ignored (it is not in this mode's run key)
    if (!engine::used_in_mode(s, p.mode))
      throw ParamError(s.name, s.name + " is not used in " + mode_name + " mode: " + s.unused_note);
    read_field(s, j, p);
  }
  engine::validate(p);
  return p;
}

}  // namespace regimemap::schema
