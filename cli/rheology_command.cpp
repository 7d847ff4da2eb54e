// regimemap rheology: a controlled-stress sweep over the inertial number at fixed t*, R seeds
// per level, and the weighted fits of mu(I) and phi(I) with their errors (regime/rheology.hpp).
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>

#include "batch/run_batch.hpp"
#include "cli/commands.hpp"
#include "cli/run_options.hpp"
#include "regime/command_options.hpp"
#include "regime/regime_json.hpp"
#include "regime/rheology.hpp"
#include "schema/canonical.hpp"

namespace regimemap::cli {

namespace {

// "lo:hi:count" (log-spaced) or one value, into spec.lo/hi/count
void parse_sweep(const std::string& field, const std::string& text, regime::RheologySpec& spec) {
  std::vector<std::string> parts;
  std::string item;
  std::istringstream in(text);
  while (std::getline(in, item, ':')) parts.push_back(item);
  if (parts.size() == 1) {
    spec.lo = spec.hi = parse_positive(field, parts[0]);
    spec.count = 1;
    return;
  }
  if (parts.size() != 3)
    throw engine::ParamError(field, field + " must be lo:hi:count (e.g. 0.003:0.3:5) or one value");
  spec.lo = parse_positive(field, parts[0]);
  spec.hi = parse_positive(field, parts[1]);
  const double n = parse_number(field, parts[2]);
  if (n != std::floor(n) || n < 1 || n > 64)
    throw engine::ParamError(field,
                             field + " count must be an integer in [1, 64], got " + parts[2]);
  spec.count = static_cast<int>(n);
}

void print_table(const regime::RheologyReport& r) {
  std::printf("%10s %9s %16s %16s %18s %6s\n", "kstar", "I", "tau_xy/tau_yy", "tau_xy/p", "nu",
              "runs");
  for (const regime::RheologyLevel& l : r.levels)
    std::printf("%10.4g %9.4g %8.4f+-%.4f %8.4f+-%.4f %9.5f+-%.5f %6d\n", l.kstar,
                l.inertial_number, l.mu, l.mu_se, l.mu_p, l.mu_p_se, l.nu, l.nu_se, l.runs);
  for (const auto& [key, f] : r.fits()) {
    std::printf("%s:", f->law.c_str());
    if (!f->ok) {
      std::printf(" not fitted (%s)\n", f->why_not.c_str());
      continue;
    }
    for (const regime::FitParameter& p : f->parameters)
      std::printf(" %s = %.4g +- %.2g", p.name.c_str(), p.value, p.se);
    std::printf("; chi2/dof %.3g (dof %d, p %.2g, law error %.2g)\n", f->chi2_per_dof, f->dof,
                f->chi2_p_value, f->law_error);
  }
}

}  // namespace

void add_rheology_command(CLI::App& app) {
  auto opts = std::make_shared<RunOptions>();
  auto flags = std::make_shared<regime::command::BatchFlags>();
  auto kstar = std::make_shared<std::string>();
  auto inertial = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto json_out = std::make_shared<bool>(false);
  auto cached_only = std::make_shared<bool>(false);
  auto runs_version = std::make_shared<std::string>();
  CLI::App* c = app.add_subcommand(
      "rheology",
      "controlled-stress sweep over the inertial number at fixed t*; fit mu(I) and phi(I)");
  add_run_options(c, *opts);
  c->remove_option(c->get_option("--kstar"));
  c->remove_option(c->get_option("--nu"));
  opts->mode = "stress";
  c->add_option("--kstar", *kstar, "sweep in k*: lo:hi:count, log-spaced (I = (t* k*)^-1/2)");
  c->add_option("--inertial", *inertial,
                "sweep in the inertial number: lo:hi:count, log-spaced (k* = 1/(t* I^2))");
  c->add_option("--out", *out, "write rheology.json and rheology.md into this directory");
  c->add_flag("--json", *json_out, "print the report JSON on stdout (default: a table)");
  c->add_flag("--cached-only", *cached_only,
              "run nothing: fit the runs --cache holds (the others count as pending), e.g. "
              "while a long sweep runs elsewhere");
  c->add_option("--runs-engine-version", *runs_version,
                "with --cached-only: the engine version the cached runs were made by (default: "
                "this build's)");
  regime::command::add_batch_options(c, *flags);
  c->callback([c, opts, flags, kstar, inertial, out, json_out, cached_only, runs_version]() {
    if (opts->mode != "stress")
      throw engine::ParamError("mode", "rheology runs in stress mode only (--mode stress)");
    if (!opts->material.empty())
      throw engine::ParamError("material",
                               "rheology takes --tstar and --kstar or --inertial "
                               "(simulation units), not --material");
    finish_run_options(*opts);
    engine::RunParams& p = opts->params;
    regime::command::finish_batch_options(c, p, *flags);
    if (c->get_option("--tstar")->count() == 0)
      throw engine::ParamError("tstar", "rheology needs --tstar, in (0, 0.05]");
    if (kstar->empty() == inertial->empty())
      throw engine::ParamError("inertial",
                               "give one sweep: --inertial lo:hi:count or --kstar lo:hi:count");
    regime::RheologySpec spec;
    spec.tstar = p.tstar;
    spec.by_inertial_number = !inertial->empty();
    parse_sweep(spec.by_inertial_number ? "inertial" : "kstar",
                spec.by_inertial_number ? *inertial : *kstar, spec);
    spec.base = p;
    spec.replicas = flags->replicas;
    const regime::MapPlan plan = regime::plan_rheology(spec);  // validates
    if (!out->empty()) {
      std::error_code ec;
      std::filesystem::create_directories(*out, ec);
      regime::command::check_writable("out", *out + "/rheology.json");
    }
    if (!runs_version->empty() && !*cached_only)
      throw engine::ParamError("runs-engine-version", "--runs-engine-version needs --cached-only");
    batch::BatchResult res;
    std::string version = engine::engine_version();
    if (*cached_only) {
      if (flags->cache_dir.empty())
        throw engine::ParamError("cache", "--cached-only needs --cache DIR");
      if (!runs_version->empty()) version = *runs_version;
      for (const engine::RunParams& rp : plan.runs) {
        const std::string key = schema::run_key(rp, version);
        engine::RunSummary s;
        if (batch::read_cached(flags->cache_dir, key, s)) {
          ++res.cached;
        } else {
          s = engine::RunSummary{};
          s.status = "pending";
        }
        res.summaries.push_back(s);
        res.keys.push_back(key);
      }
      res.distinct = plan.runs.size();
    } else {
      batch::BatchOptions bo;
      bo.cache_dir = flags->cache_dir;
      bo.jobs = flags->jobs;
      bo.progress = regime::command::progress_printer("rheology", flags->quiet);
      check_run_cost(plan.runs, opts->max_cpu_hours, flags->quiet, "rheology");
      res = batch::run_batch(plan.runs, bo);
    }
    const regime::RheologyReport rep = regime::fit_rheology(spec, plan, res.summaries);
    nlohmann::json j = regime::rheology_to_json(rep);
    j["engine_version"] = version;  // of the runs
    if (version != engine::engine_version()) j["fitted_by"] = engine::engine_version();
    j["runs"] = res.keys;
    j["batch"] = {{"runs", res.distinct}, {"executed", res.executed},
                  {"cached", res.cached}, {"failed", res.failed},
                  {"jobs", flags->jobs},  {"wall_seconds", res.wall_seconds}};
    if (!out->empty()) {
      regime::command::write_file(*out + "/rheology.json", j.dump(2) + "\n");
      regime::command::write_file(*out + "/rheology.md", regime::rheology_to_markdown(rep));
    }
    if (*json_out)
      std::cout << j.dump(2) << std::endl;
    else
      print_table(rep);
  });
}

}  // namespace regimemap::cli
