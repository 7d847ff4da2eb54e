// Subcommands of the regimemap executable; each hands its work to its layer.
#pragma once
#include <CLI/CLI.hpp>

namespace regimemap::cli {

void add_point_command(CLI::App& app);
void add_bench_command(CLI::App& app);

}  // namespace regimemap::cli
