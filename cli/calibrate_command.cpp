// regimemap calibrate: measured data -> residual -> candidate effects -> report (calibrate/).
// regimemap synthesize: a measured-data file made by the engine with a hidden effect (tests,
// examples), so the calibration can be checked against a known answer.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include "calibrate/calibration.hpp"
#include "calibrate/synthetic.hpp"
#include "calibrate/yield_locus.hpp"
#include "cli/commands.hpp"
#include "cli/run_options.hpp"
#include "cli/yieldlocus_simulate.hpp"
#include "engine/units.hpp"
#include "worker/http_client.hpp"
#include "worker/service_runs.hpp"

namespace regimemap::cli {

namespace {

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::string item;
  std::istringstream in(s);
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

// UTC to the microsecond, e.g. 2026-12-25T03:40:12.123456Z
std::string utc_now_iso() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const long long us =
      std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() %
      1000000;
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[40];
  const std::size_t n = std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  std::snprintf(buf + n, sizeof buf - n, ".%06lldZ", us);
  return buf;
}

std::vector<double> numbers(const std::string& field, const std::string& s) {
  std::vector<double> v;
  for (const std::string& t : split_list(s)) v.push_back(parse_number(field, t));
  if (v.empty()) throw engine::ParamError(field, field + " needs a comma-separated list");
  return v;
}

int default_jobs() {
  return std::max(1u, std::thread::hardware_concurrency());
}

}  // namespace

// Points of shear to failure (calibrate/yield_rows.hpp): the protocol's flags, and the nu target
// of each level's preshear (its stage 2 starts only from a converged preshear).
static void add_failure_point_options(CLI::App* c, engine::ShearTestParams& t) {
  add_shear_protocol_options(c, t);
  c->add_option("--preshear-nu-target", t.preshear.target_se_nu,
                "rows of shear to failure: the s.e. of nu each level's preshear must reach")
      ->capture_default_str();
}

void add_calibrate_command(CLI::App& app) {
  auto opt = std::make_shared<calibrate::CalibrationOptions>();
  auto data = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>("report");
  auto cands = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  auto progress_file = std::make_shared<std::string>();
  auto plan = std::make_shared<calibrate::PlanOptions>();
  auto planning = std::make_shared<bool>(false);
  auto service = std::make_shared<worker::ServiceRunsOptions>();
  CLI::App* c = app.add_subcommand(
      "calibrate", "compare simulations with measured data, find and fit the missing effect");
  c->add_option("data", *data, "measured data CSV (format: docs/CALIBRATION.md)")->required();
  c->add_option("--out", *out, "report directory (report.json, report.md, plots)")
      ->capture_default_str();
  c->add_option("--particles", opt->particles, "particles per run")->capture_default_str();
  c->add_option("--seed", opt->seed, "seed of every run (common random numbers)")
      ->capture_default_str();
  c->add_option("--target-se", opt->target_se, "relative standard error target per run")
      ->capture_default_str();
  c->add_option("--max-strain", opt->max_strain, "strain limit per run")->capture_default_str();
  add_failure_point_options(c, opt->shear_test);
  c->add_option("--candidates", *cands,
                "comma-separated candidate effects (default: all of " +
                    calibrate::candidate_names_text() + ")");
  c->add_option("--run-budget", opt->run_budget,
                "runs the calibration may take; what the loop does not need buys more packings "
                "and particles at rows whose packings disagree")
      ->capture_default_str();
  c->add_option("--max-row-noise", opt->max_row_noise,
                "the largest stated noise (ln) a row may keep where the simulation's part of it is "
                "the larger; such rows get more particles, and are set aside where it stays above")
      ->capture_default_str()
      ->check(CLI::Range(1e-3, 10.0));
  c->add_option("--max-particles", opt->max_particles,
                "the most particles a row whose packings stay bistable is raised to")
      ->capture_default_str();
  c->add_flag("!--no-rate-limit", opt->rate_independent_limit,
              "run every stress row at its own t* and I, even below the rate-independent limit "
              "(a powder tester's rows then cost ~1e9 steps per unit strain)");
  c->add_option("--limit-overlap", opt->limit.overlap_max,
                "the rate-independent limit's overlap scale t*^(1/n): stress rows below it and "
                "below --limit-inertial are simulated at it (docs/REGIMES.md)")
      ->check(CLI::Range(1e-6, 1e-2))
      ->capture_default_str();
  c->add_option("--limit-inertial", opt->limit.inertial_max,
                "the rate-independent limit's inertial number")
      ->check(CLI::Range(1e-6, 0.1))
      ->capture_default_str();
  c->add_option("--heldout", opt->heldout,
                "auto (the data's heldout column, else every third row) or none")
      ->capture_default_str();
  CLI::Option* jobs = c->add_option("--jobs", opt->jobs, "concurrent runs (default: cores)");
  c->add_option("--cache", opt->cache_dir,
                "run summary cache (default: OUT/runs; with --server: none, the server's cache)");
  c->add_option("--server", service->server,
                "a regimemap server, e.g. http://127.0.0.1:8080: the runs go to its queue, its "
                "workers run them and its cache answers what it has (default: run here)")
      ->excludes(jobs);
  c->add_option("--token", service->token,
                "bearer token of the server (default: $REGIMEMAP_TOKEN)");
  c->add_option("--priority", service->priority,
                "queue priority of the runs with --server: map, calibration or point")
      ->check(CLI::IsMember({"map", "calibration", "point"}))
      ->capture_default_str();
  c->add_flag("--plan", *planning,
              "instead of calibrating: propose the rows (nu, shear rate, stress-mode tau0) that "
              "would best separate the candidates, from a pilot of the data's material "
              "(OUT/plan.json, OUT/plan.csv)");
  c->add_option("--plan-rows", plan->rows, "rows the plan proposes")
      ->check(CLI::Range(3, 100))
      ->capture_default_str();
  c->add_option("--plan-noise", plan->noise, "relative measurement uncertainty the plan assumes")
      ->check(CLI::Range(0.001, 1.0))
      ->capture_default_str();
  c->add_option("--plan-load-ratios", plan->load_ratios,
                "with --plan: points of shear to failure (a shear tester's yield loci) at these "
                "sigma_S/sigma_p, each in (0, 1), comma-separated, at every stress level of the "
                "lowest rate; default: the data's own load ratios, none without such points")
      ->delimiter(',')
      ->check(CLI::Range(0.0, 1.0));
  c->add_flag("--quiet", *quiet, "no progress on stderr");
  c->add_option("--progress-file", *progress_file,
                "keep the latest progress as JSON in this file (the server polls it)");
  c->callback([opt, data, out, cands, quiet, progress_file, plan, planning, service]() {
    const calibrate::Dataset d = calibrate::read_dataset(*data);
    if (!cands->empty()) opt->candidates = split_list(*cands);
    if (opt->jobs <= 0) opt->jobs = default_jobs();
    if (!service->server.empty()) {
      service->token = worker::token_or_env(service->token);
      try {
        opt->elsewhere = worker::service_runs(*service);
      } catch (const std::invalid_argument& e) {
        throw engine::ParamError("server", e.what());
      }
    } else if (opt->cache_dir.empty()) {
      opt->cache_dir = *out + "/runs";
    }
    if (opt->particles < 50)
      throw engine::ParamError("particles",
                               "particles must be >= 50, got " + std::to_string(opt->particles));
    if (opt->max_particles < opt->particles || opt->max_particles > 100000)
      throw engine::ParamError("max-particles",
                               "max-particles must be in [particles, 100000], got " +
                                   std::to_string(opt->max_particles));
    if (opt->run_budget < 1 || opt->run_budget > 100000)
      throw engine::ParamError("run-budget", "run-budget must be in [1, 100000], got " +
                                                 std::to_string(opt->run_budget));
    const bool say = !*quiet;
    const std::string pf = *progress_file;
    opt->progress = [say, pf](const calibrate::CalibrationProgress& p) {
      if (say && !p.note.empty()) std::fprintf(stderr, "calibrate: %s\n", p.note.c_str());
      if (say && p.note.empty())
        std::fprintf(stderr, "calibrate: %-34s runs %zu (%zu executed, %zu cached) %.0f s\n",
                     p.phase.c_str(), p.runs, p.executed, p.cached, p.elapsed_seconds);
      if (!pf.empty()) {  // written whole, then renamed: a reader never sees half a file
        const nlohmann::json j = {{"phase", p.phase},
                                  {"runs", p.runs},
                                  {"executed", p.executed},
                                  {"cached", p.cached},
                                  {"elapsed_seconds", p.elapsed_seconds},
                                  {"note", p.note}};
        const std::string tmp = pf + ".tmp";
        if (FILE* f = std::fopen(tmp.c_str(), "w")) {
          std::fputs(j.dump().c_str(), f);
          std::fclose(f);
          std::rename(tmp.c_str(), pf.c_str());
        }
      }
    };
    // every evaluation as it is made, one JSON line each (docs/CALIBRATION.md): a run stopped
    // part way keeps its fits' trace. Appended, each line naming its calibration's start, so a
    // calibration started again into the same --out (a replay of a stopped one from the cache)
    // keeps the first one's trace instead of replacing it.
    std::shared_ptr<std::FILE> log;
    if (!*planning) {
      std::filesystem::create_directories(*out);
      log.reset(std::fopen((*out + "/evaluations.jsonl").c_str(), "a"), [](std::FILE* f) {
        if (f) std::fclose(f);
      });
      if (!log) throw std::runtime_error("cannot write " + *out + "/evaluations.jsonl");
      opt->evaluation_log = [log, started = utc_now_iso()](const nlohmann::json& j) {
        nlohmann::json line = j;
        line["calibration_started"] = started;
        std::fputs((line.dump() + "\n").c_str(), log.get());
        std::fflush(log.get());
      };
    }
    if (*planning) {
      const nlohmann::json p = calibrate::plan_rows(d, *opt, *plan);
      std::filesystem::create_directories(*out);
      std::ofstream(*out + "/plan.json") << p.dump(2) << "\n";
      std::ofstream csv(*out + "/plan.csv");
      csv << "mode,nu,tau0_pa,sigma_s_pa,shear_rate_s\n";
      for (const nlohmann::json& r : p["rows"])
        csv << r["mode"].get<std::string>() << "," << (r.contains("nu") ? r["nu"].dump() : "")
            << "," << (r.contains("tau0_pa") ? r["tau0_pa"].dump() : "") << ","
            << (r.contains("sigma_s_pa") ? r["sigma_s_pa"].dump() : "") << ","
            << r["shear_rate_s"].dump() << "\n";
      nlohmann::json brief = {{"rows", p["rows"].size()},
                              {"separation_noise_units", p["separation_noise_units"]},
                              {"runs", p["runs"]},
                              {"plan", *out + "/plan.csv"}};
      std::cout << brief.dump(2) << std::endl;
      return;
    }
    const nlohmann::json rep = calibrate::run_calibration(d, *opt);
    calibrate::write_report(rep, *out);
    nlohmann::json brief = {
        {"effect", rep["effect"]},
        {"parameters", rep["parameters"]},
        {"rms_log_error_before", rep["rms_log_error_before"]},
        {"rms_log_error_after", rep["rms_log_error_after"]},
        {"heldout_rms_log_error_before", rep["heldout_rms_log_error_before"]},
        {"heldout_rms_log_error_after", rep["heldout_rms_log_error_after"]},
        {"unexplained_residual", rep["unexplained_residual"]["flag"]},
        {"runs", rep["runs"]},
        {"run_budget", rep["run_budget"]},
        {"power_uniform_tau_xy_change_pct", rep["power"]["uniform_tau_xy_change_pct"]},
        {"wall_seconds", rep["wall_seconds"]},
        {"report", *out + "/report.md"}};
    std::cout << brief.dump(2) << std::endl;
  });
}

// material.liquid_content of the CSV written (docs/CALIBRATION.md)
static void add_liquid_content_option(CLI::App* c, double& liquid) {
  c->add_option("--liquid-content", liquid,
                "the material's liquid volume per solid volume, written as "
                "material.liquid_content (0: dry, no liquid-bridge candidate is fitted; above "
                "0: capillary cohesion is fitted first among equals, its bridges of volume "
                "phi_l (pi/6) / 3 d^3, as synthesize hides them)")
      ->check(CLI::Range(0.0, calibrate::kMaxLiquidContent));
}

// "load_dependent_friction=alpha (mu = mu0 (F_n/F_ref)^(alpha-1)), ..." from the table
static std::string hideable_text() {
  std::string out;
  for (const calibrate::Candidate& c : calibrate::candidate_table())
    if (c.hideable)
      out += (out.empty() ? "" : ", ") + c.name + "=" + c.parameter_name +
             (c.unit.empty() ? "" : " [" + c.unit + "]") + " (" + c.meaning + ")";
  return out;
}

void add_synthesize_command(CLI::App& app) {
  auto spec = std::make_shared<calibrate::SyntheticSpec>();
  auto material = std::make_shared<std::string>();
  auto nu = std::make_shared<std::string>();
  auto rates = std::make_shared<std::string>();
  auto hidden = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto cache = std::make_shared<std::string>();
  auto jobs = std::make_shared<int>(0);
  auto preshear = std::make_shared<std::string>();
  auto ratios = std::make_shared<std::string>();
  auto tester_export = std::make_shared<std::string>();
  auto liquid = std::make_shared<double>(NAN);
  CLI::App* c = app.add_subcommand(
      "synthesize", "make a measured-data CSV with the engine and a hidden effect (for checks)");
  c->add_option("--material", *material, "declared material preset")->required();
  c->add_option("--nu", *nu, "solid fractions, comma-separated (volume rows)");
  c->add_option("--preshear-pa", *preshear,
                "yield loci: preshear normal stresses sigma_p [Pa], comma-separated; each a "
                "preshear row and a point of shear to failure per --load-ratios (the shear-cell "
                "protocol, at every --shear-rate)");
  c->add_option("--load-ratios", *ratios,
                "with --preshear-pa: sigma_S/sigma_p of the points of shear to failure, each in "
                "(0, 1)");
  c->add_option("--tester-export", *tester_export,
                "with --preshear-pa: also write the yield loci as a tester's text export "
                "(RheoCompass layout, read by yieldlocus --export with --material)");
  c->add_option("--shear-rate", *rates,
                "shear rates [1/s], comma-separated (every nu and yield locus at each)")
      ->required();
  add_liquid_content_option(c, *liquid);
  c->add_option("--hidden", *hidden,
                "hidden effect NAME=VALUE: " + hideable_text() +
                    ", wear_drift=relative mu change over the test order, mu=true mu; "
                    "comma-separated to combine");
  c->add_option("--friction-fref", spec->friction_fref, "F_ref/(k_n d^n) of hidden friction")
      ->capture_default_str();
  c->add_option("--noise", spec->noise, "relative noise (lognormal sigma)")->capture_default_str();
  c->add_option("--noise-seed", spec->noise_seed, "noise seed")->capture_default_str();
  c->add_option("--particles", spec->particles, "particles per run")->capture_default_str();
  c->add_option("--seed", spec->seed, "seed of the runs")->capture_default_str();
  c->add_option("--packings", spec->packings,
                "each row the mean of this many packings (steady rows: seeds seed, seed + 7919, "
                "...; a level's shear test: seed, seed + 1, ..., decided on their mean trace), "
                "its stated uncertainty including their scatter over sqrt(packings)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  c->add_option("--max-strain", spec->max_strain, "strain limit per run")->capture_default_str();
  add_failure_point_options(c, spec->shear_test);  // with --preshear-pa
  c->add_option("--out", *out, "CSV to write (default: stdout)");
  c->add_option("--cache", *cache, "run summary cache directory");
  c->add_option("--jobs", *jobs, "concurrent runs (default: cores)");
  c->callback([spec, material, nu, rates, hidden, out, cache, jobs, preshear, ratios, tester_export,
               liquid]() {
    auto m = engine::material_preset(*material);
    if (!m)
      throw engine::ParamError("material",
                               "material must be one of " + engine::material_preset_names());
    spec->declared = *m;
    for (const std::string& h : split_list(*hidden)) {
      const auto eq = h.find('=');
      if (eq == std::string::npos)
        throw engine::ParamError("hidden", "hidden must be NAME=VALUE, got '" + h + "'");
      const std::string name = h.substr(0, eq);
      const double v = numbers("hidden", h.substr(eq + 1))[0];
      if (name == "mu")
        spec->true_mu = v;
      else
        spec->hidden = name, spec->hidden_value = v;
    }
    if (nu->empty() && preshear->empty())
      throw engine::ParamError("nu", "give --nu (volume rows) or --preshear-pa (yield loci)");
    if (preshear->empty() != ratios->empty())
      throw engine::ParamError("load-ratios", "--preshear-pa and --load-ratios go together");
    if (!tester_export->empty() && preshear->empty())
      throw engine::ParamError("tester-export", "--tester-export needs --preshear-pa");
    for (double g : numbers("shear-rate", *rates)) {
      if (!nu->empty())
        for (double x : numbers("nu", *nu))
          spec->conditions.push_back({engine::Mode::volume, x, 0, g});
      if (!preshear->empty())
        for (const calibrate::Condition& y : calibrate::yield_locus_conditions(
                 numbers("preshear-pa", *preshear), numbers("load-ratios", *ratios), g))
          spec->conditions.push_back(y);
    }
    batch::BatchOptions bo;
    bo.cache_dir = *cache;
    bo.jobs = *jobs > 0 ? *jobs : default_jobs();
    spec->liquid_content = *liquid;
    calibrate::Dataset d = calibrate::synthesize(*spec, bo);
    d.liquid_content = *liquid;
    const std::string csv = calibrate::dataset_to_csv(d);
    if (!tester_export->empty()) {
      std::ofstream e(*tester_export);
      e << calibrate::tester_export_text(d);
      if (!e) throw engine::ParamError("tester-export", "cannot write " + *tester_export);
    }
    if (out->empty()) {
      std::cout << csv;
    } else {
      FILE* f = std::fopen(out->c_str(), "w");
      if (!f) throw engine::ParamError("out", "cannot write " + *out);
      std::fputs(csv.c_str(), f);
      std::fclose(f);
    }
  });
}

void add_yieldlocus_command(CLI::App& app) {
  auto file = std::make_shared<std::string>();
  auto simulate = std::make_shared<bool>(false);
  auto sim = std::make_shared<YieldLocusSimulateOptions>();
  CLI::App* c = app.add_subcommand(
      "yieldlocus",
      "evaluate a powder shear tester's yield loci: cohesion, unconfined yield strength, major "
      "principal stress, flow function, phi_e and phi_lin per preshear level; or simulate the "
      "test (--simulate) in the periodic cell (docs/CALIBRATION.md)");
  c->add_option("--export", *file,
                "the tester's text export of its yield-locus report (e.g. RheoCompass)");
  c->add_flag("--simulate", *simulate,
              "simulate the shear-cell protocol: preshear at sigma_p, shear to failure at each "
              "sigma_S, replicas at independent packings");
  add_yieldlocus_simulate_options(c, *sim);
  auto to_csv = std::make_shared<std::string>();
  auto rel_u = std::make_shared<double>(0);
  c->add_option("--to-calibration-csv", *to_csv,
                "with --export, --material and --shear-rate: write every point as calibration "
                "rows: each preshear a stress row, each shear to failure a row with sigma_s_pa "
                "(docs/CALIBRATION.md)");
  auto liquid = std::make_shared<double>(NAN);
  add_liquid_content_option(c, *liquid);
  c->add_option("--rel-uncertainty", *rel_u,
                "with --to-calibration-csv: the tester's relative repeatability, the standard "
                "uncertainty of each tau_p, tau_y and bulk density (the export states none)");
  c->callback([file, simulate, sim, to_csv, rel_u, liquid]() {
    if (*simulate == !file->empty())
      throw engine::ParamError("export", "give --export FILE or --simulate, one of them");
    if (*simulate) return run_yieldlocus_simulate(*sim);
    std::ifstream in(*file);
    if (!in) throw engine::ParamError("export", "cannot read " + *file);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::vector<calibrate::YieldLocusPoints> levels;
    try {
      levels = calibrate::read_tester_export(text);
    } catch (const calibrate::ExportError& e) {
      throw engine::ParamError("export", *file + ": " + e.what());
    }
    if (!to_csv->empty()) {
      RunOptions& ro = sim->run;
      if (ro.material.empty())
        throw engine::ParamError("material", "--to-calibration-csv needs --material (one of " +
                                                 engine::material_preset_names() + ")");
      const auto m = engine::material_preset(ro.material);
      if (!m)
        throw engine::ParamError("material", "material must be one of " +
                                                 engine::material_preset_names() + "; got '" +
                                                 ro.material + "'");
      calibrate::Dataset d;
      try {
        d = calibrate::tester_rows(
            levels, *m, ro.shear_rate.empty() ? 0 : parse_positive("shear-rate", ro.shear_rate),
            *rel_u);
      } catch (const std::invalid_argument& e) {
        const std::string w = e.what();
        throw engine::ParamError(w.rfind("rel-uncertainty", 0) == 0 ? "rel-uncertainty"
                                 : w.rfind("shear-rate", 0) == 0    ? "shear-rate"
                                                                    : "export",
                                 w);
      }
      d.liquid_content = *liquid;
      std::ofstream o(*to_csv);
      o << calibrate::dataset_to_csv(d);
      if (!o) throw engine::ParamError("to-calibration-csv", "cannot write " + *to_csv);
      std::fprintf(stderr,
                   "yieldlocus: %zu preshear rows and %zu points of shear to failure written to "
                   "%s\n",
                   levels.size(), d.rows.size() - levels.size(), to_csv->c_str());
    }
    nlohmann::json out = {{"file", *file}};
    try {
      out["levels"] = calibrate::yield_loci_json(levels);
    } catch (const calibrate::ExportError& e) {
      throw engine::ParamError("export", *file + ": " + e.what());
    }
    std::cout << out.dump(2) << std::endl;
  });
}

}  // namespace regimemap::cli
