// Throughput of steady shear (regimemap bench): cases, and one JSON record per case.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace regimemap::bench {

struct BenchCase {
  std::string law;         // linear | hertz
  std::string tangential;  // linear_history | mindlin
  double nu;
  int particles;
};

struct BenchOptions {
  std::vector<int> particles{1000, 8000};
  std::vector<double> nu{0.6, 0.5};
  std::vector<std::string> laws{"linear", "hertz"};
  std::vector<int> threads{1, 2};
  double kstar = 1e5, mu = 0.5, eps = 0.7;
  double tstar = 0;  // > 0: controlled-stress cases at this t* (nu then only labels the case)
  double skin = 0;   // > 0: Verlet skin / d; otherwise the engine's default
  long steps = 4000;
  double warmup_strain = 1.0;
};

// Runs every case; calls on_record with each JSON record as soon as it is measured.
void run_bench(const BenchOptions& o, const std::function<void(const nlohmann::json&)>& on_record);

// Peak resident set size of this process since the last reset_peak_rss() (or its start), MB.
double peak_rss_mb();
void reset_peak_rss();

}  // namespace regimemap::bench
