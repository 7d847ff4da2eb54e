// The error model: the simulation's scatter between independent packings at every row,
// settled before any fit.
#include <algorithm>
#include <cmath>

#include "calibrate/calibrator.hpp"

namespace regimemap::calibrate::internal {

namespace {

bool raised_to_the_end(bool failure_point, int packings, int particles, int max_particles) {
  return failure_point ? packings >= kShearTestPackings : particles >= max_particles;
}

}  // namespace

std::string Calibrator::set_aside_reason(std::size_t i, const std::string& what, double sim_sd,
                                         double stated) const {
  const bool point = is_failure_point(data_.rows[i]);
  const int K = row_packings_.empty() ? 1 : row_packings_[i];
  const bool at_end = raised_to_the_end(point, K, row_particles_[i], opt_.max_particles);
  return "its packings scatter by " + fmt(sim_sd, 2) + " in ln (" + what +
         ") at N = " + std::to_string(row_particles_[i]) +
         (point ? ", " + std::to_string(K) + " packings per shear test" : "") + ": stated noise " +
         fmt(stated, 2) + " above the bound " + fmt(opt_.max_row_noise, 2) +
         (at_end
              ? (point ? " at the most packings a test gets" : " at --max-particles")
              : (point ? " (more packings need more budget)" : " (a larger N needs more budget)"));
}

// Settled before any fit (no candidate is fitted against errors the loop knows are
// unsettled). Every row at two packings (seed shifts 0 and 1); a row whose two disagree beyond
// their batch-means errors (3 s.e. in some quantity) gets two more; a row whose packings
// scatter by more than max_packing_sd in ln (bistable near jamming: one packing jams, the
// other flows), or whose stated noise exceeds max_row_noise, is rerun at 4x N (two packings),
// up to max_particles, in up to two rounds; a point of shear to failure, with its level, at
// kShearTestPackings packings per shear test instead, once. All within `cap` runs (what the budget
// leaves after the loop's least). A row whose stated noise stays above max_row_noise is set aside
// with its reason (returned in `set_aside`). Sets scatter_, row_particles_; e_all and e_rep
// (packing at shift 1) get the rows' new runs.
json Calibrator::measure_scatter(const Model& base, const std::vector<double>& declared,
                                 const std::vector<std::size_t>& all, Evaluation& e_all,
                                 Evaluation& e_rep, long cap, std::vector<std::size_t>& set_aside) {
  phase_ = "baseline";
  const std::vector<Quantity> q = quantities(all);
  // (row, quantity) -> per packing: ln value and the run's relative s.e.
  std::map<std::pair<std::size_t, std::string>, std::vector<std::pair<double, double>>> v;
  auto add = [&](const Evaluation& e, const std::vector<std::size_t>& rows) {
    const std::vector<Quantity> qq = quantities(rows);
    for (std::size_t k = 0; k < qq.size(); ++k)
      v[{qq[k].row, qq[k].what}].push_back({e.r[k], e.sim_rel_se[k]});
  };
  add(e_all, all);
  e_rep = evaluate(base, {declared}, all, kReplicateSeedShift)[0];
  json out = {{"seeds", {opt_.seed, opt_.seed + kReplicateSeedShift}}};
  if (!e_rep.ok) {
    out["failure"] = e_rep.failure;
    return out;
  }
  add(e_rep, all);
  phase_ = "error model";
  const long runs_at_start = static_cast<long>(runs_);
  auto cap_left = [&]() { return cap - (static_cast<long>(runs_) - runs_at_start); };
  auto rows_where = [&](auto&& pred) {
    std::vector<std::size_t> rows;
    for (std::size_t i : all) {
      bool hit = false;
      for (const Quantity& qq : q)
        if (qq.row == i) hit = hit || pred(i, qq, v[{i, qq.what}]);
      if (hit) rows.push_back(i);
    }
    return rows;
  };
  auto ln_sd = [](const std::vector<std::pair<double, double>>& x) {
    double m = 0, s2 = 0;
    for (auto& [r, _] : x) m += r / x.size();
    for (auto& [r, _] : x) s2 += (r - m) * (r - m) / (x.size() - 1);
    return std::sqrt(s2);
  };
  json notes = json::array();
  std::size_t more_packings = 0, more_particles = 0;  // rows that got them
  const std::vector<std::size_t> disagree =
      rows_where([](std::size_t, const Quantity&, const auto& x) {
        return std::abs(x[0].first - x[1].first) > 3.0 * std::hypot(x[0].second, x[1].second);
      });
  if (!disagree.empty()) {
    if (static_cast<long>(2 * disagree.size()) > cap_left())
      error_model_shortfall_ += 2 * disagree.size() - std::max(0L, cap_left());
    if (static_cast<long>(2 * disagree.size()) <= cap_left()) {
      for (std::uint64_t j : {2, 3}) {
        const Evaluation e = evaluate(base, {declared}, disagree, j * kReplicateSeedShift)[0];
        if (e.ok) add(e, disagree);
      }
      more_packings = disagree.size();
    } else {
      notes.push_back("no budget for more packings at " + std::to_string(disagree.size()) +
                      " disagreeing rows (they need " + std::to_string(2 * disagree.size()) +
                      " runs, " + std::to_string(std::max(0L, cap_left())) + " left)");
    }
  }
  // kappa per quantity, shrunk towards the median of all quantities' (robust to the few rows
  // that scatter; with 2 packings one row's estimate has 1 degree of freedom); the stated
  // noise of a quantity is sqrt(u_meas^2 + kappa s_run^2)
  json rows;
  double kappa_pool = 1;
  auto settle = [&]() {
    scatter_.clear();
    std::vector<double> raw;
    std::map<std::pair<std::size_t, std::string>, std::pair<double, int>> est;
    for (auto& [key, x] : v) {
      if (x.size() < 2) continue;
      double b2 = 0;
      for (auto& [_, b] : x) b2 += b * b / x.size();
      const double sd = ln_sd(x);
      const double k = b2 > 0 ? sd * sd / b2 : 1.0;
      raw.push_back(std::max(1.0, k));
      est[key] = {k, static_cast<int>(x.size())};
    }
    kappa_pool = 1;
    if (!raw.empty()) {
      std::nth_element(raw.begin(), raw.begin() + raw.size() / 2, raw.end());
      kappa_pool = raw[raw.size() / 2];
    }
    kappa_pool_ = kappa_pool;
    rows = json::array();
    for (std::size_t i : all) {
      json rj = {{"line", data_.rows[i].line}, {"particles", row_particles_[i]}};
      if (is_failure_point(data_.rows[i])) rj["packings_per_shear_test"] = row_packings_[i];
      double worst = 0;
      for (const Quantity& qq : q) {
        if (qq.row != i) continue;
        auto it = est.find({i, qq.what});
        if (it == est.end()) continue;
        const auto [k, n] = it->second;
        const auto& x = v[{i, qq.what}];
        double b2 = 0;
        for (auto& [_, b] : x) b2 += b * b / x.size();
        const double sd = ln_sd(x);
        const Scatter sc = shrunk_scatter(sd * sd * (n - 1), n - 1, b2, kappa_pool, n);
        scatter_[{i, qq.what}] = sc;
        const double meas = qq.u / qq.measured;
        const double stated = std::hypot(meas, sc.rel_sd);
        worst = std::max(worst, stated);
        rj["packings"] = n;
        rj[qq.what] = {{"kappa", sc.kappa},         {"kappa_row", k},
                       {"sim_rel_sd", sc.rel_sd},   {"packing_ln_sd", ln_sd(x)},
                       {"measurement_rel_u", meas}, {"stated_noise", stated}};
      }
      rj["stated_noise"] = worst;
      rows.push_back(rj);
    }
  };
  settle();
  auto sim_sd = [&](std::size_t i, const Quantity& qq) {
    const auto it = scatter_.find({i, qq.what});
    return it == scatter_.end() ? 0.0 : it->second.rel_sd;
  };
  auto stated_noise = [&](std::size_t i, const Quantity& qq) {
    return std::hypot(qq.u / qq.measured, sim_sd(i, qq));
  };
  // the simulation's error is what more packings or particles can lower: a row is too noisy
  // when its stated noise is above the bound and the simulation's part of it is the larger
  // (a measurement uncertain by 13% is the data's own error, not the loop's to settle)
  auto too_noisy = [&](std::size_t i, const Quantity& qq) {
    return stated_noise(i, qq) > opt_.max_row_noise && sim_sd(i, qq) > qq.u / qq.measured;
  };
  for (int round = 0; round < 2; ++round) {
    std::vector<std::size_t> bigger =
        rows_where([&](std::size_t i, const Quantity& qq, const auto& x) {
          return (x.size() >= 2 && ln_sd(x) > opt_.max_packing_sd) || too_noisy(i, qq);
        });
    // a point of shear to failure gets more packings, not particles, and its whole level with it
    // (one test): its packing scatter is structural (0.146 in ln at N 250, 0.164 at N 1000) and
    // its peak moves with N (calibrate/measurements/yield_point_n/)
    for (std::size_t n = 0, n0 = bigger.size(); n < n0; ++n)
      if (is_failure_point(data_.rows[bigger[n]]))
        for (std::size_t j : all)
          if (is_failure_point(data_.rows[j]) &&
              preshear_row_of(data_, j) == preshear_row_of(data_, bigger[n]) &&
              std::find(bigger.begin(), bigger.end(), j) == bigger.end())
            bigger.push_back(j);
    std::erase_if(bigger, [&](std::size_t i) {
      return raised_to_the_end(is_failure_point(data_.rows[i]), row_packings_[i], row_particles_[i],
                               opt_.max_particles);
    });
    if (bigger.empty()) break;
    // every later run at these rows is a larger one; the budget counts runs
    if (static_cast<long>(2 * bigger.size()) > cap_left()) {
      error_model_shortfall_ += 2 * bigger.size() - std::max(0L, cap_left());
      notes.push_back("no budget for more particles at " + std::to_string(bigger.size()) +
                      " bistable or noisy rows (they need " + std::to_string(2 * bigger.size()) +
                      " runs, " + std::to_string(std::max(0L, cap_left())) + " left)");
      break;
    }
    for (std::size_t i : bigger) {
      if (is_failure_point(data_.rows[i]))
        row_packings_[i] = kShearTestPackings;
      else
        row_particles_[i] = std::min(opt_.max_particles, 4 * row_particles_[i]);
      for (const Quantity& qq : q)
        if (qq.row == i) v[{i, qq.what}].clear();
    }
    const Evaluation b0 = evaluate(base, {declared}, bigger)[0];
    const Evaluation b1 = evaluate(base, {declared}, bigger, kReplicateSeedShift)[0];
    if (!b0.ok || !b1.ok)
      throw std::runtime_error(declared_failure(b0.ok ? b1.failure : b0.failure));
    add(b0, bigger);
    add(b1, bigger);
    e_all = with_runs(e_all, all, bigger, b0);
    e_rep = with_runs(e_rep, all, bigger, b1);
    more_particles += bigger.size();
    settle();
  }
  // rows whose stated noise is still above the bound leave the fit, with the reason
  json aside = json::array();
  std::size_t above_measurement = 0;
  for (std::size_t k = 0; k < all.size(); ++k) {
    const std::size_t i = all[k];
    double worst = 0, sim_worst = 0, meas_of_worst = 0;
    std::string what;
    for (const Quantity& qq : q) {
      if (qq.row != i) continue;
      const double sim = sim_sd(i, qq);
      if (sim > qq.u / qq.measured) ++above_measurement;
      if (too_noisy(i, qq) && stated_noise(i, qq) > worst)
        worst = stated_noise(i, qq), what = qq.what, sim_worst = sim,
        meas_of_worst = qq.u / qq.measured;
    }
    if (worst == 0) continue;
    set_aside.push_back(i);
    rows[k]["set_aside"] = true;
    aside.push_back({{"line", data_.rows[i].line},
                     {"quantity", what},
                     {"stated_noise", worst},
                     {"sim_rel_sd", sim_worst},
                     {"measurement_rel_u", meas_of_worst},
                     {"particles", row_particles_[i]},
                     {"reason", set_aside_reason(i, what, sim_worst, worst)}});
  }
  double d2 = 0;
  for (auto& [key, x] : v)
    if (x.size() >= 2) d2 += std::pow(x[0].first - x[1].first, 2);
  out["rows"] = rows;
  out["kappa_median"] = kappa_pool;
  out["rms_log_difference"] = std::sqrt(d2 / std::max<std::size_t>(1, v.size()));
  out["rows_with_more_packings"] = more_packings;
  out["rows_with_more_particles"] = more_particles;
  out["rows_set_aside"] = aside;
  out["max_row_noise"] = opt_.max_row_noise;
  out["quantities_with_sim_error_above_measurement"] = above_measurement;
  out["notes"] = notes;
  declared_packings_ = v;
  e_all = compare(all, e_all.runs);  // weights with the measured scatter
  e_rep = compare(all, e_rep.runs);
  return out;
}

Scatter Calibrator::shrunk_scatter(double ss, int dof, double b2, double kappa_pool, int packings) {
  constexpr double prior_dof = 2;
  const double k = b2 > 0 && dof > 0 ? ss / dof / b2 : 1.0;
  Scatter sc;
  sc.packings = packings;
  sc.kappa = std::max(1.0, (dof * k + prior_dof * kappa_pool) / (dof + prior_dof));
  sc.rel_sd = std::sqrt(sc.kappa * b2);
  return sc;
}

// The error model was measured at the declared properties, but the fits work where the base fit
// went, and a row can scatter there as it did not at the declared ones: on the worked example two
// evaluations 3e-4 apart in alpha gave chi2 10 and 1278 (a row near jamming flowed in one run and
// jammed in the next), on the wet-bead set two 2e-6 apart in mu gave 466 and 30.6 (a level's
// peak weight 0.59 against 0). The base fit has run every row there twice already (its second
// packing and the held-out pair), and its trials a step's hundredth or less from its result are
// other realisations of the same point: each row's kappa is pooled from the packings at both
// places (the scatter about each place's own mean), and every evaluation so far, the baseline's
// included, is weighed again with it, so that the fits and the criterion use one error model.
// No run is added.
void Calibrator::rescatter_at_base_fit(Loop& loop) {
  Fit& fb = loop.fb;
  if (!fb.eval.ok || !fb.second.ok) return;
  using Key = std::pair<std::size_t, std::string>;
  std::map<Key, std::vector<std::pair<double, double>>> at_fit;  // (ln value, run rel s.e.)
  auto add = [&](const Evaluation& e, const std::vector<std::size_t>& rows) {
    if (!e.ok) return;
    const std::vector<Quantity> q = quantities(rows);
    for (std::size_t k = 0; k < q.size(); ++k)
      at_fit[{q[k].row, q[k].what}].push_back({e.r[k], e.sim_rel_se[k]});
  };
  add(fb.eval, fit_rows_);
  add(fb.second, fit_rows_);
  std::size_t near_trials = 0;
  for (const auto& [th, e] : fb.seen) {
    bool near = th != fb.theta;  // (the result itself is fb.eval)
    for (std::size_t p = 0; near && p < th.size(); ++p)
      near = std::abs(th[p] - fb.theta[p]) <= 0.01 * fb.model.params[p].step;
    if (near && e.ok) add(e, fit_rows_), ++near_trials;
  }
  add(loop.hb_a, heldout_rows_);
  add(loop.hb_b, heldout_rows_);
  // per quantity: the pooled sum of squares about each place's mean, its degrees of freedom and
  // mean squared run s.e.
  struct Pooled {
    double ss_declared = 0, ss_fit = 0, b2_sum = 0;
    int dof_declared = 0, dof_fit = 0, n = 0;
    double ss() const { return ss_fit + ss_declared; }
    int dof() const { return dof_fit + dof_declared; }
  };
  auto group = [](const std::vector<std::pair<double, double>>& x, double& ss, int& dof,
                  double& b2_sum) {
    if (x.size() < 2) return;
    double m = 0;
    for (auto& [r, _] : x) m += r / x.size();
    for (auto& [r, b] : x) ss += (r - m) * (r - m), b2_sum += b * b;
    dof += static_cast<int>(x.size()) - 1;
  };
  std::map<Key, Pooled> pooled;
  std::vector<double> raw;
  for (const auto& [key, x] : at_fit) {
    if (x.size() < 2) continue;
    Pooled p;
    group(x, p.ss_fit, p.dof_fit, p.b2_sum);
    p.n = static_cast<int>(x.size());
    const auto d = declared_packings_.find(key);
    if (d != declared_packings_.end() && d->second.size() >= 2) {
      double b2_declared = 0;  // (summed apart, then added: the digits of the pooled sum)
      group(d->second, p.ss_declared, p.dof_declared, b2_declared);
      p.b2_sum += b2_declared;
      p.n += static_cast<int>(d->second.size());
    }
    const double b2 = p.b2_sum / p.n;
    raw.push_back(std::max(1.0, b2 > 0 ? p.ss() / p.dof() / b2 : 1.0));
    pooled[key] = p;
  }
  if (pooled.empty()) return;
  std::nth_element(raw.begin(), raw.begin() + raw.size() / 2, raw.end());
  const double kappa_pool = raw[raw.size() / 2];
  kappa_pool_ = kappa_pool;
  json rows = json::array();
  std::map<std::size_t, json> by_row;
  std::size_t wider = 0, above_bound = 0;
  for (const auto& [key, p] : pooled) {
    const Scatter before = scatter_.count(key) ? scatter_[key] : Scatter{};
    const Scatter now = shrunk_scatter(p.ss(), p.dof(), p.b2_sum / p.n, kappa_pool, p.n);
    scatter_[key] = now;
    const double sd_fit = p.dof_fit > 0 ? std::sqrt(p.ss_fit / p.dof_fit) : NAN;
    const double sd_declared = p.dof_declared > 0 ? std::sqrt(p.ss_declared / p.dof_declared) : NAN;
    if (now.rel_sd > before.rel_sd) ++wider;
    json& rj = by_row[key.first];
    rj["line"] = data_.rows[key.first].line;
    rj[key.second] = {{"packing_ln_sd_at_fit", sd_fit},
                      {"packing_ln_sd_declared", sd_declared},
                      {"packings_at_fit", p.dof_fit + 1},
                      {"kappa_before", before.kappa},
                      {"kappa", now.kappa},
                      {"sim_rel_sd_before", before.rel_sd},
                      {"sim_rel_sd", now.rel_sd}};
  }
  for (const Quantity& qq : quantities(loop.all)) {
    const auto it = scatter_.find({qq.row, qq.what});
    if (it == scatter_.end() || !by_row.count(qq.row)) continue;
    const double stated = std::hypot(qq.u / qq.measured, it->second.rel_sd);
    json& rj = by_row[qq.row];
    rj["stated_noise"] = std::max(rj.value("stated_noise", 0.0), stated);
  }
  for (auto& [i, rj] : by_row) {
    if (rj.value("stated_noise", 0.0) > opt_.max_row_noise) ++above_bound;
    rows.push_back(rj);
  }
  // every evaluation weighed again: the baseline, the base fit's trials, result and pairs
  const std::vector<std::size_t>& held = heldout_rows_;
  loop.e_all = compare(loop.all, loop.e_all.runs);
  if (loop.e_rep.ok) loop.e_rep = compare(loop.all, loop.e_rep.runs);
  loop.e0 = subset(loop, loop.e_all, fit_rows_);
  if (!held.empty())
    loop.h0 = pair_mean(subset(loop, loop.e_all, held),
                        loop.e_rep.ok ? subset(loop, loop.e_rep, held) : Evaluation{});
  auto again = [&](Evaluation& e, const std::vector<std::size_t>& rows) {
    if (e.ok) e = compare(rows, e.runs);
  };
  const double chi2_before = fb.eval.chi2;
  again(fb.eval, fit_rows_);
  again(fb.second, fit_rows_);
  fb.final = pair_mean(fb.eval, fb.second);
  for (auto& [th, e] : fb.seen) again(e, fit_rows_);
  again(loop.hb_a, held);
  again(loop.hb_b, held);
  if (!held.empty()) loop.hb = pair_mean(loop.hb_a, loop.hb_b);
  standard_errors(fb);
  loop.scatter_at_base_fit = {
      {"theta", fb.theta},
      {"trials_as_packings", near_trials},
      {"kappa_median", kappa_pool},
      {"quantities_wider", wider},
      {"rows_above_max_row_noise", above_bound},
      {"base_fit_chi2_before", chi2_before},
      {"base_fit_chi2", fb.eval.chi2},
      {"rows", rows},
      {"note",
       "each quantity's kappa pooled from its packings at the declared properties and at the "
       "base fit's (its second packing, the held-out pair, and its trials within 1% of a "
       "step); every evaluation weighed again with it; no run added"}};
}

// Rows raised after the error model. Near jamming a row flows in one run and jams in the next
// at parameters equal to three digits: on the worked example at N 250 every trial the fits
// refused with chi2 above 500 was one row's two quantities at z 18-36, every other quantity
// within z 4 (worked_example_settings/bistable_row_N250/), at rows whose two packings agreed at
// the declared properties and at the base fit; and one held-out row's two packings at the
// friction fit differed by 2.4 in ln. Such a row is the error model's unfinished business
// (issue 32, ask 1), not evidence about the parameters: it is given the larger N the error
// model gives a bistable row, and everything compared so far is rerun there, so that every
// model is judged at one N per row. No row is discounted (discounting one invented an effect
// on the size-spread set); a false alarm costs runs, not a verdict.
Evaluation Calibrator::patched(const Model& m, const std::vector<double>& th, const Evaluation& e,
                               const std::vector<std::size_t>& rows_of_e,
                               const std::vector<std::size_t>& rows, std::uint64_t seed_shift) {
  if (!e.ok) return e;
  const Evaluation n = evaluate(m, {th}, rows, seed_shift)[0];
  return n.ok ? with_runs(e, rows_of_e, rows, n) : n;
}

Evaluation Calibrator::with_runs(const Evaluation& target,
                                 const std::vector<std::size_t>& rows_of_target,
                                 const std::vector<std::size_t>& rows,
                                 const Evaluation& src) const {
  std::vector<RunSummary> runs = target.runs;
  for (std::size_t k = 0; k < rows.size(); ++k)
    runs[std::find(rows_of_target.begin(), rows_of_target.end(), rows[k]) -
         rows_of_target.begin()] = src.runs[k];
  return compare(rows_of_target, std::move(runs));
}

std::size_t Calibrator::raise_cost_outside(const std::vector<std::size_t>& rows) const {
  std::size_t k_fit = 0, k_held = 0;
  for (std::size_t i : rows)
    (std::find(fit_rows_.begin(), fit_rows_.end(), i) != fit_rows_.end() ? k_fit : k_held) += 1;
  std::size_t fit_evals = 0, held_evals = 0;
  if (loop_) {
    fit_evals += loop_->fb.eval.ok + loop_->fb.second.ok;
    held_evals += loop_->hb_a.ok + loop_->hb_b.ok;
    for (const Fit& f : loop_->fits) fit_evals += f.eval.ok + f.second.ok;
    for (std::size_t k = 0; k < loop_->held_a.size(); ++k)
      held_evals += loop_->held_a[k].ok + loop_->held_b[k].ok;
  }
  // fitted rows raised after the base fit make its refit due (refit_after_raises): kept from now on
  const bool refit = k_fit > 0 && loop_ && loop_->fb.eval.ok && !loop_->fb.rows_raised_after;
  return 2 * rows.size() + k_fit * fit_evals + k_held * held_evals +
         (refit ? base_refit_runs() : 0);
}

bool Calibrator::raise_rows(const std::vector<std::size_t>& rows, json why) {
  const PhaseScope phase(*this, "error model (rows raised after it)");
  const std::size_t runs_before = runs_;
  const std::vector<int> n_before = row_particles_;
  const auto scatter_before = scatter_;
  const auto packings_before = declared_packings_;
  for (std::size_t i : rows)
    row_particles_[i] = std::min(opt_.max_particles, 4 * row_particles_[i]);
  auto give_up = [&](const std::string& failure) {
    row_particles_ = n_before;
    scatter_ = scatter_before;
    declared_packings_ = packings_before;
    why["failure"] = failure;
    why["runs"] = runs_ - runs_before;
    if (loop_) loop_->scatter_report["rows_raised_after_it"].push_back(why);
    return false;
  };
  const Model base = make_model("base");
  const std::vector<double> declared = {data_.material.mu};
  const Evaluation d0 = evaluate(base, {declared}, rows)[0];
  const Evaluation d1 = evaluate(base, {declared}, rows, kReplicateSeedShift)[0];
  if (!d0.ok || !d1.ok) return give_up(d0.ok ? d1.failure : d0.failure);
  // the row's scatter from its two packings there, shrunk to the error model's median kappa
  const std::vector<Quantity> q = quantities(rows);
  json noise = json::object();
  for (std::size_t k = 0; k < q.size(); ++k) {
    const std::pair<std::size_t, std::string> key{q[k].row, q[k].what};
    const double d = d0.r[k] - d1.r[k];
    const double b2 =
        0.5 * (d0.sim_rel_se[k] * d0.sim_rel_se[k] + d1.sim_rel_se[k] * d1.sim_rel_se[k]);
    scatter_[key] = shrunk_scatter(0.5 * d * d, 1, b2, kappa_pool_, 2);
    declared_packings_[key] = {{d0.r[k], d0.sim_rel_se[k]}, {d1.r[k], d1.sim_rel_se[k]}};
    noise[std::to_string(data_.rows[q[k].row].line) + " " + q[k].what] = {
        {"packing_ln_difference", d},
        {"stated_noise", std::hypot(q[k].u / q[k].measured, scatter_[key].rel_sd)}};
  }
  if (loop_) {
    Loop& L = *loop_;
    std::vector<std::size_t> at_fit, at_held;
    for (std::size_t i : rows)
      (std::find(fit_rows_.begin(), fit_rows_.end(), i) != fit_rows_.end() ? at_fit : at_held)
          .push_back(i);
    // every finished evaluation of these rows at the new N, all run before any is kept (a
    // failed run leaves everything as it was): each fit's result and second packing, each
    // model's held-out pair. A fit's other trials stay as they were (its s.e. came from them)
    // but leave the next fits' response surfaces.
    struct Target {
      Evaluation* e;
      const Fit* f;
      const std::vector<std::size_t>* rows_of_e;
      const std::vector<std::size_t>* rows;
      std::uint64_t shift;
    };
    std::vector<Target> targets;
    std::vector<Fit*> fits;
    if (L.fb.eval.ok) fits.push_back(&L.fb);
    for (Fit& f : L.fits)
      if (f.eval.ok) fits.push_back(&f);
    if (!at_fit.empty())
      for (Fit* f : fits) {
        targets.push_back({&f->eval, f, &fit_rows_, &at_fit, 0});
        if (f->second.ok)
          targets.push_back({&f->second, f, &fit_rows_, &at_fit, kReplicateSeedShift});
      }
    if (!at_held.empty()) {
      auto pair = [&](Evaluation& a, Evaluation& b, const Fit& f) {
        if (a.ok) targets.push_back({&a, &f, &heldout_rows_, &at_held, 0});
        if (b.ok) targets.push_back({&b, &f, &heldout_rows_, &at_held, kReplicateSeedShift});
      };
      pair(L.hb_a, L.hb_b, L.fb);
      for (std::size_t k = 0; k < L.held_a.size() && k < L.fits.size(); ++k)
        pair(L.held_a[k], L.held_b[k], L.fits[k]);
    }
    std::vector<Evaluation> now;
    for (const Target& t : targets) {
      now.push_back(patched(t.f->model, t.f->theta, *t.e, *t.rows_of_e, *t.rows, t.shift));
      if (!now.back().ok) return give_up(now.back().failure);
    }
    for (std::size_t k = 0; k < targets.size(); ++k) *targets[k].e = std::move(now[k]);
    // the base fit's refit becomes due (refit_after_raises): its runs are kept from now on
    if (!at_fit.empty() && L.fb.eval.ok && !L.fb.rows_raised_after) reserved_ += base_refit_runs();
    if (L.e_all.ok) L.e_all = with_runs(L.e_all, L.all, rows, d0);
    if (L.e_rep.ok) L.e_rep = with_runs(L.e_rep, L.all, rows, d1);
    L.e0 = subset(L, L.e_all, fit_rows_);
    if (!heldout_rows_.empty())
      L.h0 = pair_mean(subset(L, L.e_all, heldout_rows_),
                       L.e_rep.ok ? subset(L, L.e_rep, heldout_rows_) : Evaluation{});
    for (Fit* f : fits) {
      if (f->final.ok) f->final = pair_mean(f->eval, f->second);
      if (!at_fit.empty()) {
        f->rows_raised_after = true;
        std::erase_if(f->seen, [&](const auto& s) { return s.first != f->theta; });
        for (auto& [th, e] : f->seen) e = f->eval;
      }
    }
    if (L.hb_a.ok) L.hb = pair_mean(L.hb_a, L.hb_b);
    for (std::size_t k = 0; k < L.held.size() && k < L.held_a.size(); ++k)
      if (L.held_a[k].ok) L.held[k] = pair_mean(L.held_a[k], L.held_b[k]);
  }
  json lines = json::array(), from = json::array(), to = json::array();
  for (std::size_t i : rows)
    lines.push_back(data_.rows[i].line), from.push_back(n_before[i]),
        to.push_back(row_particles_[i]);
  why["lines"] = lines;
  why["particles_before"] = from;
  why["particles"] = to;
  why["noise_at_the_new_n"] = noise;
  why["runs"] = runs_ - runs_before;
  if (loop_) {
    loop_->scatter_report["rows_raised_after_it"].push_back(why);
    // the row's entry in replicate.rows states what it is run with from now on
    for (json& rj : loop_->scatter_report["rows"])
      for (std::size_t i : rows) {
        if (rj.value("line", -1) != data_.rows[i].line) continue;
        rj["particles"] = row_particles_[i];
        rj["packings"] = 2;
        rj["raised_at"] = why.value("model", "");
        double worst = 0;
        for (const Quantity& qq : q) {
          if (qq.row != i) continue;
          const Scatter& sc = scatter_[{i, qq.what}];
          const double stated = std::hypot(qq.u / qq.measured, sc.rel_sd);
          worst = std::max(worst, stated);
          rj[qq.what] = {{"kappa", sc.kappa},
                         {"sim_rel_sd", sc.rel_sd},
                         {"measurement_rel_u", qq.u / qq.measured},
                         {"stated_noise", stated}};
        }
        rj["stated_noise"] = worst;
      }
  }
  return true;
}

// The error model's rule for bistable rows (packings more than max_packing_sd apart in ln),
// applied again wherever a model's result has been run at two packings: its fitted rows (its
// result and second packing) and its held-out pair. On the worked example at N 250 (seed 2,
// strain 30) held-out line 15's two packings at the friction fit differed by 2.4 in ln, where
// at the declared properties they agreed; its held-out RMS then rejected the hidden effect.
void Calibrator::settle_pairs(const Fit& f, const Evaluation& ha, const Evaluation& hb) {
  std::vector<std::size_t> rows;
  double worst = 0;
  auto look = [&](const Evaluation& a, const Evaluation& b, const std::vector<std::size_t>& of) {
    if (!a.ok || !b.ok || a.r.size() != b.r.size()) return;
    const std::vector<Quantity> q = quantities(of);
    for (std::size_t k = 0; k < q.size(); ++k) {
      const double sd = std::abs(a.r[k] - b.r[k]) / std::sqrt(2.0);
      if (sd <= opt_.max_packing_sd || row_particles_[q[k].row] >= opt_.max_particles) continue;
      worst = std::max(worst, sd);
      if (std::find(rows.begin(), rows.end(), q[k].row) == rows.end()) rows.push_back(q[k].row);
    }
  };
  look(f.eval, f.second, fit_rows_);
  look(ha, hb, heldout_rows_);
  if (rows.empty()) return;
  json why = {{"model", f.model.name},
              {"theta", f.theta},
              {"seen", "its two packings at the model's result"},
              {"packing_ln_sd", worst}};
  const long cost = static_cast<long>(raise_cost_outside(rows));
  if (budget_left() < cost) {
    json lines = json::array();
    for (std::size_t i : rows) lines.push_back(data_.rows[i].line);
    why["lines"] = lines;
    why["failure"] = "no budget: " + std::to_string(cost) + " runs needed, " +
                     std::to_string(std::max(0L, budget_left())) + " left";
    if (loop_) loop_->scatter_report["rows_raised_after_it"].push_back(why);
    return;
  }
  raise_rows(rows, why);
}

}  // namespace regimemap::calibrate::internal
