#include "bench/shear_bench.hpp"

#include <sys/resource.h>

#include <functional>

#include "engine/run.hpp"

namespace regimemap::bench {

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // Linux reports kB
}

void run_bench(const BenchOptions& o, const std::function<void(const nlohmann::json&)>& on_record) {
  std::vector<BenchCase> cases;
  for (const auto& law : o.laws) {
    // Hertz runs with its Mindlin tangential spring (the default for n != 1)
    const std::string tangential = law == "linear" ? "linear_history" : "mindlin";
    for (int n : o.particles)
      for (double nu : o.nu) cases.push_back({law, tangential, nu, n});
  }
  for (const auto& c : cases) {
    engine::RunParams p;
    p.law = c.law;
    p.tangential = c.tangential;
    p.nu = c.nu;
    p.particles = c.particles;
    p.kstar = o.kstar;
    p.mu = o.mu;
    p.eps = o.eps;
    p.threads = o.threads.front();
    const auto timings = engine::time_steady_shear(p, o.warmup_strain, o.steps, o.threads);
    for (const auto& t : timings) {
      nlohmann::json j;
      j["case"] = c.law + "/" + c.tangential + " nu=" + std::to_string(c.nu).substr(0, 4) +
                  " N=" + std::to_string(c.particles) + " T=" + std::to_string(t.threads);
      j["law"] = c.law;
      j["tangential"] = c.tangential;
      j["nu"] = c.nu;
      j["kstar"] = o.kstar;
      j["particles"] = c.particles;
      j["threads"] = t.threads;
      j["steps"] = t.steps;
      j["ns_per_particle_step"] = t.ns_per_particle_step;
      j["particle_steps_per_second"] = 1e9 / t.ns_per_particle_step;
      j["steps_per_neighbor_build"] = t.steps_per_neighbor_build;
      j["pairs_per_particle"] = t.pairs_per_particle;
      j["coordination"] = t.coordination;
      j["dt"] = t.dt;
      j["peak_rss_mb"] = peak_rss_mb();
      on_record(j);
    }
  }
}

}  // namespace regimemap::bench
