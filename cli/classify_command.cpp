// regimemap classify: runs a point and its neighbours in k* (k*/r, k* r; in stress mode also
// t*/r and t* r for the implied slope) and prints the classification JSON on stdout.
#include <iostream>
#include <memory>

#include "batch/run_batch.hpp"
#include "cli/commands.hpp"
#include "cli/run_options.hpp"
#include "engine/run.hpp"
#include "regime/classifier.hpp"
#include "regime/command_options.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"

namespace regimemap::cli {

void add_classify_command(CLI::App& app) {
  auto opts = std::make_shared<RunOptions>();
  auto flags = std::make_shared<regime::command::BatchFlags>();
  CLI::App* c = app.add_subcommand(
      "classify", "classify the flow regime of a point from runs at k*/r, k*, k* r; print JSON");
  add_run_options(c, *opts);
  regime::command::add_batch_options(c, *flags);
  c->add_option("--ratio", flags->ratio, "neighbour factor r in k* (and t*)")
      ->capture_default_str();
  c->callback([c, opts, flags]() {
    finish_run_options(*opts);
    engine::RunParams& p = opts->params;
    regime::command::finish_batch_options(c, p, *flags);
    engine::validate(p);
    const double r = flags->ratio;
    std::vector<engine::RunParams> runs;
    auto at_k = [&](double k) {
      engine::RunParams q = p;
      q.kstar = k;
      return q;
    };
    // neighbours snapped like map columns, so classify and map share cached runs
    runs = {at_k(regime::snap(p.kstar / r)), p, at_k(regime::snap(p.kstar * r))};
    // stress mode: t* neighbours where they are valid (t* <= 0.05)
    int t_lo = -1, t_hi = -1;
    if (p.mode == engine::Mode::stress) {
      for (double f : {1.0 / r, r}) {
        engine::RunParams q = p;
        q.tstar = regime::snap(p.tstar * f);
        try {
          engine::validate(q);
        } catch (const engine::ParamError&) {
          continue;
        }
        (f < 1 ? t_lo : t_hi) = static_cast<int>(runs.size());
        runs.push_back(q);
      }
    }
    batch::BatchOptions bo;
    bo.cache_dir = flags->cache_dir;
    bo.jobs = flags->jobs;
    bo.progress = regime::command::progress_printer("classify", flags->quiet);
    // replicas: the same runs at further seeds, replica-major after replica 0
    const std::size_t per = runs.size();
    for (int r = 1; r < flags->replicas; ++r)
      for (std::size_t i = 0; i < per; ++i) runs.push_back(regime::replica_params(runs[i], r));
    check_run_cost(runs, opts->max_cpu_hours, flags->quiet, "classify");
    const batch::BatchResult res = batch::run_batch(runs, bo);
    regime::Neighbourhood n;
    n.lower = &res.summaries[0];
    n.center = &res.summaries[1];
    n.upper = &res.summaries[2];
    if (t_lo >= 0) n.tstar_lower = &res.summaries[t_lo];
    if (t_hi >= 0) n.tstar_upper = &res.summaries[t_hi];
    for (int r = 1; r < flags->replicas; ++r) {
      const engine::RunSummary* s = &res.summaries[r * per];
      n.more.lower.push_back(s);
      n.more.center.push_back(s + 1);
      n.more.upper.push_back(s + 2);
      if (t_lo >= 0) n.more.tstar_lower.push_back(s + t_lo);
      if (t_hi >= 0) n.more.tstar_upper.push_back(s + t_hi);
    }
    const regime::Classification cl = regime::classify(n, flags->thresholds);
    nlohmann::json j = regime::classification_to_json(cl);
    j["thresholds"] = regime::thresholds_to_json(flags->thresholds);
    j["replicas"] = flags->replicas;
    j["batch"] = {{"runs", res.distinct},
                  {"executed", res.executed},
                  {"cached", res.cached},
                  {"failed", res.failed},
                  {"wall_seconds", res.wall_seconds}};
    std::cout << j.dump(2) << std::endl;
    if (cl.regime == regime::Regime::failed) throw CLI::RuntimeError(3);
  });
}

}  // namespace regimemap::cli
