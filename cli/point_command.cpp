// regimemap point: one run at one point; prints the run summary JSON on stdout.
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <memory>

#include "cli/commands.hpp"
#include "cli/run_options.hpp"
#include "engine/run.hpp"
#include "io/run_file.hpp"
#include "io/summary_json.hpp"
#include "schema/canonical.hpp"

namespace regimemap::cli {

void add_point_command(CLI::App& app) {
  auto opts = std::make_shared<RunOptions>();
  auto out = std::make_shared<std::string>();
  auto quiet = std::make_shared<bool>(false);
  CLI::App* c = app.add_subcommand("point", "run one steady-shear point and print its summary");
  add_run_options(c, *opts);
  c->add_option("--out", *out, "write the HDF5 run file (and an .xdmf sidecar) here");
  c->add_flag("--quiet", *quiet, "no progress on stderr");
  c->callback([opts, out, quiet]() {
    finish_run_options(*opts);
    const engine::RunParams& p = opts->params;
    engine::validate(p);
    engine::RunHooks hooks;
    const bool tty = isatty(STDERR_FILENO);
    if (!*quiet) {
      hooks.progress = [tty](const engine::Progress& pr) {
        std::fprintf(stderr, "%s%s strain %.1f/%.0f  rel.se yy %.3f xy %.3f%s", tty ? "\r" : "",
                     pr.phase.c_str(), pr.strain, pr.max_strain, pr.rel_se_yy, pr.rel_se_xy,
                     tty ? "   " : "\n");
        return true;
      };
    }
    const engine::RunResult r = engine::run_point(p, hooks);
    if (!*quiet && tty) std::fprintf(stderr, "\n");
    const std::string key = schema::run_key(p, r.summary.engine_version);
    const nlohmann::json j = io::summary_to_json(r.summary, key);
    if (!out->empty()) io::write_run_file(*out, r, j.dump(), schema::canonical_params_string(p));
    std::cout << j.dump(2) << std::endl;
    if (r.summary.status == "failed") throw CLI::RuntimeError(3);
  });
}

}  // namespace regimemap::cli
