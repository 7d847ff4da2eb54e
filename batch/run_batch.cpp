#include "batch/run_batch.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "io/summary_json.hpp"
#include "schema/canonical.hpp"

namespace regimemap::batch {

namespace fs = std::filesystem;
using engine::RunParams;
using engine::RunSummary;

std::string cache_path(const std::string& cache_dir, const std::string& key) {
  return (fs::path(cache_dir) / (key + ".json")).string();
}

bool read_cached(const std::string& cache_dir, const std::string& key, RunSummary& out) {
  std::ifstream in(cache_path(cache_dir, key));
  if (!in) return false;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.value("key", "") != key) return false;
    out = io::summary_from_json(j);
    return true;
  } catch (const std::exception&) {
    return false;  // unreadable: run it again and overwrite
  }
}

namespace {

void write_cached(const std::string& cache_dir, const std::string& key, const RunSummary& s) {
  const std::string path = cache_path(cache_dir, key);
  std::ostringstream tid;
  tid << std::this_thread::get_id();
  const std::string tmp = path + ".tmp." + tid.str();
  {
    std::ofstream o(tmp);
    if (!o) return;  // a cache that cannot be written only costs reruns
    o << io::summary_to_json(s, key).dump(2) << "\n";
    if (!o) return;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);  // atomic: concurrent readers see the old file or the new one
  if (ec) fs::remove(tmp, ec);
}

// Relative cost of a run: particles x steps per strain (dt ~ T_bc ~ k*^(-1/(n+1))) x strain.
double cost(const RunParams& p) {
  const double n = engine::law_exponent(p);
  return p.particles * std::pow(p.kstar, 1.0 / (n + 1.0)) * (p.growth_strain + p.max_strain);
}

}  // namespace

BatchResult run_batch(const std::vector<RunParams>& runs, const BatchOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  for (const RunParams& p : runs) engine::validate(p);
  if (!opt.cache_dir.empty()) {
    std::error_code ec;
    fs::create_directories(opt.cache_dir, ec);
    if (ec || !fs::is_directory(opt.cache_dir))
      throw std::runtime_error("cannot create cache directory " + opt.cache_dir + ": " +
                               ec.message());
  }
  const std::string version = engine::engine_version();
  BatchResult res;
  res.summaries.resize(runs.size());
  res.keys.resize(runs.size());

  // distinct runs by key
  std::map<std::string, std::size_t> first;  // key -> distinct index
  std::vector<std::size_t> distinct_of(runs.size());
  std::vector<std::size_t> rep;  // distinct index -> a request index
  for (std::size_t i = 0; i < runs.size(); ++i) {
    res.keys[i] = schema::run_key(runs[i], version);
    auto [it, fresh] = first.emplace(res.keys[i], rep.size());
    if (fresh) rep.push_back(i);
    distinct_of[i] = it->second;
  }
  const std::size_t nd = rep.size();
  res.distinct = nd;
  std::vector<RunSummary> out(nd);
  std::vector<double> w(nd), frac(nd, 0.0);
  double total_cost = 0;
  for (std::size_t d = 0; d < nd; ++d) total_cost += (w[d] = cost(runs[rep[d]]));

  std::mutex mu;
  BatchProgress pr;
  pr.total = nd;
  double done_cost = 0, last_report = -1;
  auto report = [&](bool force) {  // with mu held
    if (!opt.progress) return;
    const double now = elapsed();
    if (!force && now - last_report < 0.5) return;
    last_report = now;
    pr.elapsed_seconds = now;
    pr.run_finished = force;
    double progressed = done_cost;
    for (std::size_t d = 0; d < nd; ++d) progressed += frac[d] * w[d];
    pr.eta_seconds = -1;
    if (pr.done == pr.total)
      pr.eta_seconds = 0;
    else if (progressed > 0.02 * total_cost)
      pr.eta_seconds = now * (total_cost - progressed) / progressed;
    opt.progress(pr);
  };

  // cached runs first (cheap), then the rest, most expensive first for a balanced pool
  std::vector<std::size_t> todo;
  for (std::size_t d = 0; d < nd; ++d) {
    if (!opt.cache_dir.empty() && read_cached(opt.cache_dir, res.keys[rep[d]], out[d])) {
      std::lock_guard<std::mutex> lk(mu);
      ++pr.done;
      ++pr.cached;
      if (out[d].status == "failed") ++pr.failed;
      total_cost -= w[d];
      w[d] = 0;
      continue;
    }
    todo.push_back(d);
  }
  if (opt.progress && pr.done > 0) {
    std::lock_guard<std::mutex> lk(mu);
    report(true);
  }
  std::stable_sort(todo.begin(), todo.end(),
                   [&](std::size_t a, std::size_t b) { return w[a] > w[b]; });

  // a finished run: cached (unless cancelled, or the engine threw) and counted
  auto finish = [&](std::size_t d, RunSummary s, bool cacheable, bool from_cache = false) {
    if (s.status == "failed" && s.reason == "cancelled") cacheable = false;
    if (cacheable && !opt.cache_dir.empty()) write_cached(opt.cache_dir, res.keys[rep[d]], s);
    std::lock_guard<std::mutex> lk(mu);
    out[d] = std::move(s);
    frac[d] = 0;
    done_cost += w[d];
    ++pr.done;
    ++(from_cache ? pr.cached : pr.executed);
    if (out[d].status == "failed") ++pr.failed;
    report(true);
  };

  if (opt.elsewhere && !todo.empty()) {
    std::vector<RunParams> there;
    for (std::size_t d : todo) there.push_back(runs[rep[d]]);
    std::vector<bool> seen(todo.size(), false);
    std::size_t finished = 0;
    opt.elsewhere(there, [&](std::size_t t, const RunSummary& s, bool from_cache) {
      if (t >= todo.size() || seen[t])
        throw std::logic_error(
            "the runs' executor reported run " + std::to_string(t) +
            (t >= todo.size() ? " of " + std::to_string(todo.size()) : " twice"));
      seen[t] = true;
      ++finished;
      finish(todo[t], s, s.status != "failed", from_cache);
    });
    if (finished != todo.size())
      throw std::runtime_error("the runs' executor returned with " +
                               std::to_string(todo.size() - finished) + " of " +
                               std::to_string(todo.size()) + " runs unfinished");
    todo.clear();
  }

  const Runner runner =
      opt.runner ? opt.runner : [](const RunParams& p, const engine::RunHooks& h) {
        return engine::run_point(p, h).summary;
      };
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (;;) {
      const std::size_t t = next.fetch_add(1);
      if (t >= todo.size()) return;
      const std::size_t d = todo[t];
      const RunParams& p = runs[rep[d]];
      engine::RunHooks hooks;
      const double span = p.growth_strain + p.max_strain;
      hooks.progress = [&, d, span, g = p.growth_strain](const engine::Progress& q) {
        std::lock_guard<std::mutex> lk(mu);
        const double s = q.phase == "shear" ? g + q.strain : q.strain;
        frac[d] = span > 0 ? std::clamp(s / span, 0.0, 1.0) : 0.0;
        report(false);
        return true;
      };
      RunSummary s;
      bool cacheable = true;
      try {
        s = runner(p, hooks);
      } catch (const std::exception& e) {
        s = RunSummary{};
        s.params = p;
        s.engine_version = version;
        s.status = "failed";
        s.reason = std::string("engine error: ") + e.what();
        cacheable = false;
      }
      finish(d, std::move(s), cacheable);
    }
  };
  const int jobs = std::max(1, std::min<int>(opt.jobs, static_cast<int>(todo.size())));
  if (!todo.empty()) {
    std::vector<std::thread> pool;
    for (int k = 1; k < jobs; ++k) pool.emplace_back(work);
    work();
    for (std::thread& th : pool) th.join();
  }
  for (std::size_t i = 0; i < runs.size(); ++i) res.summaries[i] = out[distinct_of[i]];
  res.executed = pr.executed;
  res.cached = pr.cached;
  res.failed = pr.failed;
  res.wall_seconds = elapsed();
  return res;
}

}  // namespace regimemap::batch
