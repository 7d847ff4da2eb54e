// Command-line pieces shared by `regimemap classify` and `regimemap map` (header only, used by
// cli/classify_command.cpp and cli/map_command.cpp; the regime libraries do not include it).
#pragma once
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "batch/run_batch.hpp"
#include "engine/params.hpp"
#include "regime/classifier.hpp"
#include "regime/flow_map.hpp"

namespace regimemap::regime::command {

// Options of the runs, the pool and the thresholds that both commands take.
struct BatchFlags {
  std::string cache_dir;
  int jobs = 0;  // 0: the machine's cores / threads per run
  bool quiet = false;
  double ratio = kNeighbourRatio;
  int replicas = kDefaultReplicas;  // seeds per run (replica_seed, flow_map.hpp)
  Thresholds thresholds;
};

inline void add_batch_options(CLI::App* c, BatchFlags& f) {
  c->add_option("--cache", f.cache_dir, "reuse and store run summaries in DIR as <key>.json");
  c->add_option("--jobs", f.jobs, "concurrent runs (default: cores / threads per run)");
  c->add_flag("--quiet", f.quiet, "no progress on stderr");
  c->add_option("--replicas", f.replicas,
                "run every point and neighbour at R seeds (independent packings), 1.." +
                    std::to_string(kMaxReplicas) +
                    "; replica 0 at --seed, replica r at seed + r * 0x9E3779B97F4A7C15 mod 2^63")
      ->capture_default_str();
  Thresholds& t = f.thresholds;
  c->add_option("--quasistatic-slope", t.quasistatic_slope,
                "slope above which a point is elastic-quasistatic")
      ->capture_default_str();
  c->add_option("--inertial-slope", t.inertial_slope, "slope below which a point is inertial")
      ->capture_default_str();
  c->add_option("--collisional-ratio", t.collisional_contact_time_ratio,
                "t_c/T_bc above which an inertial point is non-collisional")
      ->capture_default_str();
  c->add_option("--uncertain-se", t.uncertain_se,
                "evidence within this many s.e. of a threshold is uncertain")
      ->capture_default_str();
}

// Threads per run: --threads when given, else 1 (the pool runs J runs at once instead).
inline void finish_batch_options(CLI::App* c, engine::RunParams& p, BatchFlags& f) {
  if (c->get_option("--threads")->count() == 0) p.threads = 1;
  if (f.jobs < 0)
    throw engine::ParamError("jobs", "jobs must be >= 1, got " + std::to_string(f.jobs));
  if (f.jobs == 0) {
    const int cores = std::max(1u, std::thread::hardware_concurrency());
    f.jobs = std::max(1, cores / std::max(1, p.threads));
  }
  if (f.replicas < 1 || f.replicas > kMaxReplicas)
    throw engine::ParamError("replicas", "replicas must be an integer in [1, " +
                                             std::to_string(kMaxReplicas) + "], got " +
                                             std::to_string(f.replicas));
  if (!(f.ratio > 1) || !std::isfinite(f.ratio))
    throw engine::ParamError("ratio", "ratio must be > 1, got " + std::to_string(f.ratio));
  if (!(f.thresholds.inertial_slope < f.thresholds.quasistatic_slope))
    throw engine::ParamError("inertial-slope", "inertial-slope must be below quasistatic-slope");
  if (!(f.thresholds.collisional_contact_time_ratio > 0))
    throw engine::ParamError("collisional-ratio", "collisional-ratio must be > 0");
  if (!(f.thresholds.uncertain_se >= 0))
    throw engine::ParamError("uncertain-se", "uncertain-se must be >= 0");
}

inline std::string duration(double s) {
  if (!(s >= 0)) return "?";
  char b[32];
  const long t = std::lround(s);
  if (t >= 3600)
    std::snprintf(b, sizeof b, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  else if (t >= 60)
    std::snprintf(b, sizeof b, "%ldm%02lds", t / 60, t % 60);
  else
    std::snprintf(b, sizeof b, "%lds", t);
  return b;
}

// Progress on stderr: one \r-updated line on a terminal, a line per finished run otherwise.
inline std::function<void(const batch::BatchProgress&)> progress_printer(const std::string& what,
                                                                         bool quiet) {
  if (quiet) return {};
  const bool tty = isatty(STDERR_FILENO);
  return [what, tty](const batch::BatchProgress& p) {
    if (!tty && !p.run_finished) return;
    std::fprintf(stderr, "%s%s: %zu/%zu runs done (%zu cached, %zu failed), %s elapsed, ETA %s%s",
                 tty ? "\r" : "", what.c_str(), p.done, p.total, p.cached, p.failed,
                 duration(p.elapsed_seconds).c_str(), duration(p.eta_seconds).c_str(),
                 tty ? "   " : "\n");
    if (tty && p.done == p.total) std::fprintf(stderr, "\n");
  };
}

// Fails early (before hours of runs) when an output file cannot be written.
inline void check_writable(const std::string& field, const std::string& path) {
  if (path.empty()) return;
  std::ofstream o(path, std::ios::app);
  if (!o) throw engine::ParamError(field, "cannot write " + path);
}

inline void write_file(const std::string& path, const std::string& text) {
  std::ofstream o(path, std::ios::trunc);
  o << text;
  if (!o) throw std::runtime_error("cannot write " + path);
}

}  // namespace regimemap::regime::command
