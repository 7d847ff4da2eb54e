#include "server/yield_loci.hpp"

#include <cstdio>
#include <vector>

#include "calibrate/yield_locus.hpp"
#include "cli/yieldlocus_simulate.hpp"
#include "engine/param_table.hpp"
#include "schema/canonical.hpp"
#include "server/requests.hpp"

namespace regimemap::server {

namespace fs = std::filesystem;
using nlohmann::json;

YieldLoci::YieldLoci(fs::path dir, std::string exe, int max_running, double max_run_cpu_hours,
                     std::string engine_version)
    : processes_(std::move(dir), std::move(exe), max_running,
                 {"yield locus study", "yield locus studies", "result.json", "result"}),
      max_run_cpu_hours_(max_run_cpu_hours),
      engine_version_(std::move(engine_version)) {}

std::pair<int, json> YieldLoci::post(const json& body) {
  if (!body.is_object()) throw ApiError(400, "bad_request", "body", "body must be a JSON object");
  for (auto it = body.begin(); it != body.end(); ++it)
    if (it.key() != "export" && it.key() != "simulate")
      throw ApiError(400, "invalid_parameter", it.key(),
                     "unknown field '" + it.key() + "': give export or simulate");
  if (body.contains("export") == body.contains("simulate"))
    throw ApiError(400, "invalid_parameter", "body",
                   "give export (a tester's text export) or simulate (the test's settings), one "
                   "of them");

  if (body.contains("export")) {  // cheap: answered now
    if (!body["export"].is_string())
      throw ApiError(400, "invalid_parameter", "export",
                     "export must be the text of a tester's yield-locus export");
    try {
      const auto levels = calibrate::read_tester_export(body["export"].get<std::string>());
      return {200, {{"levels", calibrate::yield_loci_json(levels)}}};
    } catch (const calibrate::ExportError& e) {
      throw ApiError(400, "invalid_export", "export", e.what());  // "line N: ..."
    }
  }

  // simulate: the settings as the command's flags, parsed and planned by the command's code
  std::vector<std::string> flags;
  cli::YieldLocusSimulatePlan plan;
  try {
    flags = cli::yieldlocus_simulate_flags(body["simulate"]);
    plan = cli::plan_from_flags(flags);
  } catch (const engine::ParamError& e) {
    const std::string f = e.field == "simulate" ? e.field : "simulate." + cli::api_field(e.field);
    throw ApiError(400, "invalid_parameter", f, e.what());
  }
  // its cost against this server's limit, as map and point requests are costed
  std::vector<schema::RunSpec> specs;
  for (const engine::RunParams& p : plan.runs)
    specs.push_back(run_spec(p, "yieldlocus", engine_version_));
  std::vector<const schema::RunSpec*> ptrs;
  for (const schema::RunSpec& s : specs) ptrs.push_back(&s);
  json cost;
  try {
    cost = request_cost(ptrs, max_run_cpu_hours_);
  } catch (const ApiError& e) {
    if (e.code != "cost") throw;
    throw ApiError(e.status, e.code, e.field,
                   std::string(e.what()) +
                       ". A tester's conditions are simulated in the rate-independent limit "
                       "unless own_rate is given (docs/CALIBRATION.md)");
  }
  char limit[32];
  std::snprintf(limit, sizeof limit, "%.17g", max_run_cpu_hours_);
  const std::string id = processes_.start(body, [&](const fs::path& d) {
    ChildSpec spec;
    spec.argv = {"regimemap", "yieldlocus", "--simulate"};
    spec.argv.insert(spec.argv.end(), flags.begin(), flags.end());
    spec.argv.insert(spec.argv.end(),
                     {"--json-file", (d / "result.json").string(), "--progress-file",
                      (d / "progress.json").string(), "--max-cpu-hours", limit, "--quiet"});
    return spec;
  });
  json accepted = {{"id", id},
                   {"status", "running"},
                   {"cost", cost},
                   {"links", {{"self", "/api/v1/yieldloci/" + id}}}};
  if (!plan.mapping_note.empty()) accepted["preshear_mapping"] = plan.mapping_note;
  return {202, accepted};
}

json YieldLoci::simulate_openapi() {
  json props = cli::yieldlocus_settings_openapi();
  const json run = schema::run_params_openapi()["properties"];
  for (const engine::ParamSpec& s : engine::param_table())
    if (cli::yieldlocus_takes_run_param(s) && run.contains(s.name) && !props.contains(s.name))
      props[s.name] = run[s.name];
  return {{"type", "object"},
          {"additionalProperties", false},
          {"description",
           "The settings of `regimemap yieldlocus --simulate` (the same table makes its flags: "
           "x-flag) and the run parameters it takes (RunParameters' rows but mode, the "
           "protocol's being stress, and threads: each replica runs on one, jobs at once). In "
           "simulation units give tstar and load_ratios; in "
           "physical units material, shear_rate, sigma_p_pa and sigma_s_pa or load_ratios. "
           "Unknown fields, and values out of range, are refused with 400 naming the field "
           "(simulate.<name>)"},
          {"properties", props}};
}

}  // namespace regimemap::server
