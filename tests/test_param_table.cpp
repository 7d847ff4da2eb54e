// One table describes every run parameter (engine/param_table.cpp). The CLI flags, request
// parsing, the HDF5 /parameters attributes and the OpenAPI schema are all made from it, so they
// must agree on every row; and every value the engine refuses, requests refuse naming the field.
#include <gtest/gtest.h>
#include <hdf5.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <set>
#include <sstream>

#include "cli/run_options.hpp"
#include "engine/contact/contact_spec.hpp"
#include "engine/param_table.hpp"
#include "io/run_file.hpp"
#include "schema/canonical.hpp"

using namespace regimemap;
using engine::ParamKind;
using engine::ParamSpec;
using nlohmann::json;

namespace {

json body_for(engine::Mode m) {
  json b = {{"kstar", 1e5}, {"mu", 0.5}, {"eps", 0.7}};
  if (m == engine::Mode::volume)
    b["nu"] = 0.55;
  else
    b["mode"] = "stress", b["tstar"] = 1e-3;
  return b;
}

engine::Mode mode_for(const ParamSpec& s) {
  return s.mode == engine::ParamMode::stress ? engine::Mode::stress : engine::Mode::volume;
}

// Sub-models whose coefficients are checked only when they are chosen.
json companions_for(const ParamSpec& s) {
  if (s.name == "exponent") return {{"law", "power"}};
  return json::object();
}

double upper_of(const ParamSpec& s, const engine::RunParams& p) {
  return s.hi_of ? s.hi_of(p) : s.hi;
}

// A valid value other than the default.
json probe_value(const ParamSpec& s, const engine::RunParams& base) {
  const engine::ParamValue dv = engine::value_as_given(s, engine::RunParams{});
  switch (s.kind) {
    case ParamKind::mode:
      return "stress";
    case ParamKind::choice:
      for (const std::string& c : s.choices)
        if (c != std::get<std::string>(dv)) return c;
      return nullptr;
    case ParamKind::seed:
      return 12345678901234LL;
    case ParamKind::integer:
      return static_cast<long long>(s.lo + 0.37 * (s.hi - s.lo)) + 1;
    case ParamKind::real: {
      const double hi = upper_of(s, base);
      if (std::isfinite(hi)) return s.lo + 0.37 * (hi - s.lo);
      return std::get<double>(dv) > 0 ? 1.7 * std::get<double>(dv) : s.lo + 1.3;
    }
  }
  return nullptr;
}

std::string cli_text(const json& v) {
  return v.is_string() ? v.get<std::string>() : v.dump();
}

// The run parameters the CLI makes of the same name = value pairs.
engine::RunParams from_cli(const json& body) {
  CLI::App app;
  cli::RunOptions o;
  cli::add_run_options(&app, o);
  std::string line;
  for (auto it = body.begin(); it != body.end(); ++it)
    line += engine::flag_of(*engine::find_param(it.key())) + " " + cli_text(it.value()) + " ";
  app.parse(line, false);
  cli::finish_run_options(o);
  return o.params;
}

// Reads attribute name of /parameters in an HDF5 file as the table row's type.
json read_attribute(hid_t group, const ParamSpec& s) {
  const hid_t a = H5Aopen(group, s.name.c_str(), H5P_DEFAULT);
  if (a < 0) return "missing";
  json out;
  if (s.kind == ParamKind::real) {
    double v = 0;
    H5Aread(a, H5T_NATIVE_DOUBLE, &v);
    out = v;
  } else if (s.kind == ParamKind::integer) {
    int v = 0;
    H5Aread(a, H5T_NATIVE_INT, &v);
    out = static_cast<long long>(v);
  } else if (s.kind == ParamKind::seed) {
    std::uint64_t v = 0;
    H5Aread(a, H5T_NATIVE_UINT64, &v);
    out = v;
  } else {
    const hid_t t = H5Aget_type(a);
    std::string v(H5Tget_size(t), '\0');
    H5Aread(a, t, v.data());
    H5Tclose(t);
    out = std::string(v.c_str());
  }
  H5Aclose(a);
  return out;
}

json canonical_json(const ParamSpec& s, const engine::RunParams& p) {
  return std::visit([](const auto& x) { return json(x); }, engine::canonical_value(s, p));
}

}  // namespace

TEST(ParamTable, EachParameterIsOneRowWithItsOwnField) {
  std::set<std::string> names;
  std::set<std::size_t> fields;
  const engine::RunParams p;
  for (const ParamSpec& s : engine::param_table()) {
    EXPECT_TRUE(names.insert(s.name).second) << s.name << " twice";
    // a sub-model's coefficient is stored under its own (unique) name, not in a field
    if (std::holds_alternative<engine::StoredCoefficient>(s.field)) {
      EXPECT_NE(s.owner.find(' '), std::string::npos) << s.name << " is not a sub-model's";
      continue;
    }
    const std::size_t offset = std::visit(
        [&p](auto f) -> std::size_t {
          if constexpr (std::is_same_v<decltype(f), engine::StoredCoefficient>)
            return 0;
          else
            return static_cast<std::size_t>(reinterpret_cast<const char*>(&(p.*f)) -
                                            reinterpret_cast<const char*>(&p));
        },
        s.field);
    EXPECT_TRUE(fields.insert(offset).second) << s.name << " shares a field";
    EXPECT_FALSE(s.help.empty()) << s.name;
    EXPECT_FALSE(s.owner.empty()) << s.name;
  }
  // the sub-models declare their own coefficients: the registry hands them to the table
  EXPECT_EQ(engine::find_param("friction_alpha")->owner, "friction load_dependent");
  EXPECT_EQ(engine::find_param("cohesion_force")->owner, "cohesion constant");
  EXPECT_EQ(engine::find_param("capillary_force")->owner, "cohesion capillary");
  EXPECT_EQ(engine::find_param("rolling_mu")->owner, "rolling constant_torque");
  EXPECT_EQ(engine::find_param("exponent")->owner, "normal power");
  EXPECT_EQ(engine::find_param("friction")->choices,
            (std::vector<std::string>{"coulomb", "load_dependent"}));
  // every field of RunParams is a row: the canonical parameters name all but the execution ones
  EXPECT_EQ(names.size(), 38u);
}

TEST(ParamTable, SubModelCoefficientsAreStoredByTheirDeclaredNames) {
  std::vector<const ParamSpec*> stored;
  for (const ParamSpec& s : engine::param_table())
    if (std::holds_alternative<engine::StoredCoefficient>(s.field)) stored.push_back(&s);
  std::set<std::string> names;
  for (const ParamSpec* s : stored) names.insert(s->name);
  EXPECT_EQ(names, (std::set<std::string>{"friction_alpha", "friction_fref", "cohesion_force",
                                          "capillary_force", "bridge_volume", "contact_angle",
                                          "rolling_mu"}));
  engine::RunParams p;
  p.kstar = 3e4;
  for (const ParamSpec* s : stored) {
    // not given: the declared default, which is inside the declared range
    EXPECT_EQ(p.coefficient(s->name), s->default_value) << s->name;
    EXPECT_NO_THROW(engine::check_param(*s, p)) << s->name;
  }
  EXPECT_EQ(engine::RunParams{}.coefficient("friction_fref"), 1e-3);
  EXPECT_EQ(engine::RunParams{}.coefficient("friction_alpha"), 1.0);

  // a default given explicitly is the same run: same canonical parameters, same key
  engine::RunParams explicit_defaults = p;
  for (const ParamSpec* s : stored) explicit_defaults.set_coefficient(s->name, s->default_value);
  EXPECT_EQ(schema::canonical_params(explicit_defaults).dump(), schema::canonical_params(p).dump());

  // a name no sub-model declares is refused, naming it; so is a field that is not a coefficient
  try {
    p.set_coefficient("cohesion_forse", 1e-4);
    ADD_FAILURE() << "an undeclared coefficient was stored";
  } catch (const engine::ParamError& e) {
    EXPECT_EQ(e.field, "cohesion_forse");
  }
  EXPECT_THROW(p.coefficient("mu"), engine::ParamError);
  EXPECT_TRUE(p.coefficients.empty());

  // the resolved contact has every coefficient, in simulation units from its declared unit:
  // forces on the elastic scale k_n d^n are times k_n, pure numbers and volumes (d = 1) as given
  p.set_coefficient("cohesion_force", 2e-4);
  p.set_coefficient("friction_alpha", 0.7);
  const engine::contact::ContactSpec c = engine::resolve_contact(p, 0.1);
  EXPECT_EQ(c.coefficients.size(), stored.size());
  EXPECT_DOUBLE_EQ(c.coefficient("cohesion_force"), 2e-4 * 3e4);
  EXPECT_DOUBLE_EQ(c.coefficient("friction_fref"), 1e-3 * 3e4);
  EXPECT_EQ(c.coefficient("friction_alpha"), 0.7);
  EXPECT_EQ(c.coefficient("rolling_mu"), 0.0);
  for (const ParamSpec* s : stored)
    EXPECT_TRUE(s->unit == "1" || s->unit == "k_n d^n" || s->unit == "d^3")
        << s->name << ": " << s->unit;
  EXPECT_EQ(c.coefficient("bridge_volume"), 1e-3);
  // and through a request and the CLI they land in the same place
  json body = body_for(engine::Mode::volume);
  body["cohesion"] = "constant", body["cohesion_force"] = 2e-4;
  EXPECT_EQ(schema::params_from_json(body).coefficient("cohesion_force"), 2e-4);
  EXPECT_EQ(from_cli(body).coefficient("cohesion_force"), 2e-4);
}

TEST(ParamTable, CliRequestsHdf5AndOpenApiAgreeOnEveryParameter) {
  const json props = schema::run_params_openapi()["properties"];
  std::set<std::string> documented;
  for (auto it = props.begin(); it != props.end(); ++it) documented.insert(it.key());
  EXPECT_EQ(documented, schema::run_param_fields());

  engine::RunParams all_changed = schema::params_from_json(body_for(engine::Mode::stress));
  int checked = 0;
  for (const ParamSpec& s : engine::param_table()) {
    const engine::Mode m = s.kind == ParamKind::mode ? engine::Mode::volume : mode_for(s);
    json body = body_for(m);
    const json companions = companions_for(s);
    for (auto it = companions.begin(); it != companions.end(); ++it) body[it.key()] = it.value();
    const json value = probe_value(s, schema::params_from_json(body));
    ASSERT_FALSE(value.is_null()) << s.name;
    body[s.name] = value;
    if (s.kind == ParamKind::mode) body.erase("nu"), body["tstar"] = 1e-3;

    // the CLI flag and the request field give the same canonical parameters
    const engine::RunParams cli = from_cli(body);
    EXPECT_EQ(canonical_json(s, cli), value) << s.name << " via " << engine::flag_of(s);
    if (s.in_requests) {
      const engine::RunParams api = schema::params_from_json(body);
      EXPECT_EQ(schema::canonical_params(cli), schema::canonical_params(api)) << s.name;
      EXPECT_EQ(canonical_json(s, api), value) << s.name;
      EXPECT_EQ(schema::canonical_params(api).contains(s.name), s.in_key) << s.name;
    }
    // one stress-mode run with every other row changed, for the HDF5 file below (the law and
    // its exponent stay linear: the probed damping is the linear dashpot)
    if (used_in_mode(s, engine::Mode::stress) && s.kind != ParamKind::mode && s.name != "law" &&
        s.name != "exponent" && s.name != "tstar")
      engine::assign(s, all_changed, engine::value_as_given(s, cli));

    // the OpenAPI property says what the row says
    if (s.in_requests) {
      const json& p = props.at(s.name);
      const char* type = s.kind == ParamKind::real                                     ? "number"
                         : (s.kind == ParamKind::integer || s.kind == ParamKind::seed) ? "integer"
                                                                                       : "string";
      EXPECT_EQ(p.at("type"), type) << s.name;
      EXPECT_EQ(p.at("x-in-run-key"), s.in_key) << s.name;
      EXPECT_EQ(p.at("x-owner"), s.owner) << s.name;
      if (!s.choices.empty()) {
        EXPECT_EQ(p.at("enum"), json(s.choices)) << s.name;
      }
      if (s.kind == ParamKind::real || s.kind == ParamKind::integer) {
        EXPECT_EQ(p.at("minimum").get<double>(), s.lo) << s.name;
        EXPECT_EQ(p.value("exclusiveMinimum", false), s.lo_open) << s.name;
        if (!s.hi_of && std::isfinite(s.hi)) {
          EXPECT_EQ(p.at("maximum").get<double>(), s.hi) << s.name;
          EXPECT_EQ(p.value("exclusiveMaximum", false), s.hi_open) << s.name;
        } else {
          EXPECT_FALSE(p.contains("maximum")) << s.name;
        }
      }
      if (p.contains("default"))
        EXPECT_EQ(p["default"], std::visit([](const auto& x) { return json(x); },
                                           engine::value_as_given(s, engine::RunParams{})))
            << s.name;
      else
        EXPECT_TRUE(s.required || !s.default_rule.empty()) << s.name << " has no default";
    }
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int>(engine::param_table().size()));

  // HDF5: a run file records every row with the value in effect
  engine::validate(all_changed);
  engine::RunResult r;
  r.summary.params = all_changed;
  r.summary.status = "failed";
  const std::string path =
      (std::filesystem::path(::testing::TempDir()) / "param_table_attrs.h5").string();
  io::write_run_file(path, r, "{}", schema::canonical_params_string(all_changed));
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t g = H5Gopen2(f, "parameters", H5P_DEFAULT);
  for (const ParamSpec& s : engine::param_table())
    EXPECT_EQ(read_attribute(g, s), canonical_json(s, all_changed)) << s.name;
  H5Gclose(g);
  H5Fclose(f);
  std::filesystem::remove(path);
}

TEST(ParamTable, EveryValueTheEngineRefusesRequestsRefuseNamingTheField) {
  int refused = 0;
  for (const ParamSpec& s : engine::param_table()) {
    if (s.kind == ParamKind::mode) continue;  // a Mode holds no bad value; requests: below
    json body = body_for(mode_for(s));
    const json companions = companions_for(s);
    for (auto it = companions.begin(); it != companions.end(); ++it) body[it.key()] = it.value();
    const engine::RunParams base = schema::params_from_json(body);
    std::vector<json> bad;
    if (s.kind == ParamKind::choice) {
      bad = {"bogus", ""};
      if (s.canonical) bad.pop_back();  // "" is the resolved default
    } else {
      bad.push_back(s.lo_open ? json(s.lo) : json(s.lo - 1));
      const double hi = upper_of(s, base);
      // (2^63, the seed's bound, is no JSON integer a request can send)
      if (std::isfinite(hi) && s.kind != ParamKind::seed)
        bad.push_back(s.hi_open ? hi : 1.5 * hi + 1);
    }
    for (const json& v : bad) {
      engine::RunParams p = base;
      if (s.kind == ParamKind::choice)
        engine::assign(s, p, v.get<std::string>());
      else if (s.kind == ParamKind::real)
        engine::assign(s, p, v.get<double>());
      else
        engine::assign(s, p, static_cast<long long>(v.get<double>()));
      try {
        engine::validate(p);
        ADD_FAILURE() << s.name << " = " << v << " accepted by the engine";
      } catch (const engine::ParamError& e) {
        EXPECT_EQ(e.field, s.name) << e.what();
        if (s.kind != ParamKind::choice) {
          EXPECT_NE(std::string(e.what()).find(engine::range_text(s, &p)), std::string::npos)
              << e.what();
        }
      }
      json b = body;
      b[s.name] = s.kind == ParamKind::real || s.kind == ParamKind::choice
                      ? v
                      : json(static_cast<long long>(v.get<double>()));
      try {
        schema::params_from_json(b);
        ADD_FAILURE() << s.name << " = " << v << " accepted by requests";
      } catch (const engine::ParamError& e) {
        EXPECT_EQ(e.field, s.name) << e.what();
        ++refused;
      }
    }
  }
  // a value of the wrong type ("abc" for N, issue 36): refused naming the field and its range,
  // as an out-of-range number is
  int typed = 0;
  for (const ParamSpec& s : engine::param_table()) {
    if (!s.in_requests ||
        (s.kind != ParamKind::real && s.kind != ParamKind::integer && s.kind != ParamKind::seed))
      continue;
    json body = body_for(mode_for(s));
    const json companions = companions_for(s);
    for (auto it = companions.begin(); it != companions.end(); ++it) body[it.key()] = it.value();
    body[s.name] = "abc";
    try {
      schema::params_from_json(body);
      ADD_FAILURE() << s.name << " = \"abc\" accepted by requests";
    } catch (const engine::ParamError& e) {
      EXPECT_EQ(e.field, s.name) << e.what();
      EXPECT_NE(std::string(e.what()).find(engine::range_text(s)), std::string::npos) << e.what();
      ++typed;
    }
  }
  EXPECT_GT(typed, 20);
  json b = body_for(engine::Mode::volume);
  b["mode"] = "fluid";
  EXPECT_THROW(schema::params_from_json(b), engine::ParamError);
  // a combination the sub-models refuse: Hertz with the linear dashpot
  b = body_for(engine::Mode::volume);
  b["law"] = "hertz", b["damping"] = "linear";
  try {
    schema::params_from_json(b);
    ADD_FAILURE() << "hertz with linear damping accepted";
  } catch (const engine::ParamError& e) {
    EXPECT_EQ(e.field, "damping");
  }
  EXPECT_EQ(refused, 69);  // 53 bounds (kstar has an upper one, issue 35) and 16 names
}

// The t* bound is one rule (1.15 overlap_mean_limit^n), stated the same way everywhere.
TEST(ParamTable, TheStressBoundIsOneRule) {
  const ParamSpec& t = *engine::find_param("tstar");
  engine::RunParams p;
  p.mode = engine::Mode::stress;
  EXPECT_NEAR(t.hi_of(p), 0.0575, 1e-12);
  p.law = "hertz";
  EXPECT_NEAR(t.hi_of(p), 1.15 * std::pow(0.05, 1.5), 1e-12);
  const json prop = schema::run_params_openapi()["properties"]["tstar"];
  EXPECT_NE(prop["description"].get<std::string>().find(t.hi_text), std::string::npos);
  try {
    schema::params_from_json(json{{"mode", "stress"}, {"kstar", 1e5}, {"mu", 0.5}, {"eps", 0.7}});
    ADD_FAILURE();
  } catch (const engine::ParamError& e) {
    EXPECT_NE(std::string(e.what()).find(t.hi_text), std::string::npos) << e.what();
  }
}
