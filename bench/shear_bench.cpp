#include "bench/shear_bench.hpp"

#include <malloc.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <memory>
#include <numeric>
#include <string>
#include <thread>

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

namespace {

// Wall time of steady-shear steps for each thread count, after a warm-up strain.
struct SteadyShearTiming {
  long steps = 0;  // timed steps, in `rounds` blocks that take turns with the other counts
  int rounds = 1;
  double seconds = 0;
  double ns_per_particle_step = 0;       // median over the blocks
  double ns_per_particle_step_best = 0;  // fastest block
  // more than one thread: median over rounds of the one-thread time over this one (0: no
  // one-thread case); and, for the largest count, the same ratio for that many independent
  // one-thread copies run at once (the machine's own limit)
  double speedup = 0, speedup_ceiling = 0;
  double steps_per_neighbor_build = 0, pairs_per_particle = 0, coordination = 0, dt = 0;
  int threads = 1;
};

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

// One start-up, a warm-up strain, then about `steps` timed steps for each thread count in
// interleaved blocks; before_copies runs once before the ceiling's copies exist.
std::vector<SteadyShearTiming> time_steady_shear(const engine::RunParams& prm, double warmup_strain,
                                                 long steps, const std::vector<int>& threads,
                                                 const std::function<void()>& before_copies) {
  using clock = std::chrono::steady_clock;
  std::unique_ptr<engine::ShearCell> cell = engine::start_shear_cell(prm);
  cell->step(
      static_cast<long>(std::ceil(warmup_strain / (cell->shear_rate() * cell->time_step()))));
  // The thread counts take turns in rounds of short blocks, so a slow spell of a shared machine
  // falls on all of them alike and the ratios of one round compare like with like.
  const int rounds = static_cast<int>(std::clamp(steps / 200, 1L, 5L));
  const long block = std::max(1L, steps / rounds);
  const long settle = std::max(1L, block / 10);  // caches and thread pool after a switch
  const int copies = *std::max_element(threads.begin(), threads.end());
  // as many independent one-thread copies as the largest thread count, run at once: their
  // combined rate over one copy's is the best speed-up this machine can give (cores that
  // slow each other down, shared caches, a host's other tenants), with no sharing of data
  if (before_copies) before_copies();
  std::vector<std::unique_ptr<engine::ShearCell>> twins;
  for (int c = 0; copies > 1 && c < copies; ++c) twins.push_back(cell->clone());
  for (auto& t : twins) t->set_threads(1);
  std::vector<std::vector<double>> sec(threads.size());
  std::vector<double> sec_copies;
  std::vector<long> builds(threads.size(), 0);
  for (int r = 0; r < rounds; ++r) {
    for (std::size_t q = 0; q < threads.size(); ++q) {
      cell->set_threads(threads[q]);
      cell->step(settle);
      const long builds0 = cell->neighbor_builds();
      const auto t0 = clock::now();
      cell->step(block);
      sec[q].push_back(std::chrono::duration<double>(clock::now() - t0).count());
      builds[q] += cell->neighbor_builds() - builds0;
    }
    if (copies > 1) {
      for (auto& t : twins) t->step(settle);
      const auto t0 = clock::now();
      std::vector<std::thread> run;
      for (auto& t : twins) run.emplace_back([&t, block] { t->step(block); });
      for (auto& th : run) th.join();
      sec_copies.push_back(std::chrono::duration<double>(clock::now() - t0).count());
    }
  }
  const double coordination = cell->measured_coordination();
  const auto one = std::find(threads.begin(), threads.end(), 1);
  std::vector<SteadyShearTiming> out;
  for (std::size_t q = 0; q < threads.size(); ++q) {
    SteadyShearTiming t;
    t.threads = threads[q];
    t.steps = block * rounds;
    t.rounds = rounds;
    t.seconds = std::accumulate(sec[q].begin(), sec[q].end(), 0.0);
    const double per = 1e9 / (double(block) * prm.particles);
    t.ns_per_particle_step = per * median_of(sec[q]);
    t.ns_per_particle_step_best = per * *std::min_element(sec[q].begin(), sec[q].end());
    if (one != threads.end() && threads[q] > 1) {
      std::vector<double> ratio, ceiling;
      const auto& s1 = sec[one - threads.begin()];
      for (int r = 0; r < rounds; ++r) ratio.push_back(s1[r] / sec[q][r]);
      t.speedup = median_of(ratio);
      if (threads[q] == copies) {
        for (int r = 0; r < rounds; ++r) ceiling.push_back(copies * s1[r] / sec_copies[r]);
        t.speedup_ceiling = median_of(ceiling);
      }
    }
    t.steps_per_neighbor_build =
        builds[q] > 0 ? double(t.steps) / double(builds[q]) : double(t.steps);
    t.coordination = coordination;
    t.pairs_per_particle = cell->pairs_per_particle();
    t.dt = cell->time_step();
    out.push_back(t);
  }
  return out;
}

}  // namespace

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
    // the unit cost of the traffic between threads, taken next to the case (the host drifts)
    const bool several =
        std::any_of(o.threads.begin(), o.threads.end(), [](int t) { return t > 1; });
    const double latency_ns = several ? core_to_core_latency_ns() : 0.0;
    const auto timings =
        time_steady_shear(p, warm, o.steps, o.threads, [&rss_one] { rss_one = peak_rss_mb(); });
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
