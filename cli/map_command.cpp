// regimemap map: runs a flow map's grid (nu or t* rows x log-spaced k* columns) J runs at a
// time, classifies every point, finds the boundaries, and writes JSON (and CSV).
#include <cstdio>
#include <iostream>
#include <memory>
#include <sstream>

#include "batch/run_batch.hpp"
#include "cli/commands.hpp"
#include "cli/run_options.hpp"
#include "regime/command_options.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"

namespace regimemap::cli {

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(s);
  while (std::getline(in, item, sep)) out.push_back(item);
  if (!s.empty() && s.back() == sep) out.push_back("");
  return out;
}

std::vector<double> parse_list(const std::string& field, const std::string& text) {
  std::vector<double> v;
  for (const std::string& item : split(text, ',')) v.push_back(parse_number(field, item));
  if (v.empty()) throw engine::ParamError(field, field + " needs a comma-separated list");
  return v;
}

// "min:max:count" (log-spaced) or a single value
void parse_kstar(const std::string& text, regime::MapSpec& spec) {
  const std::vector<std::string> parts = split(text, ':');
  if (parts.size() == 1) {
    spec.kstar_min = spec.kstar_max = parse_number("kstar", parts[0]);
    spec.kstar_count = 1;
    return;
  }
  if (parts.size() != 3)
    throw engine::ParamError("kstar", "kstar must be min:max:count (e.g. 1e3:1e7:9) or one value");
  spec.kstar_min = parse_number("kstar", parts[0]);
  spec.kstar_max = parse_number("kstar", parts[1]);
  const double count = parse_number("kstar", parts[2]);
  if (count != std::floor(count) || count < 1 || count > 1000)
    throw engine::ParamError("kstar",
                             "kstar count must be an integer in [1, 1000], got " + parts[2]);
  spec.kstar_count = static_cast<int>(count);
}

}  // namespace

void add_map_command(CLI::App& app) {
  auto opts = std::make_shared<RunOptions>();
  auto flags = std::make_shared<regime::command::BatchFlags>();
  auto nu = std::make_shared<std::string>();
  auto tstar = std::make_shared<std::string>();
  auto kstar = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto csv = std::make_shared<std::string>();
  auto refine = std::make_shared<int>(0);
  auto refine_along = std::make_shared<std::string>("both");
  CLI::App* c =
      app.add_subcommand("map", "run and classify a flow map (nu or t* x k*); write JSON and CSV");
  add_run_options(c, *opts);
  for (const char* o : {"--nu", "--tstar", "--kstar"}) c->remove_option(c->get_option(o));
  c->add_option("--nu", *nu, "volume mode rows: comma-separated solid fractions, e.g. 0.5,0.6");
  c->add_option("--tstar", *tstar, "stress mode rows: comma-separated t* values");
  c->add_option("--kstar", *kstar, "columns min:max:count, log-spaced (e.g. 1e3:1e7:9)");
  c->add_option("--out", *out, "write the map JSON here (default: stdout)");
  c->add_option("--csv", *csv, "also write one CSV row per point here");
  c->add_option("--ratio", flags->ratio, "neighbour factor of a single-column map")
      ->capture_default_str();
  c->add_option("--refine", *refine,
                "levels of refinement: add the midpoint between neighbours that disagree (or "
                "one is uncertain), up to L levels (0-" +
                    std::to_string(regime::kMaxRefineLevels) + ")")
      ->capture_default_str();
  c->add_option("--refine-along", *refine_along,
                "which grid edges to refine: both, kstar (along rows) or axis (along nu or t*)")
      ->capture_default_str();
  regime::command::add_batch_options(c, *flags);
  c->callback([c, opts, flags, nu, tstar, kstar, out, csv, refine, refine_along]() {
    finish_run_options(*opts);
    engine::RunParams& p = opts->params;
    regime::command::finish_batch_options(c, p, *flags);
    regime::MapSpec spec;
    spec.mode = p.mode;
    if (p.mode == engine::Mode::volume) {
      if (nu->empty())
        throw engine::ParamError("nu", "volume mode needs --nu, a comma-separated list");
      spec.values = parse_list("nu", *nu);
    } else {
      if (tstar->empty())
        throw engine::ParamError("tstar", "stress mode needs --tstar, a comma-separated list");
      spec.values = parse_list("tstar", *tstar);
    }
    if (opts->resolved) {
      // physical units: shear rates min:max:count (or one) -> k* columns (k* ~ 1/gamma^2)
      if (!kstar->empty())
        throw engine::ParamError("kstar", "give --kstar or --material with --shear-rate");
      const std::vector<std::string> g = split(opts->shear_rate, ':');
      if (g.size() == 1) {
        spec.kstar_min = spec.kstar_max = p.kstar;
        spec.kstar_count = 1;
      } else {
        if (g.size() != 3)
          throw engine::ParamError("shear-rate", "shear-rate must be min:max:count or one value");
        const engine::Material& m = *opts->resolved;
        spec.kstar_min = engine::kstar_of(m, parse_positive("shear-rate", g[1]));
        spec.kstar_max = engine::kstar_of(m, parse_positive("shear-rate", g[0]));
        parse_kstar("1:1:" + g[2], spec);
        spec.kstar_min = engine::kstar_of(m, parse_positive("shear-rate", g[1]));
        spec.kstar_max = engine::kstar_of(m, parse_positive("shear-rate", g[0]));
      }
    } else {
      if (kstar->empty())
        throw engine::ParamError("kstar",
                                 "--kstar min:max:count is required (or --material "
                                 "with --shear-rate)");
      parse_kstar(*kstar, spec);
    }
    spec.ratio = flags->ratio;
    spec.replicas = flags->replicas;
    spec.base = p;
    spec.thresholds = flags->thresholds;
    spec.refine_levels = *refine;
    const auto along = regime::refine_along_from_name(*refine_along);
    if (!along)
      throw engine::ParamError("refine-along", "--refine-along must be both, kstar or axis, got '" +
                                                   *refine_along + "'");
    spec.refine_along = *along;
    const regime::MapPlan plan = regime::plan_map(spec);  // validates
    regime::command::check_writable("out", *out);
    regime::command::check_writable("csv", *csv);

    batch::BatchOptions bo;
    bo.cache_dir = flags->cache_dir;
    bo.jobs = flags->jobs;
    bo.progress = regime::command::progress_printer("map", flags->quiet);
    check_run_cost(plan.runs, opts->max_cpu_hours, flags->quiet, "map");
    batch::BatchResult res = batch::run_batch(plan.runs, bo);
    regime::FlowMap map = regime::assemble_map(spec, plan, res.summaries);
    std::size_t midpoints = 0, refine_runs = 0;
    if (spec.refine_levels > 0) {
      midpoints = regime::refine_map(map, [&](const std::vector<engine::RunParams>& runs) {
        batch::BatchResult r = batch::run_batch(runs, bo);
        refine_runs += r.distinct;
        res.distinct += r.distinct;
        res.executed += r.executed;
        res.cached += r.cached;
        res.failed += r.failed;
        res.wall_seconds += r.wall_seconds;
        return std::move(r.summaries);
      });
    }

    nlohmann::json j = regime::map_to_json(map);
    j["batch"] = {{"runs", res.distinct}, {"executed", res.executed},
                  {"cached", res.cached}, {"failed", res.failed},
                  {"jobs", flags->jobs},  {"wall_seconds", res.wall_seconds}};
    if (spec.refine_levels > 0)
      j["batch"]["refinement"] = {{"midpoints", midpoints}, {"runs", refine_runs}};
    if (out->empty())
      std::cout << j.dump(2) << std::endl;
    else
      regime::command::write_file(*out, j.dump(2) + "\n");
    if (!csv->empty()) regime::command::write_file(*csv, regime::map_to_csv(map));
    if (!flags->quiet) {
      std::size_t failed_points = 0;
      for (const regime::MapPoint& pt : map.points)
        failed_points += pt.classification.regime == regime::Regime::failed;
      for (const regime::RefinedPoint& pt : map.refined)
        failed_points += pt.classification.regime == regime::Regime::failed;
      std::fprintf(stderr,
                   "map: %zu points (%zu refined, %zu failed), %zu runs: %zu executed, %zu "
                   "cached, %zu failed; %.1f s\n",
                   map.points.size() + map.refined.size(), map.refined.size(), failed_points,
                   res.distinct, res.executed, res.cached, res.failed, res.wall_seconds);
    }
  });
}

}  // namespace regimemap::cli
