// regimemap: one executable, one subcommand per job.
#include <cstdio>
#include <iostream>

#include "calibrate/dataset.hpp"
#include "cli/commands.hpp"
#include "engine/params.hpp"

int main(int argc, char** argv) {
  CLI::App app{"regimemap: flow regimes of sheared granular materials (Campbell's elastic theory)"};
  app.require_subcommand(1);
  regimemap::cli::add_point_command(app);
  regimemap::cli::add_bench_command(app);
  regimemap::cli::add_classify_command(app);
  regimemap::cli::add_map_command(app);
  regimemap::cli::add_rheology_command(app);
  regimemap::cli::add_serve_command(app);
  regimemap::cli::add_worker_command(app);
  regimemap::cli::add_calibrate_command(app);
  regimemap::cli::add_synthesize_command(app);
  regimemap::cli::add_yieldlocus_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::RuntimeError& e) {
    return e.get_exit_code();  // a command's own exit status (e.g. 3: the run failed)
  } catch (const CLI::ParseError& e) {
    // one line naming the flag; exit 2 as the CLI contract says
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const regimemap::engine::ParamError& e) {
    std::fprintf(stderr, "error: %s: %s\n", e.field.c_str(), e.what());
    return 2;
  } catch (const regimemap::calibrate::DatasetError& e) {
    std::fprintf(stderr, "error: %s%s%s\n", e.field.empty() ? "" : e.field.c_str(),
                 e.field.empty() ? "" : ": ", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
