#include "calibrate/synthetic.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "calibrate/candidates.hpp"
#include "calibrate/effects.hpp"
#include "calibrate/yield_rows.hpp"
#include "engine/random.hpp"

namespace regimemap::calibrate {

Dataset synthesize(const SyntheticSpec& s, const batch::BatchOptions& batch) {
  const std::string& h = s.hidden;
  const Candidate* hidden = h.empty() || h == "wear_drift" ? nullptr : find_candidate(h);
  if (!h.empty() && h != "wear_drift" && !(hidden && hidden->hideable)) {
    std::string names;
    for (const Candidate& c : candidate_table())
      if (c.hideable) names += c.name + ", ";
    throw engine::ParamError("hidden",
                             "hidden must be one of " + names + "or wear_drift; got '" + h + "'");
  }
  if (h == "polydispersity" && !(s.hidden_value >= 0 && s.hidden_value < 0.5))
    throw engine::ParamError("hidden", "hidden polydispersity must be in [0, 0.5), got " +
                                           std::to_string(s.hidden_value));
  const std::size_t n = s.conditions.size();
  // test order: a shuffle, so that a drift with order is unrelated to the conditions
  engine::Random rng(s.noise_seed);
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 1);
  for (std::size_t i = n; i > 1; --i)
    std::swap(order[i - 1], order[static_cast<std::size_t>(rng.uniform() * i) % i]);
  std::vector<engine::RunParams> runs;
  std::vector<std::size_t> run_of(n, 0), slot_of(n, 0);  // per condition: its run or point
  FailurePointPlan plan;
  std::size_t in_limit = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Condition& c = s.conditions[i];
    engine::Material truth = s.declared;
    if (s.true_mu >= 0) truth.mu = s.true_mu;
    if (h == "wear_drift")  // friction rises with the number of tests run before (wear)
      truth.mu *= 1.0 + s.hidden_value * ((order[i] - 0.5 * (n + 1)) / std::max<double>(1, n - 1));
    engine::RunParams p;
    p.particles = s.particles;
    p.seed = s.seed;
    p.target_se = s.target_se;
    p.max_strain = s.max_strain;
    p.threads = 1;
    if (hidden) apply_to_material(*hidden, s.hidden_value, truth, 0.0);
    set_condition(p, truth, c.mode, c.nu, c.tau0_pa, c.shear_rate);
    if (hidden) apply_to_run(*hidden, s.hidden_value, p, s.friction_fref);
    if (hidden) apply_liquid(*hidden, s.liquid_content, p);
    if (s.rate_independent_limit && engine::map_into_rate_independent_limit(p, s.limit).mapped)
      ++in_limit;
    if (c.sigma_s_pa > 0) {
      const bool level = std::any_of(s.conditions.begin(), s.conditions.end(), [&](auto& o) {
        return o.mode == engine::Mode::stress && o.sigma_s_pa == 0 && o.tau0_pa == c.tau0_pa &&
               o.shear_rate == c.shear_rate;
      });
      if (c.mode != engine::Mode::stress || !(c.sigma_s_pa < c.tau0_pa) || !level)
        throw engine::ParamError("conditions",
                                 "a point of shear to failure needs stress mode, sigma_S in (0, "
                                 "tau0) and its level's preshear among the conditions");
      slot_of[i] = plan.add(p, c.sigma_s_pa / c.tau0_pa, std::max(1, s.packings));
    } else {
      run_of[i] = runs.size();
      runs.push_back(p);
    }
  }
  // the other packings of every steady row, after the first packings' runs
  const std::size_t K = static_cast<std::size_t>(std::max(1, s.packings)), first = runs.size();
  for (std::size_t k = 1; k < K; ++k)
    for (std::size_t r = 0; r < first; ++r) {
      engine::RunParams p = runs[r];
      p.seed = s.seed + 7919 * k;
      runs.push_back(p);
    }
  const batch::BatchResult res = batch::run_batch(runs, batch);
  // per steady run and quantity (0 tau_yy, 1 tau_xy, 2 nu): the mean of ln over the packings,
  // their sd of ln and the runs' mean relative s.e.; and per quantity the sd pooled over rows
  struct Across {
    double mean_ln = 0, sd_ln = 0, se_rel = 0;
  };
  std::vector<std::array<Across, 3>> across(first);
  double pooled[3] = {0, 0, 0};
  for (std::size_t r = 0; r < first && K > 1; ++r)
    for (int q = 0; q < 3; ++q) {
      std::vector<double> v;
      Across& a = across[r][q];
      for (std::size_t k = 0; k < K; ++k) {
        const engine::RunSummary& x = res.summaries[r + k * first];
        const double val = q == 0 ? x.stress.yy : q == 1 ? x.stress.xy : x.nu;
        const double e = q == 0 ? x.stress_se.yy : q == 1 ? x.stress_se.xy : x.nu_se;
        v.push_back(std::log(val));
        a.se_rel += e / val / double(K);
      }
      a.mean_ln = std::accumulate(v.begin(), v.end(), 0.0) / double(K);
      double ss = 0;
      for (double x : v) ss += (x - a.mean_ln) * (x - a.mean_ln);
      a.sd_ln = std::sqrt(ss / double(K - 1));
      pooled[q] += a.sd_ln * a.sd_ln / double(first);
    }
  for (double& p : pooled) p = std::sqrt(p);
  const ShearTestBatch tests = run_shear_tests(plan.tests(s.shear_test), batch.cache_dir,
                                               std::max(1, batch.jobs), {}, plan.packings());
  const std::vector<engine::RunSummary> points = plan.summaries(tests.results);
  Dataset d;
  d.material = s.declared;
  d.geometry["source"] =
      "synthetic: regimemap synthesize, hidden " + (h.empty() ? "none" : h) + ", N " +
      std::to_string(s.particles) + ", seed " + std::to_string(s.seed) +
      (K > 1 ? ", each row the mean of " + std::to_string(K) + " packings" : std::string()) +
      ", noise " + std::to_string(s.noise) +
      (in_limit
           ? ", " + std::to_string(in_limit) + " rows simulated inside the rate-independent limit"
           : std::string());
  auto noisy = [&](double v) { return v * std::exp(s.noise * rng.normal()); };
  for (std::size_t i = 0; i < n; ++i) {
    const Condition& c = s.conditions[i];
    const engine::RunSummary& r = c.sigma_s_pa > 0 ? points[slot_of[i]] : res.summaries[run_of[i]];
    if (r.status == "failed")
      throw std::runtime_error("synthetic row " + std::to_string(i + 1) + " failed: " + r.reason);
    if (c.sigma_s_pa == 0)
      for (std::size_t k = 1; k < K; ++k)
        if (const auto& o = res.summaries[run_of[i] + k * first]; o.status == "failed")
          throw std::runtime_error("synthetic row " + std::to_string(i + 1) + ", packing " +
                                   std::to_string(k + 1) + ", failed: " + o.reason);
    // stress rows scale with their applied stress (right inside the limit too)
    const double unit = c.mode == engine::Mode::stress
                            ? c.tau0_pa / (r.params.tstar * r.params.kstar)
                            : engine::stress_unit_pa(s.declared, c.shear_rate);
    MeasuredRow row;
    row.line = static_cast<int>(i + 1);
    row.mode = c.mode;
    row.nu = c.nu;
    row.tau0_pa = c.tau0_pa;
    row.sigma_s_pa = c.sigma_s_pa;
    row.shear_rate = c.shear_rate;
    // uncertainty: the noise level combined with the run's own standard error, and with
    // several packings their mean's: its own s.e. and the packings' scatter over sqrt(K)
    auto u = [&](double v, double se_rel) { return v * std::hypot(s.noise, se_rel); };
    const bool steady = c.sigma_s_pa == 0;
    auto value = [&](int q, double one) {  // the row's simulated value, in run units
      return steady && K > 1 ? std::exp(across[run_of[i]][q].mean_ln) : one;
    };
    auto sim_rel = [&](int q, double one_rel) {  // its relative error
      if (!steady || K == 1) return one_rel;
      const Across& a = across[run_of[i]][q];
      const double scatter = std::max(a.sd_ln, pooled[q]);
      return std::hypot(a.se_rel, scatter) / std::sqrt(double(K));
    };
    if (steady) {  // a tester measures a point's tau_y only (its load is applied)
      row.tau_yy = noisy(value(0, r.stress.yy) * unit);
      row.tau_yy_u = u(row.tau_yy, sim_rel(0, r.stress_se.yy / r.stress.yy));
    }
    row.tau_xy = noisy(value(1, r.stress.xy) * unit);
    row.tau_xy_u = u(row.tau_xy, sim_rel(1, r.stress_se.xy / r.stress.xy));
    if (c.mode == engine::Mode::stress && steady) {
      row.nu_measured = value(2, r.nu) * std::exp(0.25 * s.noise * rng.normal());
      row.nu_u = row.nu_measured * std::hypot(0.25 * s.noise, sim_rel(2, r.nu_se / r.nu));
    }
    row.covariates["order"] = order[i];
    d.rows.push_back(row);
  }
  return d;
}

std::vector<Condition> yield_locus_conditions(const std::vector<double>& sigma_p_pa,
                                              const std::vector<double>& load_ratios,
                                              double shear_rate) {
  std::vector<Condition> out;
  for (double sp : sigma_p_pa) {
    out.push_back({engine::Mode::stress, 0, sp, shear_rate, 0});
    for (double r : load_ratios) out.push_back({engine::Mode::stress, 0, sp, shear_rate, r * sp});
  }
  return out;
}

}  // namespace regimemap::calibrate
