// The calibration loop: its phases in order (run), and the entry points calibration.hpp declares.
#include "calibrate/calibration.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "calibrate/calibrator.hpp"

namespace regimemap::calibrate {

using engine::RunParams;
using nlohmann::json;

RunParams run_settings(const CalibrationOptions& o) {
  RunParams p;
  p.particles = o.particles;
  p.seed = o.seed;
  p.target_se = o.target_se;
  p.max_strain = o.max_strain;
  p.min_blocks = o.min_blocks;
  p.block_strain = o.block_strain;
  p.threads = 1;
  return p;
}

namespace internal {

void Calibrator::split_rows() {
  const std::size_t R = data_.rows.size();
  for (const std::string& c : opt_.candidates) make_model(c);  // names checked before any run
  if (opt_.heldout != "auto" && opt_.heldout != "none")
    throw engine::ParamError("heldout", "heldout must be auto or none, got '" + opt_.heldout + "'");
  // held-out rows: the data's column, else every third row in condition order
  bool column = false;
  for (const MeasuredRow& r : data_.rows) column = column || r.heldout >= 0;
  std::vector<std::size_t> order(R);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    const MeasuredRow &x = data_.rows[a], &y = data_.rows[b];
    const double vx = x.mode == engine::Mode::volume ? x.nu : x.tau0_pa;
    const double vy = y.mode == engine::Mode::volume ? y.nu : y.tau0_pa;
    return std::tie(x.mode, x.shear_rate, vx) < std::tie(y.mode, y.shear_rate, vy);
  });
  for (std::size_t k = 0; k < R; ++k) {
    const std::size_t i = order[k];
    bool held = false;
    if (opt_.heldout == "auto") held = column ? data_.rows[i].heldout == 1 : (R >= 4 && k % 3 == 1);
    (held ? heldout_rows_ : fit_rows_).push_back(i);
  }
  std::sort(fit_rows_.begin(), fit_rows_.end());
  std::sort(heldout_rows_.begin(), heldout_rows_.end());
  if (fit_rows_.size() < 2)
    throw engine::ParamError("rows", "calibration needs at least 2 rows to fit");
}

json Calibrator::run() {
  split_rows();
  reserved_ = probe_runs();
  Loop loop;
  loop_ = &loop;          // a row raised within a fit patches what the loop holds (raise_rows)
  plan_budget(loop);      // 0. the budget, planned before any run (calibration_budget.cpp)
  settle_baseline(loop);  // 1. the declared properties at every row; 2. the error model
  fit_base(loop);         // 3. mu alone
  rescatter_at_base_fit(loop);  // the error model again where the fits start (error_model.cpp)
  screen(loop);                 // 4. which candidates the residual points to (selection.cpp)
  fit_candidates(loop);         // 5. mu and each screened candidate's parameter
  refit_after_raises(loop);     // a step at the new N for each model fitted before a raise
  choose(loop);                 // 6. the adoption rules (selection.cpp)
  // the probe of the rate-independent limit, at the chosen model (its run was kept since the plan)
  loop.limit = limit_report(loop.chosen >= 0 ? loop.fits[loop.chosen] : loop.fb);
  json out = report(loop);  // 7. the verdict on what is left (calibration_report.cpp)
  loop_ = nullptr;
  return out;
}

// 1. baseline: the declared properties at every row, at two packings; 2. the error model
void Calibrator::settle_baseline(Loop& loop) {
  const std::size_t RR = all_runs();  // one evaluation of every row, in runs
  const std::size_t C = opt_.candidates.size();
  const int lo_steps = loop.lo_steps;
  const std::size_t R = data_.rows.size();
  phase_ = "baseline";
  Model base = make_model("base");
  const std::vector<double> declared = {data_.material.mu};
  std::vector<std::size_t> all = fit_rows_;
  all.insert(all.end(), heldout_rows_.begin(), heldout_rows_.end());
  Evaluation e_all = evaluate(base, {declared}, all)[0];
  if (!e_all.ok) throw std::runtime_error(declared_failure(e_all.failure));
  row_particles_.assign(R, opt_.particles);
  row_packings_.assign(R, 1);
  Evaluation e_rep;
  std::vector<std::size_t> aside;
  // the error model may take what the budget leaves after the baseline's second packing and
  // the loop's least (the base fit and one candidate probed and fitted)
  const long error_cap = budget_left() - static_cast<long>(RR) -
                         static_cast<long>(base_fit_runs(lo_steps)) -
                         static_cast<long>(C > 0 ? candidate_fit_runs(lo_steps) : 0);
  const json scatter_report = measure_scatter(base, declared, all, e_all, e_rep, error_cap, aside);
  if (!aside.empty()) {
    auto drop = [&](std::vector<std::size_t>& rows) {
      std::erase_if(rows, [&](std::size_t i) {
        return std::find(aside.begin(), aside.end(), i) != aside.end();
      });
    };
    std::vector<RunSummary> runs_all, runs_rep;
    for (std::size_t k = 0; k < all.size(); ++k)
      if (std::find(aside.begin(), aside.end(), all[k]) == aside.end()) {
        runs_all.push_back(e_all.runs[k]);
        if (e_rep.ok) runs_rep.push_back(e_rep.runs[k]);
      }
    drop(fit_rows_);
    drop(heldout_rows_);
    drop(all);
    if (fit_rows_.size() < 2) {
      const std::string what =
          "fewer than 2 rows to fit are left once the rows whose simulation error stays above " +
          fmt(opt_.max_row_noise, 2) + " in ln are set aside (" +
          scatter_report["rows_set_aside"].dump() + ")";
      if (error_model_shortfall_ > 0)  // a larger budget would have settled them
        throw engine::ParamError("run_budget",
                                 "run_budget " + std::to_string(opt_.run_budget) +
                                     " cannot settle the error model: " + what + "; --run-budget " +
                                     std::to_string(opt_.run_budget + error_model_shortfall_) +
                                     " would give them their packings and particles");
      throw std::runtime_error(what + "; a larger --max-particles may settle them");
    }
    e_all = compare(all, runs_all);
    if (e_rep.ok) e_rep = compare(all, runs_rep);
  }
  loop.all = all;
  const Evaluation e0 = subset(loop, e_all, fit_rows_);
  const Evaluation h0 =
      heldout_rows_.empty()
          ? Evaluation{}
          : pair_mean(subset(loop, e_all, heldout_rows_),
                      e_rep.ok ? subset(loop, e_rep, heldout_rows_) : Evaluation{});
  {
    double lf = 0, lo = 0;
    for (std::size_t k = 0; k < e_all.runs.size(); ++k) {
      const RunSummary& s = e_all.runs[k];
      const double to_real = limit_factor(s, all[k]);
      lf += std::log(std::max(1e-300, to_real * s.contact_force_mean / s.params.kstar));
      lo += std::log(
          std::max(1e-12, std::pow(to_real, 1.0 / data_.material.exponent) * s.overlap_mean));
    }
    scales_.force_ref = std::exp(lf / e_all.runs.size());
    scales_.overlap_ref = std::exp(lo / e_all.runs.size());
  }
  const json diagnosis_before = diagnose(e_all, all, e_all.runs);
  loop.e_all = std::move(e_all);
  loop.e_rep = std::move(e_rep);
  loop.e0 = e0;
  loop.h0 = h0;
  loop.scatter_report = scatter_report;
  loop.diagnosis_before = diagnosis_before;
}

// the runs of `e` (one per row of loop.all) at `rows`, compared there
Evaluation Calibrator::subset(const Loop& loop, const Evaluation& e,
                              const std::vector<std::size_t>& rows) const {
  const std::vector<std::size_t>& all = loop.all;
  std::vector<RunSummary> s;
  for (std::size_t i : rows)
    s.push_back(e.runs[std::find(all.begin(), all.end(), i) - all.begin()]);
  return compare(rows, s);
}

// 3. base fit: mu alone, with as many steps as leave the screening and two full fits
void Calibrator::fit_base(Loop& loop) {
  const std::size_t C = opt_.candidates.size();
  const int lo_steps = loop.lo_steps, hi_steps = loop.hi_steps;
  const Model base = make_model("base");
  const std::vector<double> declared = {data_.material.mu};
  const Evaluation& e0 = loop.e0;
  phase_ = "base fit";
  // its steps leave every candidate at least its least fit (which the screening then spends
  // in the residual's order), and two of them two steps: on the weak-rolling set five base
  // steps (whose chi2 at one mu varied 25.4 to 60.6 with the run noise) left the third
  // candidate, the true one, one step
  const long after_base = std::max(
      static_cast<long>(std::min<std::size_t>(C, 2) * candidate_fit_runs(std::min(2, hi_steps))),
      static_cast<long>(C * candidate_fit_runs(lo_steps)));
  const int base_steps = affordable_steps([&](int s) { return base_fit_runs(s); }, after_base);
  Fit fb = fit(base, declared, e0, Eigen::MatrixXd(), base_steps);
  loop.base_steps = base_steps;
  loop.n = e0.r.size();
  final_eval(fb);
  loop.hb = heldout_eval(fb, &loop.hb_a, &loop.hb_b);
  loop.fb = std::move(fb);
  settle_pairs(loop.fb, loop.hb_a, loop.hb_b);  // rows bistable at its result (error_model.cpp)
}

// A fitted row raised after a model's fit (it flipped within a later fit, or its packings
// disagreed at a model's result) leaves that model's parameters fitted at the row's old N,
// while the models fitted after the raise saw the new one: those would gain over it what its
// own parameters would have gained too (on the +-30% size-spread set the friction fit's raise
// of line 12 gave load-dependent friction delta QAICc -16.2 against a base fit refitted
// nowhere; on the worked example, N 250 seed 2, the raise of lines 13 and 14 at the friction
// fit's result left it at -4.6 against a base fit that had not moved either). So each such
// model takes one Gauss-Newton step from its result at the new N, after the candidates; it
// replaces the result where its chi2 is lower, with its second packing and held-out pair. The
// base fit's runs for it are kept from the raise on (every candidate is compared with it);
// a candidate's are taken where the budget leaves them, and the note says what happened.
bool Calibrator::refit_at_new_n(Fit& f, Evaluation& held, Evaluation& held_a, Evaluation& held_b) {
  f.rows_raised_after = false;
  if (!f.eval.ok || f.J.cols() != static_cast<long>(f.theta.size())) return false;
  const std::string who = f.model.name == "base" ? "base fit again" : "candidate fits again";
  phase_ = who + " (rows raised after it)";
  const Eigen::VectorXd w = f.eval.sigma.array().inverse().square();
  const Eigen::VectorXd d = gauss_newton_step(f.J, w, f.eval.r);
  std::vector<double> th = f.theta;
  for (std::size_t k = 0; k < th.size(); ++k)
    if (std::isfinite(d[k]) && (w.array() * f.J.col(k).array().square()).sum() > 0)
      th[k] += std::clamp(d[k], -2 * std::abs(f.model.params[k].step),
                          2 * std::abs(f.model.params[k].step));
  th = clamp(f.model, th);
  bool moved = false;
  for (std::size_t k = 0; k < th.size(); ++k) moved = moved || std::abs(th[k] - f.theta[k]) > 1e-9;
  if (!moved) {
    f.note += "rows raised after it: its Gauss-Newton step at the new N is zero; ";
    return false;
  }
  Evaluation e = evaluate(f.model, {th}, fit_rows_)[0];
  ++f.iterations;
  f.trace.push_back(
      {{"theta", th}, {"chi2", e.ok ? json(e.chi2) : json(nullptr)}, {"after_rows_raised", true}});
  if (e.ok) f.seen.emplace_back(th, e);
  if (!e.ok || e.chi2 >= f.eval.chi2) {
    f.note += "rows raised after it: its step to " + json(th).dump() + " at the new N did not " +
              "lower chi2 (" + (e.ok ? fmt(e.chi2, 4) : e.failure) + " against " +
              fmt(f.eval.chi2, 4) + "); ";
    return false;
  }
  f.note += "rows raised after it: refitted at the new N, " + json(f.theta).dump() + " -> " +
            json(th).dump() + " (chi2 " + fmt(f.eval.chi2, 4) + " -> " + fmt(e.chi2, 4) + "); ";
  f.theta = th;
  f.eval = std::move(e);
  final_eval(f);
  held = heldout_eval(f, &held_a, &held_b);
  standard_errors(f);
  return true;
}

void Calibrator::refit_after_raises(Loop& loop) {
  if (loop.fb.rows_raised_after) {
    reserved_ -= base_refit_runs();  // kept since the raise (raise_rows)
    refit_at_new_n(loop.fb, loop.hb, loop.hb_a, loop.hb_b);
  }
  for (std::size_t k = 0; k < loop.fits.size(); ++k) {
    Fit& f = loop.fits[k];
    if (!f.rows_raised_after || !f.rejected_early.empty()) continue;
    if (budget_left() < static_cast<long>(base_refit_runs())) {
      f.note += "rows raised after it: not refitted at the new N (needs " +
                std::to_string(base_refit_runs()) + " runs, " +
                std::to_string(std::max(0L, budget_left())) + " left); ";
      f.rows_raised_after = false;
      continue;
    }
    refit_at_new_n(f, loop.held[k], loop.held_a[k], loop.held_b[k]);
  }
}

// held-out rows at two packings (the same two for every model): a choice that rests on a
// few rows must not rest on one chaotic realisation of each
Evaluation Calibrator::heldout_eval(const Fit& f, Evaluation* a, Evaluation* b) {
  if (heldout_rows_.empty()) return Evaluation{};
  phase_ = "held-out";
  Evaluation one = evaluate(f.model, {f.theta}, heldout_rows_)[0];
  Evaluation two = evaluate(f.model, {f.theta}, heldout_rows_, kReplicateSeedShift)[0];
  Evaluation mean = pair_mean(one, two);
  if (a) *a = std::move(one);
  if (b) *b = std::move(two);
  return mean;
}

// The fit's own evaluation is the best of its trials, so the luckiest realisation of the
// run noise; the criterion takes the mean of it and another packing at the same parameters
// (the same second packing for every model: common random numbers across candidates). The
// second packing alone never entered the fit: the candidates' evidence is taken there.
void Calibrator::final_eval(Fit& f) {
  phase_ = "final evaluations";
  f.second = evaluate(f.model, {f.theta}, fit_rows_, kReplicateSeedShift)[0];
  f.final = pair_mean(f.eval, f.second);
}

// 5. full fits: mu and the effect's parameter, from the base fit with the effect off (mu's
// sensitivity carries over; the effect's is probed), the base fit's points beside it
void Calibrator::fit_candidates(Loop& loop) {
  const int lo_steps = loop.lo_steps;
  const Fit& fb = loop.fb;
  const long n = loop.n;
  const double base_p = loop.base_p;
  std::vector<Screen>& screens = loop.screens;
  const std::vector<std::size_t>& fit_order = loop.fit_order;
  std::vector<Fit>& fits = loop.fits;
  std::vector<Evaluation>& held = loop.held;
  std::vector<std::size_t>& fit_screen = loop.fit_screen;
  for (std::size_t pos = 0; pos < fit_order.size(); ++pos) {
    Screen& s = screens[fit_order[pos]];
    if (!s.reason.empty()) continue;  // set aside by an effect fitted before (rescreen_after)
    // the steps the budget leaves this fit once the next candidate's least is kept for it
    // (reserved only where both fit: otherwise the next is not fitted anyway, and the runs
    // kept for it would only cut this fit short)
    const long next_least = static_cast<long>(candidate_fit_runs(lo_steps));
    const long next =
        pos + 1 < fit_order.size() && budget_left() >= 2 * next_least ? next_least : 0;
    if (budget_left() < static_cast<long>(candidate_fit_runs(lo_steps))) {
      s.reason = "not fitted: the budget left (" + std::to_string(std::max(0L, budget_left())) +
                 " runs) is less than a fit (" + std::to_string(candidate_fit_runs(lo_steps)) +
                 "); --run-budget " +
                 std::to_string(opt_.run_budget + candidate_fit_runs(lo_steps) -
                                std::max(0L, budget_left())) +
                 " would fit it";
      continue;
    }
    phase_ = "candidate fits";
    step_ = s.name;
    Model m = make_model(s.name);
    std::vector<double> th0 = {fb.theta[0], m.params[1].start};
    Eigen::MatrixXd J0 = Eigen::MatrixXd::Constant(n, 2, NAN);
    J0.col(0) = fb.J.col(0);  // mu's sensitivity carries over: the effect starts switched off
    Seen seen0;
    for (const auto& [th, e] : fb.seen)  // the base fit's points are this model's, effect off
      if (th != fb.theta) seen0.push_back({{th[0], m.params[1].start}, e});
    const int steps = affordable_steps([&](int st) { return candidate_fit_runs(st); }, next);
    // effects that start "off" reproduce the base fit exactly; restitution and exponent start
    // at the declared values, which is the base fit too
    Fit f = fit(m, th0, fb.eval, J0, steps, seen0);
    // a fit whose own verdict rejects it cannot be adopted whatever another packing shows:
    // its evaluations there would only take the runs the next candidate needs
    const OwnVerdict own = own_verdict(f);
    if (own.at_bound)
      f.rejected_early = "its parameter ends on a bound of its range";
    else if (std::isfinite(own.z_off) && own.z_off < opt_.adopt_min_parameter_z)
      f.rejected_early = own.off_reason(opt_.adopt_min_parameter_z);
    Evaluation a, b;
    if (f.rejected_early.empty()) {
      final_eval(f);
      held.push_back(heldout_eval(f, &a, &b));
    } else {
      f.rejected_early += "; its second packing and held-out rows were not run (" +
                          std::to_string(nf() + 2 * nh()) + " runs left to the next candidate)";
      held.push_back(Evaluation{});
    }
    loop.held_a.push_back(std::move(a));
    loop.held_b.push_back(std::move(b));
    fits.push_back(std::move(f));
    fit_screen.push_back(fit_order[pos]);
    settle_pairs(fits.back(), loop.held_a.back(), loop.held_b.back());
    s.fitted = true;
    s.reason = s.pattern.empty() ? "fitted: the base fit's residual is not consistent with the "
                                   "errors (p " +
                                       fmt(base_p, 2) + ")"
                                 : "fitted: the residual shows " + s.pattern + " (|t| " +
                                       fmt(s.pattern_t, 2) + ")";
    if (!s.placed.empty()) s.reason += "; " + s.placed;
    step_.clear();
    rescreen_after(loop, pos);
  }
}

}  // namespace internal

nlohmann::json evaluate_declared(const Dataset& data, const CalibrationOptions& options) {
  internal::Calibrator c(data, options);
  return c.declared_rows();
}

nlohmann::json run_calibration(const Dataset& data, const CalibrationOptions& options) {
  internal::Calibrator c(data, options);
  return c.run();
}

}  // namespace regimemap::calibrate
