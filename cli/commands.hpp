// Subcommands of the regimemap executable; each hands its work to its layer.
#pragma once
#include <CLI/CLI.hpp>

namespace regimemap::cli {

void add_point_command(CLI::App& app);
void add_bench_command(CLI::App& app);
void add_classify_command(CLI::App& app);    // regime/ layer
void add_map_command(CLI::App& app);         // regime/ layer
void add_rheology_command(CLI::App& app);    // regime/ layer
void add_serve_command(CLI::App& app);       // server/ layer
void add_worker_command(CLI::App& app);      // worker/ layer
void add_calibrate_command(CLI::App& app);   // calibrate/ layer
void add_synthesize_command(CLI::App& app);  // calibrate/ layer
void add_yieldlocus_command(CLI::App& app);  // calibrate/ layer

}  // namespace regimemap::cli
