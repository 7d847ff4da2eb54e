// calibrate --plan (the rows that would best separate the candidates, from a pilot of the
// declared properties and each candidate's probe) and the declared properties' rows.
#include <algorithm>
#include <cmath>
#include <numeric>

#include "calibrate/calibrator.hpp"
#include "calibrate/effects.hpp"
#include "calibrate/yield_rows.hpp"

namespace regimemap::calibrate::internal {

json Calibrator::plan(std::size_t n_rows, double noise) {
  const std::size_t R = data_.rows.size();
  for (const std::string& c : opt_.candidates) make_model(c);
  fit_rows_.resize(R);
  std::iota(fit_rows_.begin(), fit_rows_.end(), 0);
  row_particles_.assign(R, opt_.particles);
  row_packings_.assign(R, 1);
  phase_ = "plan baseline";
  Model base = make_model("base");
  const double mu = data_.material.mu;
  const std::vector<Quantity> q = quantities(fit_rows_);
  // ln of each simulated quantity, NaN where the run failed (a condition some model cannot
  // hold, e.g. cohesion at a low controlled stress: that row leaves the plan)
  auto ln_values = [&](const Evaluation& e) {
    Eigen::VectorXd v(q.size());
    for (std::size_t k = 0; k < q.size(); ++k) {
      const RunSummary& run = e.runs[q[k].row];
      const double sim =
          run.status == "failed" ? NAN : simulated(run, data_.rows[q[k].row], q[k].what).first;
      v[k] = sim > 0 ? std::log(sim) : NAN;
    }
    return v;
  };
  const Evaluation e0 = evaluate(base, {{mu}}, fit_rows_)[0];
  const Eigen::VectorXd ln0 = ln_values(e0);
  {
    double lf = 0, lo = 0;
    int n = 0;
    for (std::size_t k = 0; k < e0.runs.size(); ++k) {
      const RunSummary& s = e0.runs[k];
      if (s.status == "failed") continue;
      const double to_real = limit_factor(s, fit_rows_[k]);
      lf += std::log(std::max(1e-300, to_real * s.contact_force_mean / s.params.kstar));
      lo += std::log(
          std::max(1e-12, std::pow(to_real, 1.0 / data_.material.exponent) * s.overlap_mean));
      ++n;
    }
    if (n == 0) throw std::runtime_error("plan: the declared properties fail at every grid row");
    scales_.force_ref = std::exp(lf / n);
    scales_.overlap_ref = std::exp(lo / n);
  }
  // sensitivities: the change of ln value for one probe step of mu and of each candidate
  std::vector<std::string> names = {"mu"};
  std::vector<Eigen::VectorXd> sens;
  std::vector<double> steps;
  phase_ = "plan mu";
  const double mu_step = base.params[0].step;
  std::vector<Evaluation> evals = {e0};  // every pilot evaluation, for the reasons of failures
  evals.push_back(evaluate(base, {{mu + mu_step}}, fit_rows_)[0]);
  sens.push_back(ln_values(evals.back()) - ln0);
  steps.push_back(mu_step);
  for (const std::string& c : opt_.candidates) {
    phase_ = "plan " + c;
    const Model m = make_model(c);
    const Parameter& ep = m.params[1];
    const double probe = std::clamp(ep.start + ep.step, ep.lo, ep.hi);
    names.push_back(c);
    evals.push_back(evaluate(m, {{mu, probe}}, fit_rows_)[0]);
    sens.push_back(ln_values(evals.back()) - ln0);
    steps.push_back(probe - ep.start);
  }
  // rows where some model failed leave the pool
  std::vector<std::size_t> pool;
  json dropped = json::array();
  for (std::size_t i : fit_rows_) {
    std::string who;
    for (std::size_t k = 0; k < q.size(); ++k)
      if (q[k].row == i)
        for (std::size_t c = 0; c < sens.size(); ++c)
          if (!std::isfinite(sens[c][k]) && who.find(names[c]) == std::string::npos)
            who += (who.empty() ? "" : ", ") + names[c];
    if (who.empty()) {
      pool.push_back(i);
    } else {
      const MeasuredRow& r = data_.rows[i];
      std::string reason;  // the first failed run's
      for (const Evaluation& e : evals)
        if (reason.empty() && e.runs[i].status == "failed") reason = e.runs[i].reason;
      json dj = {{"mode", r.mode == engine::Mode::volume ? "volume" : "stress"},
                 {"nu", r.nu},
                 {"tau0_pa", r.tau0_pa},
                 {"shear_rate_s", r.shear_rate},
                 {"failed_for", who},
                 {"reason", reason}};
      if (is_failure_point(r)) dj["sigma_s_pa"] = r.sigma_s_pa;
      dropped.push_back(dj);
    }
  }
  // noise per quantity: the measurement's (assumed) and the run's own error, doubled for the
  // scatter between packings
  Eigen::VectorXd w(q.size());
  for (std::size_t k = 0; k < q.size(); ++k) {
    const RunSummary& run = e0.runs[q[k].row];
    const auto [sim, se] = run.status == "failed" ? std::pair<double, double>{1.0, 0.0}
                                                  : simulated(run, data_.rows[q[k].row], q[k].what);
    const double b = sim > 0 ? se / sim : 0.0;
    const double m = q[k].what == "nu" ? 0.25 * noise : noise;  // a fraction is measured finer
    w[k] = 1.0 / (m * m + 2.0 * b * b);
  }
  // separation of a design (a set of rows): for every candidate c and every alternative a
  // (none, or another candidate), how many noise units of c's probe-sized pattern are left
  // once mu and a's parameter are refit: sqrt of the weighted residual of s_c projected off
  // span{s_mu, s_a}. The design's score is the smallest of these.
  auto separation = [&](const std::vector<std::size_t>& rows, json* detail) {
    std::vector<long> idx;
    for (std::size_t k = 0; k < q.size(); ++k)
      if (std::find(rows.begin(), rows.end(), q[k].row) != rows.end()) idx.push_back(k);
    auto take = [&](const Eigen::VectorXd& v) {
      Eigen::VectorXd o(idx.size());
      for (std::size_t i = 0; i < idx.size(); ++i) o[i] = v[idx[i]] * std::sqrt(w[idx[i]]);
      return o;
    };
    double worst = kInf;
    for (std::size_t c = 1; c < names.size(); ++c)
      for (std::size_t a = 0; a < names.size(); ++a) {
        if (a == c) continue;
        Eigen::MatrixXd B(idx.size(), a == 0 ? 1 : 2);
        B.col(0) = take(sens[0]);
        if (a != 0) B.col(1) = take(sens[a]);
        const Eigen::VectorXd y = take(sens[c]);
        const Eigen::VectorXd fit = B * B.colPivHouseholderQr().solve(y);
        const double t = (y - fit).norm();
        worst = std::min(worst, t);
        if (detail)
          (*detail).push_back({{"candidate", names[c]},
                               {"against", a == 0 ? "none (mu refit)" : names[a] + " (and mu)"},
                               {"noise_units", t}});
      }
    return worst;
  };
  // greedy forward selection of rows. A point of shear to failure comes with its level's
  // preshear row (the point is measured after it, and the calibration refuses a point without
  // it); the pair counts two rows of the design.
  auto with_level = [&](std::vector<std::size_t> d, std::size_t i) {
    if (is_failure_point(data_.rows[i])) {
      const std::size_t pre = preshear_row_of(data_, i);
      if (std::find(d.begin(), d.end(), pre) == d.end()) d.push_back(pre);
    }
    d.push_back(i);
    return d;
  };
  std::vector<std::size_t> chosen;
  const std::size_t want = std::min(n_rows, pool.size());
  while (chosen.size() < want) {
    double best = -1;
    std::vector<std::size_t> pick;
    for (std::size_t i : pool) {
      const std::vector<std::size_t> d = with_level(chosen, i);
      if (d.size() > want) continue;
      if (std::any_of(d.begin(), d.end(), [&](std::size_t r) {
            return std::find(pool.begin(), pool.end(), r) == pool.end() &&
                   std::find(chosen.begin(), chosen.end(), r) == chosen.end();
          }))
        continue;  // its preshear row left the pool (some model failed there)
      const double sc = separation(d, nullptr);
      if (sc > best) best = sc, pick = d;
    }
    if (pick.empty()) break;
    for (std::size_t r : pick)
      if (const auto it = std::find(pool.begin(), pool.end(), r); it != pool.end()) pool.erase(it);
    chosen = std::move(pick);
  }
  json out;
  auto row_json = [&](std::size_t i) {
    const MeasuredRow& r = data_.rows[i];
    json e = {{"mode", r.mode == engine::Mode::volume ? "volume" : "stress"},
              {"shear_rate_s", r.shear_rate},
              {"kstar", e0.runs[i].params.kstar}};
    if (r.mode == engine::Mode::volume)
      e["nu"] = r.nu;
    else
      e["tau0_pa"] = r.tau0_pa;
    if (is_failure_point(r)) e["sigma_s_pa"] = r.sigma_s_pa, e["load_ratio"] = load_ratio(r);
    json sj = json::object();
    for (std::size_t k = 0; k < q.size(); ++k)
      if (q[k].row == i && q[k].what == "tau_xy")
        for (std::size_t c = 0; c < names.size(); ++c)
          sj[names[c]] = std::isfinite(sens[c][k]) ? json(sens[c][k]) : json(nullptr);
    e["tau_xy_ln_change_per_probe"] = sj;  // of a point of shear to failure: of tau_y
    return e;
  };
  json rows = json::array(), grid = json::array();
  for (std::size_t i : chosen) rows.push_back(row_json(i));
  // every grid row with its changes, so a user sees why the design is what it is
  for (std::size_t i : fit_rows_) {
    json e = row_json(i);
    e["proposed"] = std::find(chosen.begin(), chosen.end(), i) != chosen.end();
    grid.push_back(e);
  }
  out["grid"] = grid;
  json detail = json::array();
  out["rows"] = rows;
  out["separation_noise_units"] = separation(chosen, &detail);
  out["separation"] = detail;
  json probes = json::object();
  for (std::size_t c = 0; c < names.size(); ++c) probes[names[c]] = steps[c];
  out["probe_steps"] = probes;
  out["rows_dropped"] = dropped;
  out["noise"] = noise;
  out["grid_rows"] = R;
  out["runs"] = runs_;
  out["particles"] = opt_.particles;
  out["engine_version"] = engine::engine_version();
  return out;
}

json Calibrator::declared_rows() {
  split_rows();
  phase_ = "baseline";
  std::vector<std::size_t> all(data_.rows.size());
  std::iota(all.begin(), all.end(), 0);
  const Evaluation e = evaluate(make_model("base"), {{data_.material.mu}}, all)[0];
  json out = {{"runs", runs_},
              {"executed", executed_},
              {"cached", cached_},
              {"shear_tests", shear_phase_tests_[phase_]},
              {"shear_test_stages", shear_phase_stages_[phase_]}};
  if (!e.ok) {
    out["failure"] = e.failure;
    return out;
  }
  const std::vector<Quantity> q = quantities(all);
  json rows = json::array();
  for (std::size_t k = 0; k < q.size(); ++k) {
    const MeasuredRow& r = data_.rows[q[k].row];
    json j = {{"line", r.line},
              {"quantity", is_failure_point(r) ? "tau_y" : q[k].what},
              {"measured", q[k].measured},
              {"simulated", simulated(e.runs[q[k].row], r, q[k].what).first},
              {"residual", e.r[k]},
              {"sigma", e.sigma[k]},
              {"sim_rel_se", e.sim_rel_se[k]}};
    if (is_failure_point(r)) j["sigma_s_pa"] = r.sigma_s_pa;
    rows.push_back(j);
  }
  out["rows"] = rows;
  return out;
}

}  // namespace regimemap::calibrate::internal

namespace regimemap::calibrate {

using engine::RunParams;
using nlohmann::json;

nlohmann::json plan_rows(const Dataset& data, const CalibrationOptions& options,
                         const PlanOptions& plan) {
  // points of shear to failure (a shear tester's yield loci), added below at every stress level
  // of the lowest rate (testers shear slowly): at the load ratios asked for, else at the data's
  // own; checked before any run
  std::vector<double> ratios = plan.load_ratios;
  if (ratios.empty())
    for (const MeasuredRow& r : data.rows)
      if (is_failure_point(r)) ratios.push_back(load_ratio(r));
  std::sort(ratios.begin(), ratios.end());
  ratios.erase(std::unique(ratios.begin(), ratios.end(),
                           [](double a, double b) { return std::abs(a - b) < 1e-6; }),
               ratios.end());
  for (double lr : ratios)
    if (!(lr > 0 && lr < 1))
      throw engine::ParamError(
          "plan_load_ratios",
          "a load ratio sigma_S/sigma_p must lie in (0, 1), got " + std::to_string(lr));
  // the grid: nu over the flow map's range and tau0 over 1.5 decades about the stress of the
  // baseline at nu 0.57, each at the lowest, middle and highest shear rate of the data (or at
  // 10, 31.6, 100 1/s without rows)
  std::vector<double> rates;
  for (const MeasuredRow& r : data.rows) rates.push_back(r.shear_rate);
  std::sort(rates.begin(), rates.end());
  if (rates.empty())
    rates = {10, 31.6, 100};
  else
    rates = {rates.front(), std::sqrt(rates.front() * rates.back()), rates.back()};
  rates.erase(std::unique(rates.begin(), rates.end(),
                          [](double a, double b) { return std::abs(a - b) < 1e-9 * b; }),
              rates.end());
  Dataset grid;
  grid.material = data.material;
  grid.header = data.header;
  // sigma_s > 0: a point of shear to failure at sigma_s of the level at tau0
  auto add = [&](engine::Mode mode, double nu, double tau0, double g, double sigma_s = 0) {
    MeasuredRow r;
    r.line = static_cast<int>(grid.rows.size()) + 1;  // the grid's own numbering
    r.mode = mode;
    r.nu = nu;
    r.tau0_pa = tau0;
    r.sigma_s_pa = sigma_s;
    r.shear_rate = g;
    r.tau_yy = r.tau_xy = 1.0;  // placeholders: the plan compares simulations with each other
    r.tau_yy_u = r.tau_xy_u = plan.noise;
    if (mode == engine::Mode::stress && sigma_s == 0)  // a tester reads no fraction at failure
      r.nu_measured = 0.5, r.nu_u = 0.25 * plan.noise * 0.5;
    grid.rows.push_back(r);
  };
  for (double g : rates)
    for (double nu : plan.nu) add(engine::Mode::volume, nu, 0, g);
  // the stress scale: the baseline at nu 0.57 and the middle rate (the same run as the grid's,
  // so the cache serves it again there)
  double tau_ref = 0;
  {
    const double g = rates[rates.size() / 2];
    engine::RunParams rp = run_settings(options);  // the base model's run at this condition
    set_condition(rp, data.material, engine::Mode::volume, 0.57, 0, g);
    batch::BatchOptions bo;
    bo.cache_dir = options.cache_dir;
    bo.runner = options.runner;
    bo.elsewhere = options.elsewhere;
    const batch::BatchResult res = batch::run_batch({rp}, bo);
    if (!res.summaries.empty() && res.summaries[0].status != "failed")
      tau_ref = res.summaries[0].stress.yy * engine::stress_unit_pa(data.material, g);
  }
  const std::vector<double> levels = {0.1, 0.316, 1.0, 3.16};  // times tau_ref
  if (tau_ref > 0)
    for (double g : rates)
      for (double f : levels) add(engine::Mode::stress, 0, f * tau_ref, g);
  if (tau_ref > 0)
    for (double f : levels)
      for (double lr : ratios)
        add(engine::Mode::stress, 0, f * tau_ref, rates.front(), lr * f * tau_ref);
  internal::Calibrator c(grid, options);
  json out = c.plan(plan.rows, plan.noise);
  out["tau_ref_pa"] = tau_ref;
  out["shear_rates_s"] = rates;
  out["load_ratios"] = ratios;
  return out;
}

}  // namespace regimemap::calibrate
