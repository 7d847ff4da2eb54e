// regimemap yieldlocus --simulate: the shear-cell protocol (engine/shear_test.hpp) at replica
// packings, the locus evaluated as a tester does (calibrate/simulated_yield_locus.hpp).
// Its settings are described once, in yieldlocus_settings() (and the run parameters in the
// engine's table): the CLI's flags, the checks, the API's request (POST /api/v1/yieldloci,
// server/yield_loci.cpp, which parses and plans a request as this command does) and its
// OpenAPI schema are made from them.
#pragma once
#include <CLI/CLI.hpp>
#include <cmath>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calibrate/simulated_yield_locus.hpp"
#include "cli/run_options.hpp"
#include "engine/shear_test.hpp"

namespace regimemap::cli {

struct YieldLocusSimulateOptions {
  RunOptions run;           // the material or k*, t*_p, the contact model, particles, seed
  double sigma_p_pa = 0;    // with --material: the preshear load [Pa]
  std::string sigma_s_pa;   // with --material: the loads of shear to failure [Pa], a list
  std::string load_ratios;  // or sigma_S / sigma_p, a list
  double tstar_sim = 0;     // overrides: the simulated t* and inertial number of the
  double inertial_sim = 0;  // preshear (k* = 1 / (I^2 t*)), stress ratios kept
  // the protocol's settings (failure rate, pause, failure strain, peak rule), the engine's
  // defaults; its preshear and load ratios are filled from the flags above
  engine::ShearTestParams test;
  int replicas = 3;
  int jobs = 1;
  bool json = false, traces = false, quiet = false;
  bool own_rate = false;      // with a material: no mapping into the rate-independent limit
  std::string json_file;      // the JSON written whole to this file (the server's result.json)
  std::string progress_file;  // the latest progress as JSON (the server polls it)
};

// One setting of the simulated test: its API name, CLI flag, kind, unit, range and help.
enum class SettingKind { real, integer, list, flag, name };
struct YieldLocusSetting {
  std::string name;  // JSON key in the API's {"simulate": {...}}, and the field errors name
  std::string flag;  // the CLI's
  SettingKind kind = SettingKind::real;
  std::string unit = "1";
  std::string help;
  double lo = 0, hi = INFINITY;  // numbers, and each item of a list
  bool lo_open = false, hi_open = false;
  bool optional = false;  // 0 or empty: not given (no default); the range holds where given
  std::vector<std::string> choices;  // names
  // where the CLI's flag writes it; none for the rows whose flag add_run_options adds
  std::function<double*(YieldLocusSimulateOptions&)> real;
  std::function<int*(YieldLocusSimulateOptions&)> integer;
  std::function<std::string*(YieldLocusSimulateOptions&)> text;  // a list, comma-separated
  std::function<bool*(YieldLocusSimulateOptions&)> on;
  // the shear-cell protocol's settings: their field, so calibrate and synthesize (which hold a
  // ShearTestParams, not these options) get the same flags
  double engine::ShearTestParams::*protocol = nullptr;
};
const std::vector<YieldLocusSetting>& yieldlocus_settings();
// "(0, 1)", "[1, 1000]", "one of glass_beads, ..."
std::string setting_range_text(const YieldLocusSetting& s);
// The run parameters (engine/param_table.hpp) a request may give beside the settings: those of
// requests but the mode (the protocol's is stress) and the execution's (threads).
bool yieldlocus_takes_run_param(const engine::ParamSpec& s);

// The shear-cell protocol's flags (failure rate, pause, failure strain, peak rule), one set for
// yieldlocus --simulate, calibrate and synthesize (their points of shear to failure).
void add_shear_protocol_options(CLI::App* c, engine::ShearTestParams& t);
// The flags (on the yieldlocus subcommand, beside --export).
void add_yieldlocus_simulate_options(CLI::App* c, YieldLocusSimulateOptions& o);

// What a study will run, resolved and checked (ParamError naming the setting or parameter),
// not yet costed against a limit.
struct YieldLocusSimulatePlan {
  calibrate::SimulatedYieldLocusRequest request;
  std::vector<engine::RunParams> runs;  // each replica's preshear and shears to failure
  std::string mapping_note;             // how the preshear was moved into the limit, if it was
};
YieldLocusSimulatePlan plan_yieldlocus_simulate(YieldLocusSimulateOptions& o);
// Plans, checks the cost, runs, prints (text, or JSON with --json). ParamError for bad input.
void run_yieldlocus_simulate(YieldLocusSimulateOptions& o);

// The API's request as this command's flags: {"simulate": {...}}'s fields, each a setting or a
// run parameter, turned into --flag value (ParamError naming the field for an unknown one or a
// value of the wrong type).
std::vector<std::string> yieldlocus_simulate_flags(const nlohmann::json& simulate);
// The flags parsed and planned exactly as `regimemap yieldlocus --simulate FLAGS` would
// (quiet): what the server checks before it starts that process.
YieldLocusSimulatePlan plan_from_flags(const std::vector<std::string>& flags);
// A field as the API names it: "shear-rate" (a flag's name, as some checks say it) is
// shear_rate.
std::string api_field(const std::string& field);
// The settings' OpenAPI properties (the run parameters' come from schema::run_params_openapi).
nlohmann::json yieldlocus_settings_openapi();

}  // namespace regimemap::cli
