#include "schema/canonical.hpp"

#include <openssl/evp.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

namespace regimemap::schema {

using engine::ParamError;
using engine::RunParams;
using nlohmann::json;

json canonical_params(const RunParams& p) {
  const double n = engine::law_exponent(p);
  const bool linear = n == 1.0;
  json j;
  j["mode"] = p.mode == engine::Mode::volume ? "volume" : "stress";
  if (p.mode == engine::Mode::volume)
    j["nu"] = p.nu;
  else
    j["tstar"] = p.tstar;
  // only stress mode stops on nu, so volume-mode keys do not depend on it
  if (p.mode == engine::Mode::stress) j["target_se_nu"] = p.target_se_nu;
  j["kstar"] = p.kstar;
  j["mu"] = p.mu;
  j["eps"] = p.eps;
  j["law"] = p.law;
  j["exponent"] = n;
  j["damping"] = !p.damping.empty() ? p.damping : (linear ? "linear" : "tsuji");
  j["tangential"] = !p.tangential.empty() ? p.tangential : (linear ? "linear_history" : "mindlin");
  j["friction"] = p.friction;
  j["coulomb_cap"] = p.coulomb_cap;
  j["torque_arm"] = p.torque_arm;
  j["friction_alpha"] = p.friction_alpha;
  j["friction_fref"] = p.friction_fref;
  j["cohesion"] = p.cohesion;
  j["cohesion_force"] = p.cohesion_force;
  j["rolling"] = p.rolling;
  j["rolling_mu"] = p.rolling_mu;
  j["kt_ratio"] = p.kt_ratio;
  j["particles"] = p.particles;
  j["polydispersity"] = p.polydispersity;
  j["seed"] = p.seed;
  j["target_se"] = p.target_se;
  j["max_strain"] = p.max_strain;
  j["dt_fraction"] = p.dt_fraction;
  j["growth_strain"] = p.growth_strain;
  j["block_strain"] = p.block_strain;
  j["min_blocks"] = p.min_blocks;
  j["skin"] = p.skin;
  j["overlap_mean_limit"] = p.overlap_mean_limit;
  j["overlap_max_limit"] = p.overlap_max_limit;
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
  static const std::set<std::string> fields = {"mode",
                                               "nu",
                                               "tstar",
                                               "kstar",
                                               "mu",
                                               "eps",
                                               "law",
                                               "exponent",
                                               "damping",
                                               "tangential",
                                               "friction",
                                               "coulomb_cap",
                                               "torque_arm",
                                               "friction_alpha",
                                               "friction_fref",
                                               "cohesion",
                                               "cohesion_force",
                                               "rolling",
                                               "rolling_mu",
                                               "kt_ratio",
                                               "particles",
                                               "polydispersity",
                                               "seed",
                                               "target_se",
                                               "target_se_nu",
                                               "max_strain",
                                               "dt_fraction",
                                               "growth_strain",
                                               "block_strain",
                                               "min_blocks",
                                               "skin",
                                               "overlap_mean_limit",
                                               "overlap_max_limit",
                                               "threads"};
  return fields;
}

RunParams params_from_json(const json& j) {
  if (!j.is_object()) throw ParamError("body", "request body must be a JSON object");
  const std::set<std::string>& known = run_param_fields();
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known.count(it.key())) throw ParamError(it.key(), "unknown field '" + it.key() + "'");
  RunParams p;
  const std::string mode = j.contains("mode") ? get_string(j, "mode") : "volume";
  if (mode == "volume") {
    p.mode = engine::Mode::volume;
    if (!j.contains("nu")) throw ParamError("nu", "nu is required in volume mode, range (0, 0.74)");
    // the other mode's fields would be silently ignored (they are not in the run key)
    if (j.contains("tstar"))
      throw ParamError("tstar",
                       "tstar is not used in volume mode (nu is held); give mode \"stress\" to "
                       "hold the stress");
    if (j.contains("target_se_nu"))
      throw ParamError("target_se_nu",
                       "target_se_nu is not used in volume mode: nu is held, not measured");
  } else if (mode == "stress") {
    p.mode = engine::Mode::stress;
    if (!j.contains("tstar"))
      throw ParamError("tstar", "tstar is required in stress mode, range (0, 0.05]");
    if (j.contains("nu"))
      throw ParamError("nu", "nu is not used in stress mode: it is measured; give tstar");
  } else {
    throw ParamError("mode", "mode must be volume or stress, got '" + mode + "'");
  }
  for (const char* f : {"kstar", "mu", "eps"})
    if (!j.contains(f)) throw ParamError(f, std::string(f) + " is required");
  auto num = [&](const char* f, double& dst) {
    if (j.contains(f)) dst = get_number(j, f);
  };
  auto str = [&](const char* f, std::string& dst) {
    if (j.contains(f)) dst = get_string(j, f);
  };
  num("nu", p.nu);
  num("tstar", p.tstar);
  num("kstar", p.kstar);
  num("mu", p.mu);
  num("eps", p.eps);
  str("law", p.law);
  num("exponent", p.exponent);
  str("damping", p.damping);
  str("tangential", p.tangential);
  str("friction", p.friction);
  str("coulomb_cap", p.coulomb_cap);
  str("torque_arm", p.torque_arm);
  num("friction_alpha", p.friction_alpha);
  num("friction_fref", p.friction_fref);
  str("cohesion", p.cohesion);
  num("cohesion_force", p.cohesion_force);
  str("rolling", p.rolling);
  num("rolling_mu", p.rolling_mu);
  num("kt_ratio", p.kt_ratio);
  if (j.contains("particles")) {
    const long long n = get_integer(j, "particles");
    if (n < 50 || n > 2000000)
      throw ParamError("particles", "particles must be in [50, 2000000], got " + std::to_string(n));
    p.particles = static_cast<int>(n);
  }
  num("polydispersity", p.polydispersity);
  if (j.contains("seed")) {
    const long long s = get_integer(j, "seed");
    if (s < 0) throw ParamError("seed", "seed must be in [0, 2^63), got " + std::to_string(s));
    p.seed = static_cast<std::uint64_t>(s);
  }
  num("target_se", p.target_se);
  num("target_se_nu", p.target_se_nu);
  num("max_strain", p.max_strain);
  num("dt_fraction", p.dt_fraction);
  num("growth_strain", p.growth_strain);
  num("block_strain", p.block_strain);
  if (j.contains("min_blocks")) {
    const long long m = get_integer(j, "min_blocks");
    p.min_blocks = static_cast<int>(std::clamp(m, -1LL, 100000LL));  // validate() names the range
  }
  num("skin", p.skin);
  num("overlap_mean_limit", p.overlap_mean_limit);
  num("overlap_max_limit", p.overlap_max_limit);
  if (j.contains("threads"))
    p.threads = static_cast<int>(std::clamp(get_integer(j, "threads"), -1LL, 100000LL));
  engine::validate(p);
  return p;
}

}  // namespace regimemap::schema
