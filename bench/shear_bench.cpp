#include "bench/shear_bench.hpp"

#include <malloc.h>
#include <sys/resource.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <string>

#include "bench/core_latency.hpp"
#include "engine/run.hpp"

namespace regimemap::bench {

double peak_rss_mb() {
  // VmHWM follows reset_peak_rss(); ru_maxrss would keep the peak of earlier cases
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // kB
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;  // Linux reports kB
}

void reset_peak_rss() {
  malloc_trim(0);  // hand the freed heap of earlier cases back first, so it is not counted
  std::ofstream("/proc/self/clear_refs") << "5";  // Linux: reset the peak RSS to the current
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
    if (o.skin > 0) p.skin = o.skin;
    if (o.tstar > 0) {
      p.mode = engine::Mode::stress;
      p.tstar = o.tstar;
    }
    // a stress-controlled cell first compacts from nu = 0.3 (about 5 strain units)
    const double warm = o.tstar > 0 ? std::max(o.warmup_strain, 6.0) : o.warmup_strain;
    reset_peak_rss();    // each case its own peak (cases run one after another)
    double rss_one = 0;  // before the ceiling's copies exist: the memory of one simulation
    engine::TimingPlan plan;
    plan.warmup_strain = warm;
    plan.steps = o.steps;
    plan.threads = o.threads;
    plan.before_copies = [&rss_one] { rss_one = peak_rss_mb(); };
    // the unit cost of the traffic between threads, taken next to the case (the host drifts)
    const bool several =
        std::any_of(o.threads.begin(), o.threads.end(), [](int t) { return t > 1; });
    const double latency_ns = several ? core_to_core_latency_ns() : 0.0;
    const auto timings = engine::time_steady_shear(p, plan);
    for (const auto& t : timings) {
      nlohmann::json j;
      const std::string where = o.tstar > 0 ? " t*=" + std::to_string(o.tstar).substr(0, 7)
                                            : " nu=" + std::to_string(c.nu).substr(0, 4);
      j["case"] = c.law + "/" + c.tangential + where + " N=" + std::to_string(c.particles) +
                  " T=" + std::to_string(t.threads);
      j["law"] = c.law;
      j["tangential"] = c.tangential;
      j["mode"] = o.tstar > 0 ? "stress" : "volume";
      if (o.tstar > 0)
        j["tstar"] = o.tstar;
      else
        j["nu"] = c.nu;
      j["kstar"] = o.kstar;
      j["skin"] = p.skin;
      j["particles"] = c.particles;
      j["threads"] = t.threads;
      j["steps"] = t.steps;
      j["rounds"] = t.rounds;
      j["ns_per_particle_step"] = t.ns_per_particle_step;
      j["ns_per_particle_step_best"] = t.ns_per_particle_step_best;
      if (t.speedup > 0) j["speedup"] = t.speedup;
      if (t.threads > 1 && latency_ns > 0) j["core_to_core_latency_ns"] = latency_ns;
      if (t.speedup_ceiling > 0) {
        j["speedup_ceiling"] = t.speedup_ceiling;
        j["share_of_ceiling"] = t.speedup / t.speedup_ceiling;
      }
      j["particle_steps_per_second"] = 1e9 / t.ns_per_particle_step;
      j["steps_per_neighbor_build"] = t.steps_per_neighbor_build;
      j["pairs_per_particle"] = t.pairs_per_particle;
      j["coordination"] = t.coordination;
      j["dt"] = t.dt;
      j["peak_rss_mb"] = rss_one;
      on_record(j);
    }
  }
}

}  // namespace regimemap::bench
