#include "server/calibrations.hpp"

#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include "calibrate/calibration.hpp"
#include "calibrate/dataset.hpp"
#include "server/requests.hpp"

namespace regimemap::server {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

long long number_in(const json& b, const char* f, long long lo, long long hi, long long dflt) {
  if (!b.contains(f)) return dflt;
  const json& v = b[f];
  if (!v.is_number_integer() || v.get<long long>() < lo || v.get<long long>() > hi)
    throw ApiError(400, "invalid_parameter", f,
                   std::string(f) + " must be an integer in [" + std::to_string(lo) + ", " +
                       std::to_string(hi) + "], got " + v.dump());
  return v.get<long long>();
}

double real_in(const json& b, const char* f, double lo, double hi, double dflt) {
  if (!b.contains(f)) return dflt;
  const json& v = b[f];
  if (!v.is_number() || !(v.get<double>() > lo) || !(v.get<double>() <= hi))
    throw ApiError(400, "invalid_parameter", f,
                   std::string(f) + " must be a number in (" + std::to_string(lo) + ", " +
                       std::to_string(hi) + "], got " + v.dump());
  return v.get<double>();
}

}  // namespace

Calibrations::Calibrations(fs::path dir, std::string exe, int max_running)
    : processes_(std::move(dir), std::move(exe), max_running,
                 {"calibration", "calibrations", "report.json", "report"}) {}

void Calibrations::set_service(std::string url, std::string token) {
  std::lock_guard<std::mutex> l(mu_);
  service_url_ = std::move(url);
  service_token_ = std::move(token);
}

json Calibrations::start(const json& body, bool estimate_only) {
  if (!body.is_object()) throw ApiError(400, "bad_request", "body", "body must be a JSON object");
  static const std::vector<std::string> known = {
      "data_csv",  "particles", "seed",       "candidates",    "max_strain",
      "target_se", "jobs",      "run_budget", "max_particles", "max_row_noise"};
  for (auto it = body.begin(); it != body.end(); ++it)
    if (std::find(known.begin(), known.end(), it.key()) == known.end())
      throw ApiError(400, "invalid_parameter", it.key(), "unknown field '" + it.key() + "'");
  if (!body.contains("data_csv") || !body["data_csv"].is_string())
    throw ApiError(400, "invalid_parameter", "data_csv",
                   "data_csv is required: the measured data as CSV text (docs/CALIBRATION.md)");
  const std::string csv = body["data_csv"].get<std::string>();
  calibrate::Dataset data;
  try {
    data = calibrate::parse_dataset(csv);  // refuse bad data now, with its line, not later
  } catch (const calibrate::DatasetError& e) {
    throw ApiError(400, "invalid_data", e.field.empty() ? "data_csv" : "data_csv." + e.field,
                   e.what());
  }
  const calibrate::CalibrationOptions dflt;  // the defaults are the calibration's own
  const long long particles = number_in(body, "particles", 50, 100000, dflt.particles);
  const long long seed = number_in(body, "seed", 0, (1LL << 53), static_cast<long long>(dflt.seed));
  const long long jobs = number_in(body, "jobs", 1, 64, 1);
  const long long run_budget =
      number_in(body, "run_budget", 1, 100000, static_cast<long long>(dflt.run_budget));
  const long long max_particles = number_in(body, "max_particles", 50, 100000, dflt.max_particles);
  const double max_row_noise = real_in(body, "max_row_noise", 0, 10, dflt.max_row_noise);
  if (max_particles < particles)
    throw ApiError(400, "invalid_parameter", "max_particles",
                   "max_particles must be >= particles (" + std::to_string(particles) + "), got " +
                       std::to_string(max_particles));
  const double max_strain = real_in(body, "max_strain", 0, 1e4, dflt.max_strain);
  const double target_se = real_in(body, "target_se", 0, 1, dflt.target_se);
  std::string candidates;  // for the process's --candidates
  std::vector<std::string> chosen;
  if (body.contains("candidates")) {
    const json& c = body["candidates"];
    if (!c.is_array() || c.empty())
      throw ApiError(400, "invalid_parameter", "candidates",
                     "candidates must be a non-empty array of names");
    for (const json& n : c) {
      const auto& all = calibrate::candidate_names();
      if (!n.is_string() || std::find(all.begin(), all.end(), n.get<std::string>()) == all.end()) {
        std::string list;
        for (auto& a : all) {
          if (!list.empty()) list += ", ";
          list += a;
        }
        throw ApiError(400, "invalid_parameter", "candidates",
                       "candidates must be among " + list + "; got " + n.dump());
      }
      if (!candidates.empty()) candidates += ',';
      candidates += n.get<std::string>();
      chosen.push_back(n.get<std::string>());
    }
  }
  // a budget the loop's least does not fit is refused now, with what it would need
  calibrate::BudgetNeeds needs;
  json cost;
  {
    calibrate::CalibrationOptions o;
    if (!chosen.empty()) o.candidates = chosen;
    try {
      needs = calibrate::budget_needs(data, o);
    } catch (const engine::ParamError& e) {
      throw ApiError(400, "invalid_data", "data_csv", e.what());
    }
    o.particles = static_cast<int>(particles);
    o.max_particles = static_cast<int>(max_particles);
    o.max_strain = max_strain;
    o.target_se = target_se;
    o.run_budget = static_cast<std::size_t>(run_budget);
    try {
      cost = calibrate::calibration_cost(data, o);  // in the 202: what the budget's runs cost
    } catch (const engine::ParamError& e) {
      throw ApiError(400, "invalid_data", "data_csv", e.what());
    }
    if (static_cast<std::size_t>(run_budget) < needs.least)
      throw ApiError(400, "invalid_parameter", "run_budget",
                     "run_budget must be at least " + std::to_string(needs.least) + " for these " +
                         std::to_string(data.rows.size()) +
                         " rows (the baseline at two packings and the base fit), got " +
                         std::to_string(run_budget) + "; fitting every candidate needs about " +
                         std::to_string(needs.full));
  }
  const json budget = {{"run_budget", run_budget}, {"least", needs.least}, {"full", needs.full}};
  if (estimate_only) return {{"estimate", true}, {"budget", budget}, {"cost", cost}};
  std::string service_url, service_token;
  {
    std::lock_guard<std::mutex> l(mu_);
    service_url = service_url_;
    service_token = service_token_;
  }
  if (body.contains("jobs") && !service_url.empty())
    throw ApiError(400, "invalid_parameter", "jobs",
                   "jobs is not used by this server: a calibration's runs go to its queue and "
                   "its workers run them (serve --workers, remote workers, --slurm)");
  json request = body;
  request.erase("data_csv");
  const std::string id = processes_.start(request, [&](const fs::path& d) {
    std::ofstream(d / "data.csv") << csv;
    std::vector<std::string> args = {"regimemap",
                                     "calibrate",
                                     (d / "data.csv").string(),
                                     "--out",
                                     d.string(),
                                     "--progress-file",
                                     (d / "progress.json").string(),
                                     "--particles",
                                     std::to_string(particles),
                                     "--seed",
                                     std::to_string(seed),
                                     "--max-strain",
                                     std::to_string(max_strain),
                                     "--target-se",
                                     std::to_string(target_se),
                                     "--run-budget",
                                     std::to_string(run_budget),
                                     "--max-particles",
                                     std::to_string(max_particles),
                                     "--max-row-noise",
                                     std::to_string(max_row_noise),
                                     "--quiet"};
    if (!candidates.empty()) args.insert(args.end(), {"--candidates", candidates});
    ChildSpec spec;
    if (service_url.empty()) {
      args.insert(args.end(), {"--jobs", std::to_string(jobs)});
    } else {
      // its runs arrive under the calibration's own prefix (record_runs)
      args.insert(args.end(),
                  {"--server", service_url + "/api/v1/calibrations/" + d.filename().string()});
      if (!service_token.empty()) spec.env.push_back("REGIMEMAP_TOKEN=" + service_token);
    }
    spec.argv = std::move(args);
    spec.stdout_path = (d / "stdout.json").string();
    return spec;  // the process dies with the server; the run cache keeps its work
  });
  return {{"id", id},
          {"status", "running"},
          {"budget", budget},
          {"cost", cost},
          {"links", {{"self", "/api/v1/calibrations/" + id}}}};
}

std::optional<json> Calibrations::status(const std::string& id) {
  std::optional<json> j = processes_.status(id);
  if (j && j->value("status", "") == "done")
    (*j)["links"] = {{"report_md", "/api/v1/calibrations/" + id + "/report.md"}};
  return j;
}

void Calibrations::record_runs(const std::string& id, const std::vector<std::string>& keys) {
  std::lock_guard<std::mutex> l(mu_);
  const fs::path f = processes_.dir() / id / "runs.keys";
  std::set<std::string> have;
  {
    std::ifstream in(f);
    for (std::string k; std::getline(in, k);) have.insert(k);
  }
  std::ofstream out(f, std::ios::app);
  for (const std::string& k : keys)
    if (have.insert(k).second) out << k << '\n';
}

std::optional<Calibrations::Cancelled> Calibrations::cancel(const std::string& id) {
  const std::optional<std::string> was = processes_.cancel(id);
  if (!was) return std::nullopt;
  Cancelled c{*was, {}};
  std::lock_guard<std::mutex> l(mu_);
  std::ifstream in(processes_.dir() / id / "runs.keys");
  for (std::string k; std::getline(in, k);)
    if (!k.empty()) c.run_keys.push_back(k);
  return c;
}

}  // namespace regimemap::server
