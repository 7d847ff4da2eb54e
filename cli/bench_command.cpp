// regimemap bench: steady-shear throughput; JSON lines on stdout, a table on stderr.
#include <cstdio>
#include <iostream>
#include <memory>

#include "bench/shear_bench.hpp"
#include "cli/commands.hpp"

namespace regimemap::cli {

void add_bench_command(CLI::App& app) {
  auto o = std::make_shared<bench::BenchOptions>();
  CLI::App* c = app.add_subcommand("bench", "measure ns per particle-step of steady shear");
  c->add_option("--particles", o->particles, "particle counts (default 1000 8000)")->delimiter(',');
  c->add_option("--threads", o->threads, "thread counts (default 1 2)")->delimiter(',');
  c->add_option("--law", o->laws, "laws (default linear hertz)")->delimiter(',');
  c->add_option("--nu", o->nu, "solid fractions (default 0.6 0.5)")->delimiter(',');
  c->add_option("--kstar", o->kstar, "stiffness (default 1e5)");
  c->add_option("--steps", o->steps, "timed steps per case (default 4000)");
  c->add_option("--tstar", o->tstar, "controlled-stress cases at this t* instead of fixed nu");
  c->add_option("--skin", o->skin, "Verlet skin / d (default: the engine's)");
  c->callback([o]() {
    bool header = false;  // printed with the first record: an invalid case prints its error alone
    bench::run_bench(*o, [&header](const nlohmann::json& j) {
      if (!header)
        std::fprintf(stderr, "%-40s %10s %10s %12s %8s %8s %8s %10s %8s\n", "case", "ns/p-step",
                     "best", "p-steps/s", "speedup", "ceiling", "core ns", "steps/nbr", "RSS MB");
      header = true;
      std::cout << j.dump() << std::endl;
      auto opt = [&](const char* k) { return j.contains(k) ? j[k].get<double>() : 0.0; };
      std::fprintf(stderr, "%-40s %10.1f %10.1f %12.3g %8.2f %8.2f %8.0f %10.0f %8.1f\n",
                   j["case"].get<std::string>().c_str(), j["ns_per_particle_step"].get<double>(),
                   j["ns_per_particle_step_best"].get<double>(),
                   j["particle_steps_per_second"].get<double>(), opt("speedup"),
                   opt("speedup_ceiling"), opt("core_to_core_latency_ns"),
                   j["steps_per_neighbor_build"].get<double>(), j["peak_rss_mb"].get<double>());
    });
  });
}

}  // namespace regimemap::cli
