#include "calibrate/calibration.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <stdexcept>

#include "calibrate/candidates.hpp"
#include "calibrate/effects.hpp"
#include "calibrate/yield_rows.hpp"
#include "engine/param_table.hpp"
#include "engine/run.hpp"
#include "engine/run_cost.hpp"

namespace regimemap::calibrate {

using engine::RunParams;
using engine::RunSummary;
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

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

constexpr std::uint64_t kReplicateSeedShift = 1000003;

// One fitted parameter: value in its natural units, finite-difference step, bounds.
struct Parameter {
  std::string name, unit, meaning;
  double start = 0, step = 0, lo = -kInf, hi = kInf;
};

// A model = the declared material with mu refitted, plus at most one effect. theta[0] is mu
// (mu0 at the reference load for load-dependent friction), theta[1] the effect's parameter.
struct Model {
  std::string name;  // "base" or a candidate name
  std::vector<Parameter> params;
};

// Facts from the baseline runs that set scales of the candidates.
struct Scales {
  double force_ref = 0;    // geometric mean contact force / (k_n d^n) over rows
  double overlap_ref = 0;  // geometric mean overlap / d
};

// The scatter of one quantity between independent packings at one row, from the baseline's
// replicas: kappa = (variance of one run's ln value about the packings' mean) / (the run's own
// batch-means variance), >= 1. Per row, not pooled: one bistable row near jamming (one packing
// jams, the other flows) must not inflate the errors of the rows whose packings agree.
struct Scatter {
  double kappa = 1;
  int packings = 1;
  double rel_sd = 0;  // standard deviation of ln(value) between the packings
};

// One quantity compared: ln(sim / measured) and its standard deviation.
struct Quantity {
  std::size_t row;     // index into the data set's rows
  std::string what;    // tau_yy | tau_xy | nu
  double measured, u;  // measured value and standard uncertainty
};

struct Evaluation {
  bool ok = false;
  std::string failure;
  Eigen::VectorXd r, sigma;      // per quantity
  Eigen::VectorXd sim_rel_se;    // per quantity: the run's own relative standard error
  Eigen::VectorXd meas_rel;      // per quantity: the measurement's relative uncertainty
  std::vector<RunSummary> runs;  // per row of the subset
  double chi2 = kInf;
};

class Calibrator {
 public:
  Calibrator(const Dataset& d, const CalibrationOptions& o) : data_(d), opt_(o) {
    t0_ = std::chrono::steady_clock::now();
  }

  json run();
  void split_rows();  // fit_rows_ and heldout_rows_ (the heldout column, else every third row)
  BudgetNeeds needs() const;  // after split_rows
  // --plan: sensitivities of every candidate at the grid rows of this data set, and the rows
  // chosen from them (see plan_rows)
  json plan(std::size_t n_rows, double noise);
  json declared_rows();  // evaluate_declared

 private:
  const Dataset& data_;
  const CalibrationOptions& opt_;
  std::chrono::steady_clock::time_point t0_;
  std::vector<std::size_t> fit_rows_, heldout_rows_;
  Scales scales_;
  std::vector<int> row_particles_;  // per data row: N (raised where packings disagree)
  std::map<std::pair<std::size_t, std::string>, Scatter> scatter_;  // per (row, quantity)
  std::map<std::string, std::size_t> phase_runs_;                   // where the runs went
  std::map<std::string, std::size_t> shear_phase_runs_;  // of them, shear tests' stage runs
  std::size_t runs_ = 0, executed_ = 0, cached_ = 0, failed_ = 0;
  std::size_t error_model_shortfall_ = 0;  // runs the error model needed beyond its share
  std::size_t reserved_ = 0;               // kept for the end: the probe of the limit
  std::string phase_;                      // the budget's phase the runs go to
  std::string step_;                       // what in it (a candidate's name), for the progress

  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

  // ---- parameters -> runs ----------------------------------------------------------------

  // mapping: where the row lies below the rate-independent limit, what was simulated instead
  RunParams params_for(std::size_t i, const Model& m, const std::vector<double>& th,
                       std::uint64_t seed_shift, engine::LimitMapping* mapping = nullptr) const {
    const MeasuredRow& row = data_.rows[i];
    engine::Material mat = data_.material;
    RunParams p = run_settings(opt_);
    p.particles = row_particles_.empty() ? opt_.particles : row_particles_[i];
    p.seed = opt_.seed + seed_shift;
    const Candidate* c = find_candidate(m.name);  // nullptr: the base model
    if (c) apply_to_material(*c, th[1], mat, scales_.overlap_ref);
    mat.mu = th[0];
    set_condition(p, mat, row.mode, row.nu, row.tau0_pa, row.shear_rate);
    if (c) apply_to_run(*c, th[1], p, scales_.force_ref);
    const engine::LimitMapping lm = into_limit(p, opt_);
    if (mapping) *mapping = lm;
    return p;
  }

  Model make_model(const std::string& name) const {
    Model m;
    m.name = name;
    const engine::Material& mat = data_.material;
    m.params.push_back({"mu", "", "sliding friction (at the reference load for load-dependent)",
                        mat.mu, std::max(0.05, 0.3 * mat.mu), 0.0, 2.0});
    if (name == "base") return m;
    const Candidate* c = find_candidate(name);
    if (!c)
      throw engine::ParamError(
          "candidates", "unknown candidate '" + name + "' (known: " + candidate_names_text() + ")");
    const auto [lo, hi] = candidate_bounds(*c, mat);
    m.params.push_back({c->parameter_name, c->unit, c->meaning, candidate_off_value(*c, mat),
                        candidate_probe_step(*c, mat, scales_.force_ref), lo, hi});
    return m;
  }

  // Runs every (theta, row) pair in one batch; returns the evaluations in order.
  // seed_shift: another packing (the baseline replicate); otherwise common random numbers
  std::vector<Evaluation> evaluate(const Model& m, const std::vector<std::vector<double>>& thetas,
                                   const std::vector<std::size_t>& rows,
                                   std::uint64_t seed_shift = 0) {
    // a point of shear to failure gets its level's preshear run, the same a stress row at
    // sigma_p gets, run through the shear-cell protocol (one test per level and theta)
    std::vector<RunParams> runs;
    FailurePointPlan plan;
    std::vector<std::pair<bool, std::size_t>> at;  // per (theta, row): (failure point, index)
    for (const auto& th : thetas)
      for (std::size_t i : rows) {
        RunParams p = params_for(i, m, th, seed_shift);
        if (is_failure_point(data_.rows[i])) {
          at.push_back({true, plan.add(p, load_ratio(data_.rows[i]))});
        } else {
          at.push_back({false, runs.size()});
          runs.push_back(std::move(p));
        }
      }
    const batch::BatchResult res = runs.empty() ? batch::BatchResult{} : run_all(runs);
    const std::vector<RunSummary> points = run_failure_points(plan);
    std::vector<Evaluation> out;
    for (std::size_t t = 0; t < thetas.size(); ++t) {
      std::vector<RunSummary> s;
      for (std::size_t k = t * rows.size(); k < (t + 1) * rows.size(); ++k)
        s.push_back(at[k].first ? points[at[k].second] : res.summaries[at[k].second]);
      out.push_back(compare(rows, std::move(s)));
    }
    return out;
  }

  // Runs a batch (cached, J at a time or elsewhere) and counts it in the budget's phase.
  batch::BatchResult run_all(const std::vector<RunParams>& runs) {
    batch::BatchOptions bo;
    bo.cache_dir = opt_.cache_dir;
    bo.jobs = std::max(1, opt_.jobs);
    bo.runner = opt_.runner;
    bo.elsewhere = opt_.elsewhere;
    const std::size_t runs0 = runs_, ex0 = executed_, ca0 = cached_;
    bo.progress = [&](const batch::BatchProgress& bp) {
      if (!opt_.progress || !bp.run_finished) return;
      CalibrationProgress pr;
      pr.phase = step_.empty() ? phase_ : phase_ + " " + step_;
      pr.runs = runs0 + bp.done;
      pr.executed = ex0 + bp.executed;
      pr.cached = ca0 + bp.cached;
      pr.elapsed_seconds = elapsed();
      opt_.progress(pr);
    };
    const batch::BatchResult res = batch::run_batch(runs, bo);
    runs_ += res.distinct;
    phase_runs_[phase_] += res.distinct;
    executed_ += res.executed;
    cached_ += res.cached;
    failed_ += res.failed;
    return res;
  }

  // Each held-out quantity's log residual and its error at a model's fit: which rows a model
  // fails to predict (the criterion and the held-out rules see only their sum)
  json heldout_residuals_json(const Evaluation& h) const {
    json out = json::array();
    if (!h.ok) return out;
    const std::vector<Quantity> q = quantities(heldout_rows_);
    for (std::size_t k = 0; k < q.size() && static_cast<long>(k) < h.r.size(); ++k)
      out.push_back({{"line", data_.rows[q[k].row].line},
                     {"quantity", q[k].what},
                     {"residual_ln", h.r[k]},
                     {"sigma_ln", h.sigma[k]}});
    return out;
  }

  // The plan's shear tests, in this process J at a time (their stages chain: not for a queue),
  // counted in the budget's phase as 1 + points stage runs each.
  std::vector<RunSummary> run_failure_points(const FailurePointPlan& plan) {
    if (plan.points() == 0) return {};
    const std::vector<engine::ShearTestParams> tests = plan.tests(opt_.shear_test);
    const std::size_t runs0 = runs_, ex0 = executed_, ca0 = cached_;
    const ShearTestBatch b =
        run_shear_tests(tests, opt_.cache_dir, opt_.jobs, [&](std::size_t done, std::size_t) {
          if (!opt_.progress) return;
          CalibrationProgress pr;
          pr.phase = (step_.empty() ? phase_ : phase_ + " " + step_) + " (shear tests)";
          std::size_t r = 0;
          for (std::size_t k = 0; k < done && k < tests.size(); ++k)
            r += shear_test_runs(tests[k].load_ratios.size());
          pr.runs = runs0 + r;
          pr.executed = ex0;
          pr.cached = ca0;
          pr.elapsed_seconds = elapsed();
          opt_.progress(pr);
        });
    runs_ += b.stage_runs;
    phase_runs_[phase_] += b.stage_runs;
    shear_phase_runs_[phase_] += b.stage_runs;
    executed_ += b.executed_runs;
    cached_ += b.cached_runs;
    failed_ += b.failed_tests;
    return plan.summaries(b.results);
  }

  std::vector<Quantity> quantities(const std::vector<std::size_t>& rows) const {
    std::vector<Quantity> q;
    for (std::size_t i : rows) {
      const MeasuredRow& r = data_.rows[i];
      if (r.mode == engine::Mode::volume) q.push_back({i, "tau_yy", r.tau_yy, r.tau_yy_u});
      q.push_back({i, "tau_xy", r.tau_xy, r.tau_xy_u});
      if (r.mode == engine::Mode::stress && r.nu_measured > 0)
        q.push_back({i, "nu", r.nu_measured, r.nu_u});
    }
    return q;
  }

  // simulated value and its standard error in the measured units
  // A run's stress unit [Pa] for its row. A stress row's stresses scale with its applied
  // stress (tau0_sim = t* k* in simulation units): the same as the material's stress unit at
  // its own rate, and right inside the rate-independent limit, where the run's k* is not the
  // row's. Forces alike: F / (tau0 d^2) is what the limit keeps.
  double stress_unit_pa(const RunSummary& s, const MeasuredRow& row) const {
    return row.mode == engine::Mode::stress
               ? row.tau0_pa / (s.params.tstar * s.params.kstar)
               : engine::stress_unit_pa(data_.material, row.shear_rate);
  }
  double force_unit_n(const RunSummary& s, const MeasuredRow& row) const {
    const double d = data_.material.diameter_m;
    return stress_unit_pa(s, row) * d * d;
  }
  // the row's own inertial number (inside the limit the run's is the limit's)
  double inertial_number(const RunSummary& s, const MeasuredRow& row) const {
    const engine::Material& m = data_.material;
    if (row.mode != engine::Mode::stress ||
        std::abs(engine::tstar_of(m, row.tau0_pa) / s.params.tstar - 1) < 1e-9)
      return s.inertial_number;
    return row.shear_rate * m.diameter_m * std::sqrt(m.density_kg_m3 / row.tau0_pa);
  }

  std::pair<double, double> simulated(const RunSummary& s, const MeasuredRow& row,
                                      const std::string& what) const {
    const double unit = stress_unit_pa(s, row);
    if (what == "tau_yy") return {s.stress.yy * unit, s.stress_se.yy * unit};
    if (what == "tau_xy") return {s.stress.xy * unit, s.stress_se.xy * unit};
    return {s.nu, s.nu_se};
  }

  double kappa(std::size_t row, const std::string& what) const {
    const auto it = scatter_.find({row, what});
    return it == scatter_.end() ? 1.0 : it->second.kappa;
  }

  // The same rows at two packings (seed shifts 0 and 1, the same for every model: common random
  // numbers across candidates kept): mean residual, simulation variance halved.
  Evaluation pair_mean(const Evaluation& a, const Evaluation& b) const {
    if (!a.ok || !b.ok) return a.ok ? b : a;
    Evaluation e = a;
    e.r = 0.5 * (a.r + b.r);
    for (long k = 0; k < e.r.size(); ++k) {
      const double m2 = a.meas_rel[k] * a.meas_rel[k];  // the measurement's part stays
      const double sim2 = 0.25 * (a.sigma[k] * a.sigma[k] + b.sigma[k] * b.sigma[k] - 2 * m2);
      e.sigma[k] = std::sqrt(m2 + std::max(0.0, sim2));
    }
    e.chi2 = (e.r.array() / e.sigma.array()).square().sum();
    return e;
  }

  Evaluation compare(const std::vector<std::size_t>& rows, std::vector<RunSummary> runs) const {
    Evaluation e;
    e.runs = std::move(runs);
    std::map<std::size_t, std::size_t> pos;
    for (std::size_t k = 0; k < rows.size(); ++k) pos[rows[k]] = k;
    const std::vector<Quantity> q = quantities(rows);
    e.r.resize(q.size());
    e.sigma.resize(q.size());
    e.sim_rel_se.resize(q.size());
    e.meas_rel.resize(q.size());
    for (std::size_t k = 0; k < q.size(); ++k) {
      const RunSummary& s = e.runs[pos[q[k].row]];
      if (s.status == "failed") {
        e.failure = "line " + std::to_string(data_.rows[q[k].row].line) + ": " + s.reason;
        return e;
      }
      const auto [sim, se] = simulated(s, data_.rows[q[k].row], q[k].what);
      if (!(sim > 0)) {
        e.failure = "line " + std::to_string(data_.rows[q[k].row].line) + ": simulated " +
                    q[k].what + " is not positive";
        return e;
      }
      e.r[k] = std::log(sim / q[k].measured);
      const double a = q[k].u / q[k].measured, b = se / sim;
      e.sim_rel_se[k] = b;
      e.meas_rel[k] = a;
      e.sigma[k] = std::sqrt(a * a + kappa(q[k].row, q[k].what) * b * b);
    }
    e.chi2 = (e.r.array() / e.sigma.array()).square().sum();
    e.ok = true;
    return e;
  }

  // ---- the run budget ----------------------------------------------------------------------
  // Runs of each part of the loop, from the numbers of fitted (nf) and held-out (nh) rows: every
  // model's fit ends with its fitted rows at a second packing and its held-out rows at two.
  // (in runs: a level's points of shear to failure cost 1 + points, calibrate/yield_rows.hpp)
  std::size_t nf() const { return evaluation_runs(data_, fit_rows_); }
  std::size_t nh() const { return evaluation_runs(data_, heldout_rows_); }
  std::size_t all_runs() const {
    std::vector<std::size_t> all(data_.rows.size());
    std::iota(all.begin(), all.end(), 0);
    return evaluation_runs(data_, all);
  }
  // the base fit: mu's probe, `steps` LM steps (the response surface one of them), the ends
  std::size_t base_fit_runs(int steps) const {
    return nf() * (1 + static_cast<std::size_t>(steps)) + nf() + 2 * nh();
  }
  // a candidate's fit: its probe, `steps` LM steps, the ends
  std::size_t candidate_fit_runs(int steps) const {
    return nf() * (1 + static_cast<std::size_t>(steps)) + nf() + 2 * nh();
  }
  // what the loop may still spend: the budget less the runs made and those kept for the end
  long budget_left() const {
    return static_cast<long>(opt_.run_budget) - static_cast<long>(runs_ + reserved_);
  }
  // the most steps in [min_iterations, max_iterations] a fit costing cost(steps) can take while
  // `reserve` runs stay for what comes after it; min_iterations when none fits
  template <class Cost>
  int affordable_steps(Cost cost, long reserve) const {
    const int lo = std::max(1, opt_.min_iterations), hi = std::max(lo, opt_.max_iterations);
    for (int s = hi; s > lo; --s)
      if (static_cast<long>(cost(s)) + reserve <= budget_left()) return s;
    return lo;
  }

  // ---- the error model ---------------------------------------------------------------------
  // Settled before any fit (no candidate is fitted against errors the loop knows are
  // unsettled). Every row at two packings (seed shifts 0 and 1); a row whose two disagree beyond
  // their batch-means errors (3 s.e. in some quantity) gets two more; a row whose packings
  // scatter by more than max_packing_sd in ln (bistable near jamming: one packing jams, the
  // other flows), or whose stated noise exceeds max_row_noise, is rerun at 4x N (two packings),
  // up to max_particles, in up to two rounds. All within `cap` runs (what the budget leaves after
  // the loop's least). A row whose stated noise stays above max_row_noise is set aside with its
  // reason (returned in `set_aside`). Sets scatter_, row_particles_; e_all and e_rep (packing
  // at shift 1) get the rows' new runs.
  json measure_scatter(const Model& base, const std::vector<double>& declared,
                       const std::vector<std::size_t>& all, Evaluation& e_all, Evaluation& e_rep,
                       long cap, std::vector<std::size_t>& set_aside) {
    phase_ = "baseline";
    const std::vector<Quantity> q = quantities(all);
    // (row, quantity) -> per packing: ln value and the run's relative s.e.
    std::map<std::pair<std::size_t, std::string>, std::vector<std::pair<double, double>>> v;
    auto add = [&](const Evaluation& e, const std::vector<std::size_t>& rows) {
      const std::vector<Quantity> qq = quantities(rows);
      for (std::size_t k = 0; k < qq.size(); ++k)
        v[{qq[k].row, qq[k].what}].push_back({e.r[k], e.sim_rel_se[k]});
    };
    auto replace_runs = [&](Evaluation& target, const Evaluation& e,
                            const std::vector<std::size_t>& rows) {
      std::vector<RunSummary> runs = target.runs;
      for (std::size_t k = 0; k < rows.size(); ++k)
        runs[std::find(all.begin(), all.end(), rows[k]) - all.begin()] = e.runs[k];
      target = compare(all, runs);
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
      constexpr double prior_dof = 2;
      rows = json::array();
      for (std::size_t i : all) {
        json rj = {{"line", data_.rows[i].line}, {"particles", row_particles_[i]}};
        double worst = 0;
        for (const Quantity& qq : q) {
          if (qq.row != i) continue;
          auto it = est.find({i, qq.what});
          if (it == est.end()) continue;
          const auto [k, n] = it->second;
          Scatter sc;
          sc.packings = n;
          sc.kappa = std::max(1.0, ((n - 1) * k + prior_dof * kappa_pool) / (n - 1 + prior_dof));
          const auto& x = v[{i, qq.what}];
          double b2 = 0;
          for (auto& [_, b] : x) b2 += b * b / x.size();
          sc.rel_sd = std::sqrt(sc.kappa * b2);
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
      std::erase_if(bigger, [&](std::size_t i) { return row_particles_[i] >= opt_.max_particles; });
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
        row_particles_[i] = std::min(opt_.max_particles, 4 * row_particles_[i]);
        for (const Quantity& qq : q)
          if (qq.row == i) v[{i, qq.what}].clear();
      }
      const Evaluation b0 = evaluate(base, {declared}, bigger)[0];
      const Evaluation b1 = evaluate(base, {declared}, bigger, kReplicateSeedShift)[0];
      if (!b0.ok || !b1.ok)
        throw std::runtime_error("the declared properties cannot be simulated at " +
                                 (b0.ok ? b1.failure : b0.failure));
      add(b0, bigger);
      add(b1, bigger);
      replace_runs(e_all, b0, bigger);
      replace_runs(e_rep, b1, bigger);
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
      aside.push_back(
          {{"line", data_.rows[i].line},
           {"quantity", what},
           {"stated_noise", worst},
           {"sim_rel_sd", sim_worst},
           {"measurement_rel_u", meas_of_worst},
           {"particles", row_particles_[i]},
           {"reason",
            "its packings scatter by " + fmt(sim_worst, 2) + " in ln (" + what +
                ") at N = " + std::to_string(row_particles_[i]) + ": stated noise " +
                fmt(worst, 2) + " above the bound " + fmt(opt_.max_row_noise, 2) +
                (row_particles_[i] >= opt_.max_particles ? " at --max-particles"
                                                         : " (a larger N needs more budget)")}});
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
    e_all = compare(all, e_all.runs);  // weights with the measured scatter
    e_rep = compare(all, e_rep.runs);
    return out;
  }

  // ---- fitting -----------------------------------------------------------------------------

  using Seen = std::vector<std::pair<std::vector<double>, Evaluation>>;  // (theta, evaluation)

  struct Fit {
    Model model;
    std::vector<double> theta, se;
    std::vector<bool> resolved;  // per parameter: its sensitivity stands above the runs' noise
    std::vector<std::string> se_from;  // per parameter: "sensitivities" | "chi2 profile" | ""
    Evaluation eval;
    Evaluation second;       // the fitted rows at the fit's parameters at the second packing
    Evaluation final;        // mean of eval and second: the criterion's
    Eigen::MatrixXd J;       // d r / d theta at theta
    Eigen::ArrayXd J_noise;  // per column: Var(J_ik) / (run variance of quantity i)
    int iterations = 0;
    bool converged = false;
    std::string stop;  // why the steps ended
    std::string note;
    // not empty: rejected by its own fit (a bound, or no distance from "off"), so neither its
    // second packing nor its held-out rows were run; the runs went to the next candidate
    std::string rejected_early;
    json trace = json::array();  // (theta, chi2) of every LM trial
    Seen seen;                   // every evaluation of this model, the start's included
  };

  // What a fit alone says of its effect parameter, before any evaluation beyond it: one that
  // ends on a bound of its range is not an optimum (within its physical range the candidate
  // cannot follow the residual, whatever part of it the bound soaks up); and it must differ
  // from its "off" value (its start: alpha 1, no pull-off, the declared eps or n) by more than
  // its uncertainty allows (a fit that lands on about the base model, alpha 1.06 +- 0.08, is the
  // base model with other run noise, not an effect).
  struct OwnVerdict {
    bool at_bound = false;
    double z_off = NAN;
  };
  static OwnVerdict own_verdict(const Fit& f) {
    const Parameter& ep = f.model.params.back();
    const double ev = f.theta.back();
    return {std::abs(ev - ep.lo) < 1e-9 || std::abs(ev - ep.hi) < 1e-9,
            std::abs(ev - ep.start) / f.se.back()};
  }

  // A run's contact forces relative to k_n d^n scale with t* (at a fixed Bond number): the
  // factor to the row's own t* from the one simulated (1 unless the row ran inside the limit).
  double limit_factor(const RunSummary& s, std::size_t row) const {
    const MeasuredRow& r = data_.rows[row];
    if (r.mode != engine::Mode::stress || !(s.params.tstar > 0)) return 1.0;
    return engine::tstar_of(data_.material, r.tau0_pa) / s.params.tstar;
  }

  // ---- the rate-independent limit ----------------------------------------------------------
  // Which rows run inside the limit, and what was simulated for them (the declared model).
  std::vector<std::pair<std::size_t, engine::LimitMapping>> mapped_rows() const {
    std::vector<std::pair<std::size_t, engine::LimitMapping>> out;
    const Model base = make_model("base");
    for (std::size_t i = 0; i < data_.rows.size(); ++i) {
      engine::LimitMapping lm;
      params_for(i, base, {data_.material.mu}, 0, &lm);
      if (lm.mapped) out.push_back({i, lm});
    }
    return out;
  }
  std::size_t probe_runs() const { return mapped_rows().empty() ? 0 : 1; }

  // The report's `rate_independent_limit`: every mapped row with what was simulated, and the
  // probe: one row of the final model (the one at the lowest applied stress, where a cohesive
  // force's Bond number is largest) again at t*_sim / 10 and I_sim / 3. It must agree with the
  // row's run within their errors (each batch-means error widened by the row's packing scatter).
  json limit_report(const Fit& final_fit) {
    const auto mapped = mapped_rows();
    if (mapped.empty()) return json(nullptr);
    json rows = json::array();
    std::size_t probe_row = data_.rows.size();
    for (const auto& [i, lm] : mapped) {
      rows.push_back(
          {{"line", data_.rows[i].line},
           {"given", {{"tstar", lm.tstar_given}, {"inertial_number", lm.inertial_given}}},
           {"simulated",
            {{"tstar", lm.tstar_sim},
             {"inertial_number", lm.inertial_sim},
             {"kstar", lm.kstar_sim}}}});
      // the probe reruns a steady row's run; a point of shear to failure's is a shear test
      const bool fitted = std::find(fit_rows_.begin(), fit_rows_.end(), i) != fit_rows_.end() &&
                          !is_failure_point(data_.rows[i]);
      if (fitted &&
          (probe_row == data_.rows.size() || data_.rows[i].tau0_pa < data_.rows[probe_row].tau0_pa))
        probe_row = i;
    }
    json out = {{"overlap_max", opt_.limit.overlap_max},
                {"tstar_max", opt_.limit.tstar_max(data_.material.exponent)},
                {"inertial_max", opt_.limit.inertial_max},
                {"basis",
                 "docs/REGIMES.md, \"Stiff particles\": overlaps 1e-3 d against 1e-4 d "
                 "and I 0.0095 against 0.003 change mu by -1.4 +- 1.3 % and +1.1 +- "
                 "1.2 %, nu by 0.0005 and 0.0017"},
                {"rows", rows}};
    if (probe_row == data_.rows.size()) {
      out["probe"] = nullptr;
      out["summary"] = std::to_string(mapped.size()) +
                       " rows simulated inside the limit; none is fitted, so none was probed";
      return out;
    }
    const std::size_t k =
        std::find(fit_rows_.begin(), fit_rows_.end(), probe_row) - fit_rows_.begin();
    const RunSummary& at_limit = final_fit.eval.runs[k];
    engine::LimitMapping lm;
    const RunParams p = params_for(probe_row, final_fit.model, final_fit.theta, 0, &lm);
    phase_ = "limit probe";
    reserved_ = 0;  // the run kept for it since the plan
    const RunParams q = engine::probe_deeper_in_limit(p, lm);
    const batch::BatchResult res = run_all({q});
    const RunSummary& deeper = res.summaries.at(0);
    json probe = {{"line", data_.rows[probe_row].line},
                  {"at",
                   {{"tstar", q.tstar},
                    {"inertial_number", engine::inertial_number(q.tstar, q.kstar)},
                    {"kstar", q.kstar}}}};
    if (deeper.status == "failed" || at_limit.status == "failed") {
      probe["agrees"] = false;
      probe["reason"] = deeper.status == "failed" ? deeper.reason : at_limit.reason;
      out["probe"] = probe;
      out["summary"] = "the probe of the limit failed: " + probe["reason"].get<std::string>();
      return out;
    }
    // stress ratio and solid fraction, the quantities the limit claims independent of t* and I
    auto compare_one = [&](const char* name, double a, double a_se, double b, double b_se,
                           const std::string& scatter_key) {
      const double kap = kappa(probe_row, scatter_key);
      const double d = std::log(b / a);
      const double se = std::sqrt(kap) * std::hypot(a_se / a, b_se / b);
      probe[name] = {{"at_limit", a},     {"at_limit_se", a_se}, {"deeper", b},
                     {"deeper_se", b_se}, {"ln_difference", d},  {"ln_difference_se", se},
                     {"z", d / se}};
      return std::abs(d / se);
    };
    const double z_ratio =
        compare_one("stress_ratio", at_limit.stress_ratio, at_limit.stress_ratio_se,
                    deeper.stress_ratio, deeper.stress_ratio_se, "tau_xy");
    const double z_nu =
        compare_one("nu", at_limit.nu, at_limit.nu_se, deeper.nu, deeper.nu_se, "nu");
    const bool agrees = z_ratio <= 2.0 && z_nu <= 2.0;
    probe["agrees"] = agrees;
    out["probe"] = probe;
    out["holds"] = agrees;
    out["summary"] =
        std::to_string(mapped.size()) + " rows simulated inside the limit (t* " +
        fmt(opt_.limit.tstar_max(data_.material.exponent)) + ", I " + fmt(opt_.limit.inertial_max) +
        "); the probe at line " + std::to_string(data_.rows[probe_row].line) + " (t* " +
        fmt(q.tstar) + ", I " + fmt(engine::inertial_number(q.tstar, q.kstar)) + ") " +
        (agrees ? "agrees within its errors"
                : "disagrees (|z| " + fmt(std::max(z_ratio, z_nu), 2) +
                      " > 2): the limit does not hold here; tighten --limit-overlap and "
                      "--limit-inertial") +
        " (stress ratio z " + fmt(z_ratio, 2) + ", nu z " + fmt(z_nu, 2) + ")";
    return out;
  }

  std::vector<double> clamp(const Model& m, std::vector<double> th) const {
    for (std::size_t k = 0; k < th.size(); ++k)
      th[k] = std::clamp(th[k], m.params[k].lo, m.params[k].hi);
    return th;
  }

  // Levenberg-Marquardt from theta0 (evaluated: e0), `steps` evaluations at most, the last of
  // them at the minimum of a response surface. Columns of J0 that are NaN are found by forward
  // differences (one batch); later steps update J by Broyden's rule, so each step costs one run
  // per row. seen0: evaluations of this model made before (the screening's probe, the base
  // fit's points with the effect off), for the response surface and the chi2 profile.
  Fit fit(const Model& m, std::vector<double> theta0, Evaluation e0, Eigen::MatrixXd J0, int steps,
          Seen seen0 = {}) {
    const std::size_t P = m.params.size();
    Fit f;
    f.model = m;
    std::vector<std::vector<double>> probes;
    std::vector<std::size_t> cols;
    // friction raises every stress: probe mu towards where the residual says it should go
    const double mean_r = e0.r.size() ? e0.r.mean() : 0.0;
    auto probe_step = [&](std::size_t k) {
      const double h = m.params[k].step;
      return m.params[k].name == "mu" && mean_r > 0 ? -std::abs(h) : h;
    };
    for (std::size_t k = 0; k < P; ++k)
      if (J0.cols() <= static_cast<long>(k) || std::isnan(J0(0, k))) {
        std::vector<double> th = theta0;
        th[k] += probe_step(k);
        if (th[k] > m.params[k].hi || th[k] < m.params[k].lo) th[k] = theta0[k] - probe_step(k);
        probes.push_back(clamp(m, th));
        cols.push_back(k);
      }
    Seen seen = {{theta0, e0}};
    for (auto& s : seen0) seen.push_back(std::move(s));
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(e0.r.size(), P);
    // per column: Var(J_ik) / s_i^2, what the runs' noise puts into it (see information());
    // a forward difference over h has 2 / h^2; columns taken from J0 came from one
    Eigen::ArrayXd jn(P);
    for (std::size_t k = 0; k < P; ++k) jn[k] = 2.0 / std::pow(m.params[k].step, 2);
    for (std::size_t k = 0; k < P && static_cast<long>(k) < J0.cols(); ++k)
      if (!std::isnan(J0(0, k))) J.col(k) = J0.col(k);
    if (!probes.empty()) {
      const std::vector<Evaluation> pe = evaluate(m, probes, fit_rows_);
      for (std::size_t c = 0; c < cols.size(); ++c) {
        const std::size_t k = cols[c];
        const double h = probes[c][k] - theta0[k];
        if (!pe[c].ok) {
          f.note += "sensitivity run for " + m.params[k].name + " failed (" + pe[c].failure + "); ";
          continue;  // column stays 0: the parameter is not moved
        }
        J.col(k) = (pe[c].r - e0.r) / h;
        jn[k] = 2.0 / (h * h);
        seen.emplace_back(probes[c], pe[c]);
      }
    }
    std::vector<double> theta = theta0;
    Evaluation best = e0;
    double lambda = 1e-3, trust = 1.0;
    bool last_refused = false;
    const Eigen::VectorXd w = e0.sigma.array().inverse().square();
    f.stop = "steps used up";
    // the response surface: a linear model of r(theta) fitted to every evaluation near the best
    // one. Runs at nearly equal parameters differ by their chaotic noise, so the minimum of the
    // model is a better estimate than the luckiest run. Returns false when too few points.
    auto response_surface = [&]() {
      std::vector<std::size_t> near;
      for (std::size_t i = 0; i < seen.size(); ++i) {
        bool in = seen[i].second.ok;
        for (std::size_t k = 0; k < P; ++k)
          in = in && std::abs(seen[i].first[k] - theta[k]) <= 2.5 * std::abs(m.params[k].step);
        if (in) near.push_back(i);
      }
      if (near.size() < P + 2) return false;
      const long N = static_cast<long>(near.size()), Q = best.r.size();
      Eigen::MatrixXd X(N, P + 1), Y(N, Q);
      for (long i = 0; i < N; ++i) {
        X(i, 0) = 1.0;
        for (std::size_t k = 0; k < P; ++k) X(i, k + 1) = seen[near[i]].first[k] - theta[k];
        Y.row(i) = seen[near[i]].second.r.transpose();
      }
      const Eigen::MatrixXd coef = X.colPivHouseholderQr().solve(Y);  // (P+1) x Q
      const Eigen::VectorXd a = coef.row(0).transpose();
      const Eigen::MatrixXd B = coef.bottomRows(P).transpose();  // Q x P
      const Eigen::VectorXd wb = best.sigma.array().inverse().square();
      const Eigen::MatrixXd H = B.transpose() * wb.asDiagonal() * B;
      if (!(H.determinant() > 0)) return false;
      Eigen::VectorXd d = -H.ldlt().solve(B.transpose() * wb.asDiagonal() * a);
      std::vector<double> th = theta;
      for (std::size_t k = 0; k < P; ++k)
        th[k] += std::clamp(d[k], -2 * std::abs(m.params[k].step), 2 * std::abs(m.params[k].step));
      th = clamp(m, th);
      const Evaluation es = evaluate(m, {th}, fit_rows_)[0];
      ++f.iterations;
      f.trace.push_back({{"theta", th},
                         {"chi2", es.ok ? json(es.chi2) : json(nullptr)},
                         {"response_surface", true}});
      if (es.ok) seen.emplace_back(th, es);
      if (es.ok && es.chi2 < 2.0 * best.chi2) {
        theta = th;
        best = es;
        J = B;
        // a regression slope's variance: s^2 (X'X)^-1 on the slope's diagonal
        const Eigen::MatrixXd XtXi = (X.transpose() * X).inverse();
        for (std::size_t k = 0; k < P; ++k) jn[k] = XtXi(k + 1, k + 1);
      }
      return true;
    };
    // A coarse scan before the local steps (a candidate's fit: mu and the effect): one
    // evaluation at twice the probe's distance from "off", mu moved along its sensitivity to
    // keep the mean stress, then the response surface through it, the probe, the start and the
    // base fit's points. One probe's difference is a noisy slope: on the weak-rolling set the
    // first Gauss-Newton step from it went to mu_r 0.011 (truth 0.04, probe 0.05), the next
    // trials were refused on run noise alone (chi2 23 -> 48 at a 1e-2 change of mu) and the fit
    // ended at 0.020 +- 0.011, rejected at z 1.84. The scan's baseline, twice as long, is the
    // slope the steps need, and its point stays in the response surface after.
    int first_step = 0;
    if (P == 2 && steps >= 2 && probes.size() == 1 && cols[0] == 1 && J.col(1).norm() > 0) {
      const Parameter& ep = m.params[1];
      const double h = probes[0][1] - theta0[1];
      double x = std::clamp(theta0[1] + 2.0 * h, ep.lo, ep.hi);
      if (std::abs(x - theta0[1]) >= 1.5 * std::abs(h)) {
        const Eigen::VectorXd jm = J.col(0), jx = J.col(1);
        const double a = jm.dot(w.asDiagonal() * jm);
        const Eigen::VectorXd r_at = e0.r + jx * (x - theta0[1]);
        double dmu = a > 0 ? -jm.dot(w.asDiagonal() * r_at) / a : 0.0;
        const double mu_step = std::abs(m.params[0].step);
        dmu = std::clamp(dmu, -2.0 * mu_step, 2.0 * mu_step);  // within the response surface
        const std::vector<double> th = clamp(m, {theta0[0] + dmu, x});
        const Evaluation es = evaluate(m, {th}, fit_rows_)[0];
        ++f.iterations;
        f.trace.push_back(
            {{"theta", th}, {"chi2", es.ok ? json(es.chi2) : json(nullptr)}, {"scan", true}});
        first_step = 1;
        if (es.ok) {
          seen.emplace_back(th, es);
          if (response_surface()) first_step = 2;
          if (first_step == steps) {
            f.stop = "steps used up; ended at the response surface";
            f.converged = false;
          }
        } else {
          f.note += "scan run failed (" + es.failure + "); ";
        }
      }
    }
    for (int it = first_step; it < steps; ++it) {
      // the last evaluation goes to the response surface's minimum where it can be fitted
      if (it == steps - 1 && it > 0 && response_surface()) {
        f.stop = last_refused ? "chi2 stopped falling; ended at the response surface"
                              : "steps used up; ended at the response surface";
        f.converged = last_refused;
        break;
      }
      const Eigen::MatrixXd A = J.transpose() * w.asDiagonal() * J;
      const Eigen::VectorXd g = J.transpose() * w.asDiagonal() * best.r;
      Eigen::MatrixXd D = A.diagonal().asDiagonal();
      for (std::size_t k = 0; k < P; ++k)
        if (D(k, k) <= 0) D(k, k) = 1;  // a parameter with no sensitivity stays put
      const Eigen::VectorXd step = (A + lambda * D).ldlt().solve(-g);
      // trust region: at most twice the probed step per parameter, where the linear model was
      // seen to hold; runs are too noisy and the response too curved to trust it further
      std::vector<double> trial = theta;
      double shrink = 1.0;
      for (std::size_t k = 0; k < P; ++k) {
        const double radius = 2.0 * std::abs(m.params[k].step) * trust;
        if (A(k, k) > 0 && std::abs(step[k]) > radius)
          shrink = std::min(shrink, radius / std::abs(step[k]));
      }
      for (std::size_t k = 0; k < P; ++k)
        if (A(k, k) > 0) trial[k] += shrink * step[k];
      trial = clamp(m, trial);
      bool moved = false;
      for (std::size_t k = 0; k < P; ++k) moved = moved || std::abs(trial[k] - theta[k]) > 1e-9;
      if (!moved) {
        f.stop = "the step did not move (gradient zero or held by a bound)";
        f.converged = true;
        break;
      }
      const Evaluation et = evaluate(m, {trial}, fit_rows_)[0];
      ++f.iterations;
      f.trace.push_back({{"theta", trial}, {"chi2", et.ok ? json(et.chi2) : json(nullptr)}});
      if (et.ok) seen.emplace_back(trial, et);
      if (et.ok && et.chi2 < best.chi2) {
        const bool small_gain = best.chi2 - et.chi2 < 0.01 * best.chi2;
        Eigen::VectorXd dth(P);
        for (std::size_t k = 0; k < P; ++k) dth[k] = trial[k] - theta[k];
        J += ((et.r - best.r) - J * dth) * dth.transpose() / dth.squaredNorm();  // Broyden
        // the secant replaces J along u = dth / |dth| by a difference over |dth|
        const Eigen::ArrayXd u2 = dth.array().square() / dth.squaredNorm();
        jn = jn * (1.0 - u2).square() + u2 * 2.0 / dth.squaredNorm();
        theta = trial;
        best = et;
        lambda *= 0.1;
        trust = std::min(2.0, trust * 1.5);
        last_refused = false;
        if (small_gain) {  // converged to within the noise of the runs
          f.stop = "chi2 fell by less than 1%";
          f.converged = true;
          break;
        }
      } else {
        lambda *= 10.0;
        trust *= 0.4;
        last_refused = true;
        f.converged = true;  // unless a later step gains again
        f.stop = "chi2 stopped falling (the last step was refused)";
        if (!et.ok) f.note += "trial step failed (" + et.failure + "); ";
      }
      if (!last_refused) f.converged = false;
      // a candidate whose effect, two evaluations on, still sits within 1.5 s.e. of "off" has
      // no optimum away from it for the remaining steps to reach (it could not be adopted at
      // 2 s.e.); its steps go to the next candidate. (On the weak-rolling set load-dependent
      // friction took 5 steps, 40 runs, to end at alpha 1.07 +- 0.06.)
      if (P == 2 && it >= 1 && it + 1 < steps) {
        const Information now = information(J, jn, best);
        const double a = now.A(P - 1, P - 1), c = now.A(0, P - 1), b = now.A(0, 0);
        const double det = a * b - c * c;
        const double scale = std::max(1.0, best.chi2 / std::max<long>(1, best.r.size() - 2));
        if (now.resolved.back() && det > 0) {
          const double se = std::sqrt(b / det * scale);
          const double z = std::abs(theta.back() - m.params.back().start) / se;
          if (z < 0.75 * opt_.adopt_min_parameter_z) {
            f.stop = "the effect stays within " + fmt(0.75 * opt_.adopt_min_parameter_z, 2) +
                     " s.e. of off after " + std::to_string(it + 1) + " steps (z " + fmt(z, 2) +
                     "): no optimum away from it to reach";
            f.converged = true;
            break;
          }
        }
      }
    }
    f.theta = theta;
    f.eval = best;
    f.J = J;
    f.J_noise = jn;
    f.seen = seen;
    // covariance (J' W J)^-1 with the runs' noise taken out of J (information()), inflated by
    // the misfit when chi2/dof > 1. A parameter whose local sensitivity is all run noise gets
    // its s.e. from the chi2 profile of every evaluation instead (profile_se).
    const long n = best.r.size();
    const Information info = information(J, jn, best);
    const double scale = std::max(1.0, best.chi2 / std::max<long>(1, n - static_cast<long>(P)));
    f.se.assign(P, kInf);
    f.se_from.assign(P, "");
    f.resolved = info.resolved;
    std::vector<long> kept;  // the resolved parameters' covariance, from their block alone
    for (std::size_t k = 0; k < P; ++k)
      if (info.resolved[k]) kept.push_back(static_cast<long>(k));
    Eigen::MatrixXd Ak(kept.size(), kept.size());
    for (std::size_t a = 0; a < kept.size(); ++a)
      for (std::size_t b = 0; b < kept.size(); ++b) Ak(a, b) = info.A(kept[a], kept[b]);
    if (!kept.empty() && Eigen::LLT<Eigen::MatrixXd>(Ak).info() == Eigen::Success) {
      const Eigen::MatrixXd cov = Ak.inverse() * scale;
      for (std::size_t a = 0; a < kept.size(); ++a) {
        f.se[kept[a]] = std::sqrt(std::max(0.0, cov(a, a)));
        f.se_from[kept[a]] = "sensitivities";
      }
    }
    if (P > 1 && !std::isfinite(f.se.back())) {
      const double sp = profile_se(f, scale);
      if (std::isfinite(sp)) {
        f.se.back() = sp;
        f.se_from.back() = "chi2 profile";
      }
    }
    return f;
  }

  // The effect parameter's s.e. from the chi2 profile over every evaluation of the fit (mu
  // profiled out along its sensitivity): a parabola through chi2_p(theta_1) by least squares,
  // s.e. = sqrt(scale / c2) for chi2_p = c0 + c1 x + c2 x^2. The points span the screening's
  // probe and the LM steps, a baseline far longer than a probe step, so the run noise that
  // swamps a local difference is a small part of the curvature. Infinite when the parabola
  // does not curve upwards or fewer than 3 distinct values were evaluated.
  static double profile_se(const Fit& f, double scale) {
    const long P = static_cast<long>(f.theta.size());
    std::vector<std::pair<double, double>> pts;  // (theta_1 - fitted, profiled chi2)
    for (const auto& [th, e] : f.seen) {
      if (!e.ok || e.r.size() != f.J.rows()) continue;
      const Eigen::VectorXd w = e.sigma.array().inverse().square();
      const Eigen::VectorXd jm = f.J.col(0);
      const double a = jm.dot(w.asDiagonal() * jm);
      const double dmu = a > 0 ? -jm.dot(w.asDiagonal() * e.r) / a : 0.0;
      const Eigen::VectorXd rp = e.r + dmu * jm;
      pts.push_back({th[P - 1] - f.theta[P - 1], rp.dot(w.asDiagonal() * rp)});
    }
    std::vector<double> xs;
    for (auto& [x, _] : pts)
      if (std::none_of(xs.begin(), xs.end(), [&](double y) { return std::abs(y - x) < 1e-12; }))
        xs.push_back(x);
    if (xs.size() < 3) return kInf;
    Eigen::MatrixXd X(pts.size(), 3);
    Eigen::VectorXd y(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) {
      X(i, 0) = 1, X(i, 1) = pts[i].first, X(i, 2) = pts[i].first * pts[i].first;
      y[i] = pts[i].second;
    }
    const Eigen::VectorXd c = X.colPivHouseholderQr().solve(y);
    return c[2] > 0 ? std::sqrt(scale / c[2]) : kInf;
  }

  // The sensitivities in J are differences of runs a probe step h apart. The runs share their
  // seed, but the trajectory is chaotic, so each difference carries up to twice one run's
  // variance s^2, and J'WJ gains sum_i w_i 2 s_i^2 / h^2 that no parameter caused. On a
  // parameter the stresses barely feel (a +-15% size spread of soft spheres moves tau_xy by
  // about 2%, less than the packings' own scatter) that noise is all J holds, and J'WJ claimed
  // an s.e. of w of 0.033 where w = 0.15 could not be told from 0. The expected noise (at its
  // bound for independent runs) is subtracted; a parameter whose remaining information is not
  // 2 standard deviations of that noise term above zero is not resolved, and its information
  // is set to 0. The covariance of two columns' noise (it depends on the runs they share) is
  // left out.
  struct Information {
    Eigen::MatrixXd A;
    std::vector<bool> resolved;
  };
  // jn: per column, Var(J_ik) / s_i^2 (2 / h^2 for a forward difference over h, less where
  // later secant steps or the response surface measured the slope over a longer baseline).
  static Information information(const Eigen::MatrixXd& J, const Eigen::ArrayXd& jn,
                                 const Evaluation& e) {
    const Eigen::VectorXd w = e.sigma.array().inverse().square();
    Information info{J.transpose() * w.asDiagonal() * J, {}};
    const Eigen::ArrayXd noise = run_noise_weights(e);  // w_i s_i^2
    for (long k = 0; k < info.A.rows(); ++k) {
      const double expected = jn[k] * noise.sum();
      const double sd = std::sqrt(2.0 * (jn[k] * noise).square().sum());  // chi2_1 per row
      info.A(k, k) -= expected;
      info.resolved.push_back(info.A(k, k) > 2.0 * sd);
      if (!info.resolved.back()) {
        info.A.row(k).setZero();
        info.A.col(k).setZero();
      }
    }
    return info;
  }

  // per quantity w_i s_i^2: the runs' variance (sigma^2 less the measurement's) in the weights
  static Eigen::ArrayXd run_noise_weights(const Evaluation& e) {
    const Eigen::ArrayXd s2 = e.sigma.array().square(), a2 = e.meas_rel.array().square();
    return (s2 - a2).max(0.0) / s2;
  }

  // What the design could have seen, from the fitted rows' errors (2 s.e., about 95%): the
  // smallest uniform change of tau_xy, were mu held; and per candidate, the smallest effect
  // parameter that stands out once mu is refit (its sensitivity's part mu cannot absorb), with
  // the tau_xy change it makes, and the effect sizes the data rule out when none is adopted.
  json stated_power(const Fit& fb, const std::vector<Fit>& fits, int chosen) const {
    const std::vector<Quantity> q = quantities(fit_rows_);
    const Eigen::VectorXd w = fb.eval.sigma.array().inverse().square();
    double wxy = 0;
    std::vector<long> xy;
    for (std::size_t k = 0; k < q.size(); ++k)
      if (q[k].what == "tau_xy") xy.push_back(static_cast<long>(k)), wxy += w[k];
    auto pct = [](double ln_change) { return 100.0 * (std::exp(ln_change) - 1.0); };
    json out = {{"confidence", "2 s.e. (about 95%)"},
                {"uniform_tau_xy_change_pct", wxy > 0 ? json(pct(2.0 / std::sqrt(wxy))) : json()},
                {"uniform_meaning",
                 "the smallest change of tau_xy, the same at every fitted row, that the fitted "
                 "rows' errors resolve (mu held)"}};
    json cands = json::array();
    for (std::size_t c = 0; c < fits.size(); ++c) {
      const Fit& f = fits[c];
      if (f.J.cols() < 2) continue;
      const Eigen::VectorXd wf = f.eval.sigma.array().inverse().square();
      const Eigen::VectorXd j0 = f.J.col(0), j1 = f.J.col(1);
      const double a00 = j0.dot(wf.asDiagonal() * j0), a01 = j0.dot(wf.asDiagonal() * j1);
      const Eigen::VectorXd perp = a00 > 0 ? Eigen::VectorXd(j1 - (a01 / a00) * j0) : j1;
      const Parameter& ep = f.model.params.back();
      // the effect column's run noise out, as in information()
      const bool resolved = f.resolved.size() > 1 && f.resolved.back();
      const double jn1 = f.J_noise[f.J_noise.size() - 1];
      const double info = perp.dot(wf.asDiagonal() * perp) - jn1 * run_noise_weights(f.eval).sum();
      json e = {{"name", f.model.name}, {"parameter", ep.name}, {"resolved", resolved}};
      if (resolved && info > 0) {
        const double dmin = 2.0 / std::sqrt(info);
        double rms_xy = 0;
        const Eigen::ArrayXd s2 =
            (f.eval.sigma.array().square() - f.eval.meas_rel.array().square()).max(0.0);
        for (long k : xy)  // its noise out too
          rms_xy += std::max(0.0, perp[k] * perp[k] - jn1 * s2[k]) * dmin * dmin / xy.size();
        e["min_detectable_change"] = dmin;
        e["tau_xy_change_rms_pct_at_it"] = pct(std::sqrt(rms_xy));
      }
      if (static_cast<int>(c) != chosen && std::isfinite(f.se.back())) {
        // the 2 s.e. interval of the fitted parameter: sizes outside it are ruled out
        e["ruled_out_beyond"] = {std::max(ep.lo, f.theta.back() - 2 * f.se.back()),
                                 std::min(ep.hi, f.theta.back() + 2 * f.se.back())};
        e["off_value"] = ep.start;
      } else if (static_cast<int>(c) != chosen) {
        e["ruled_out_beyond"] = nullptr;
        e["off_value"] = ep.start;
        e["ruled_out_note"] =
            "nothing: the tau change this parameter makes is within the runs' noise here";
      }
      cands.push_back(e);
    }
    out["candidates"] = cands;
    return out;
  }

  // ---- statistics and reporting ---------------------------------------------------------

  static double rms(const Eigen::VectorXd& r) {
    return r.size() ? std::sqrt(r.squaredNorm() / r.size()) : NAN;
  }

  // small-sample corrected criteria on chi2 scaled by the overdispersion c (QAICc)
  static double aicc(double chi2, double c, long n, long k) {
    return chi2 / c + 2.0 * k + (n - k - 1 > 0 ? 2.0 * k * (k + 1) / (n - k - 1) : kInf);
  }
  static double bic(double chi2, double c, long n, long k) {
    return chi2 / c + k * std::log(static_cast<double>(n));
  }

  json parameters_json(const Fit& f) const {
    json j = json::object();
    const engine::Material& mat = data_.material;
    for (std::size_t k = 0; k < f.theta.size(); ++k) {
      const Parameter& p = f.model.params[k];
      json e = {{"value", f.theta[k]}, {"se", f.se[k]}, {"meaning", p.meaning}};
      if (!p.unit.empty()) e["unit"] = p.unit;
      const Candidate* c = find_candidate(f.model.name);
      if (k > 0 && c && engine::find_param(c->engine_row)->unit == "k_n d^n") {  // in newtons too
        e["value_n"] = f.theta[k] * engine::elastic_force_unit_n(mat);
        e["se_n"] = f.se[k] * engine::elastic_force_unit_n(mat);
      }
      j[p.name] = e;
    }
    if (f.model.name == "load_dependent_friction")
      j["f_ref_n"] = {{"value", scales_.force_ref * engine::elastic_force_unit_n(mat)},
                      {"meaning", "reference load (fixed: geometric mean contact force)"}};
    return j;
  }

  // Weighted straight-line fit of residual against each covariate; the strongest relation.
  json diagnose(const Evaluation& e, const std::vector<std::size_t>& rows,
                const std::vector<RunSummary>& baseline) const {
    const std::vector<Quantity> q = quantities(rows);
    std::map<std::size_t, std::size_t> pos;
    for (std::size_t k = 0; k < rows.size(); ++k) pos[rows[k]] = k;
    // covariates per row, logged by the baseline runs or given in the data
    auto covariate = [&](std::size_t i, const std::string& c) -> double {
      const MeasuredRow& r = data_.rows[i];
      const RunSummary& s = baseline[pos[i]];
      const double g = r.shear_rate;
      if (c == "ln_contact_force") return std::log(s.contact_force_mean * force_unit_n(s, r));
      if (c == "ln_stress") return std::log(s.stress.yy * stress_unit_pa(s, r));
      if (c == "ln_shear_rate") return std::log(g);
      if (c == "nu") return r.mode == engine::Mode::volume ? r.nu : s.nu;
      if (c == "ln_inertial_number") return std::log(inertial_number(s, r));
      if (c == "ln_contact_time_ratio") return std::log(std::max(s.contact_time_ratio, 1e-3));
      if (c == "load_ratio") return load_ratio(r);
      if (c == "failure_point") return is_failure_point(r) ? 1.0 : 0.0;
      auto it = r.covariates.find(c);
      return it == r.covariates.end() ? NAN : it->second;
    };
    std::vector<std::string> covs = {"ln_contact_force",   "ln_stress",
                                     "ln_shear_rate",      "nu",
                                     "ln_inertial_number", "ln_contact_time_ratio"};
    // points of shear to failure: sigma_S/sigma_p (1 for steady flow) and which rows they are
    if (std::any_of(data_.rows.begin(), data_.rows.end(),
                    [](const MeasuredRow& r) { return is_failure_point(r); }))
      covs.insert(covs.end(), {"load_ratio", "failure_point"});
    for (const MeasuredRow& r : data_.rows)
      for (const auto& [k, _] : r.covariates)
        if (std::find(covs.begin(), covs.end(), k) == covs.end()) covs.push_back(k);
    json out = json::array(), offsets = json::array();
    json best;
    double best_t = 0;
    for (const std::string series : {"tau_yy", "tau_xy", "stress_ratio"}) {
      // residual series: per row; the ratio's residual is r_xy - r_yy
      std::vector<double> y, s, xrow;
      std::vector<std::size_t> rid;
      for (std::size_t i : rows) {
        double ry = NAN, rx = NAN, sy = NAN, sx = NAN;
        for (std::size_t k = 0; k < q.size(); ++k)
          if (q[k].row == i) {
            if (q[k].what == "tau_yy") ry = e.r[k], sy = e.sigma[k];
            if (q[k].what == "tau_xy") rx = e.r[k], sx = e.sigma[k];
          }
        double v = NAN, sv = NAN;
        if (series == "tau_yy") v = ry, sv = sy;
        if (series == "tau_xy") v = rx, sv = sx;
        if (series == "stress_ratio") v = rx - ry, sv = std::hypot(sx, sy);
        if (std::isnan(v)) continue;
        y.push_back(v);
        s.push_back(sv);
        rid.push_back(i);
      }
      if (y.size() < 3) continue;
      {  // the series' weighted mean: an offset no slope shows (mu refit leaves it in the ratio)
        double sw = 0, sy1 = 0, chi = 0;
        for (std::size_t k = 0; k < y.size(); ++k)
          sw += 1 / (s[k] * s[k]), sy1 += y[k] / (s[k] * s[k]);
        const double mean = sy1 / sw;
        for (std::size_t k = 0; k < y.size(); ++k) chi += std::pow((y[k] - mean) / s[k], 2);
        const double se = std::sqrt(std::max(1.0, chi / (y.size() - 1.0)) / sw);
        offsets.push_back({{"residual", series}, {"mean", mean}, {"se", se}, {"t", mean / se}});
      }
      for (const std::string& c : covs) {
        std::vector<double> x;
        bool ok = true;
        for (std::size_t i : rid) {
          x.push_back(covariate(i, c));
          ok = ok && std::isfinite(x.back());
        }
        if (!ok) continue;
        // weighted least squares y = a + b x
        double sw = 0, sx1 = 0, sy1 = 0;
        for (std::size_t k = 0; k < y.size(); ++k) {
          const double w = 1 / (s[k] * s[k]);
          sw += w, sx1 += w * x[k], sy1 += w * y[k];
        }
        const double xm = sx1 / sw, ym = sy1 / sw;
        double sxx = 0, sxy = 0, syy = 0;
        for (std::size_t k = 0; k < y.size(); ++k) {
          const double w = 1 / (s[k] * s[k]);
          sxx += w * (x[k] - xm) * (x[k] - xm);
          sxy += w * (x[k] - xm) * (y[k] - ym);
          syy += w * (y[k] - ym) * (y[k] - ym);
        }
        if (!(sxx > 0) || !(syy > 0)) continue;
        const double b = sxy / sxx, r2 = sxy * sxy / (sxx * syy);
        const double chi = std::max(0.0, syy - b * sxy);
        const double dof = static_cast<double>(y.size()) - 2.0;
        const double se_b = std::sqrt(std::max(1.0, chi / std::max(1.0, dof)) / sxx);
        const double t = b / se_b;
        json rel = {{"residual", series}, {"covariate", c}, {"slope", b},      {"slope_se", se_b},
                    {"r2", r2},           {"t", t},         {"rows", y.size()}};
        out.push_back(rel);
        if (std::abs(t) > best_t) best_t = std::abs(t), best = rel;
      }
    }
    json d = {{"relations", out}, {"offsets", offsets}};
    const bool strong = best_t >= 3.0 && best.value("r2", 0.0) >= 0.5;
    d["pattern"] = strong ? best : json(nullptr);
    d["summary"] = strong ? pattern_text(best)
                          : "no relation between the residual and a covariate "
                            "stands above the noise (|t| < 3 or R^2 < 0.5)";
    return d;
  }

  static std::string fmt(double v, int p = 3) {
    char b[64];
    std::snprintf(b, sizeof b, "%.*g", p, v);
    return b;
  }

  static std::string pattern_text(const json& rel) {
    const std::string res = rel["residual"], cov = rel["covariate"];
    const double b = rel["slope"];
    std::string s = "ln(sim/measured) of " + res + " " + (b < 0 ? "falls" : "rises") + " with " +
                    cov + " (slope " + fmt(b) + " +- " + fmt(rel["slope_se"].get<double>(), 2) +
                    ", R^2 " + fmt(rel["r2"].get<double>(), 2) + ")";
    if (cov == "ln_contact_force" || cov == "ln_stress") {
      if (b > 0)
        s += ": the model is too stiff or frictional at high load and too weak at low load, as "
             "friction that falls with contact load (or adhesion at low load) would produce";
      else
        s += ": the model is too weak at high load and too strong at low load";
    } else if (cov == "ln_shear_rate" || cov == "ln_inertial_number") {
      s += ": a rate-dependent mismatch (restitution, stiffness or the regime)";
    } else if (cov != "nu") {
      s += ": related to a covariate of the measurement, not to a contact property the "
           "candidates vary";
    }
    return s;
  }

  json row_table(const std::vector<std::size_t>& rows, const Evaluation& before,
                 const Evaluation& after, bool heldout) const {
    json t = json::array();
    const std::vector<Quantity> q = quantities(rows);
    std::map<std::size_t, std::size_t> pos;
    for (std::size_t k = 0; k < rows.size(); ++k) pos[rows[k]] = k;
    for (std::size_t k = 0; k < q.size(); ++k) {
      const MeasuredRow& r = data_.rows[q[k].row];
      const RunSummary& sb = before.runs[pos[q[k].row]];
      json e = {{"line", r.line},
                {"mode", r.mode == engine::Mode::volume ? "volume" : "stress"},
                {"quantity", q[k].what},
                {"shear_rate_s", r.shear_rate},
                {"measured", q[k].measured},
                {"measured_u", q[k].u},
                {"simulated_before", simulated(sb, r, q[k].what).first},
                {"residual_before", before.r[k]},
                {"heldout", heldout},
                {"kstar", sb.params.kstar},
                {"contact_force_mean_n", sb.contact_force_mean * force_unit_n(sb, r)},
                {"inertial_number", inertial_number(sb, r)},
                {"contact_time_ratio", sb.contact_time_ratio}};
      if (r.mode == engine::Mode::volume)
        e["nu"] = r.nu;
      else
        e["tau0_pa"] = r.tau0_pa;
      if (is_failure_point(r)) e["sigma_s_pa"] = r.sigma_s_pa, e["quantity"] = "tau_y";
      for (const auto& [c, v] : r.covariates) e[c] = v;
      if (after.ok) {
        e["simulated_after"] = simulated(after.runs[pos[q[k].row]], r, q[k].what).first;
        e["residual_after"] = after.r[k];
      }
      t.push_back(e);
    }
    return t;
  }
};

// The residual patterns each candidate makes (covariates of the diagnosis, "offset" for a
// series' weighted mean): the screening probes first the candidates the residual points to.
static const std::vector<std::string>& signature(const std::string& candidate) {
  static const std::vector<std::string> none;
  const Candidate* c = find_candidate(candidate);
  return c ? c->signature : none;
}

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

BudgetNeeds Calibrator::needs() const {
  const std::size_t C = opt_.candidates.size();
  const int lo = std::max(1, opt_.min_iterations), hi = std::max(lo, opt_.max_iterations);
  BudgetNeeds b;
  const std::size_t probe = probe_runs();
  const std::size_t RR = all_runs();  // one evaluation of every row, in runs
  b.least = 2 * RR + base_fit_runs(lo) + probe;
  b.error_model_typical = 2 * ((RR + 2) / 3);
  b.full = 2 * RR + b.error_model_typical + base_fit_runs(hi) + C * candidate_fit_runs(hi) + probe;
  return b;
}

json Calibrator::run() {
  split_rows();
  reserved_ = probe_runs();
  const std::size_t R = data_.rows.size();
  const std::size_t RR = all_runs();  // one evaluation of every row, in runs
  // 0. the budget, planned before any run. The least a calibration is: the baseline at two
  // packings and the base fit; what every candidate fitted needs besides, with an error model
  // that gives a third of the rows two more packings.
  const std::size_t C = opt_.candidates.size();
  const int lo_steps = std::max(1, opt_.min_iterations);
  const int hi_steps = std::max(lo_steps, opt_.max_iterations);
  const BudgetNeeds bn = needs();
  const std::size_t least = bn.least, error_model_typical = bn.error_model_typical, full = bn.full;
  if (opt_.run_budget < least)
    throw engine::ParamError(
        "run_budget", "run_budget must cover at least the baseline at two packings (" +
                          std::to_string(2 * RR) + " runs for " + std::to_string(R) +
                          " rows) and the base fit (" + std::to_string(base_fit_runs(lo_steps)) +
                          "): at least " + std::to_string(least) + ", got " +
                          std::to_string(opt_.run_budget) +
                          "; fitting every candidate needs about " + std::to_string(full));
  json budget = {
      {"limit", opt_.run_budget},
      {"least", least},
      {"full", full},
      {"per_run_kind",
       {{"baseline", 2 * RR},
        {"error_model_typical", error_model_typical},
        {"base_fit", {{"min", base_fit_runs(lo_steps)}, {"max", base_fit_runs(hi_steps)}}},
        {"candidate_fit",
         {{"min", candidate_fit_runs(lo_steps)}, {"max", candidate_fit_runs(hi_steps)}}}}}};
  {
    std::string note = "budget " + std::to_string(opt_.run_budget) + " runs: baseline " +
                       std::to_string(2 * RR) + ", error model as needed (typically " +
                       std::to_string(error_model_typical) + "), base fit " +
                       std::to_string(base_fit_runs(lo_steps)) + "-" +
                       std::to_string(base_fit_runs(hi_steps)) + ", " +
                       std::to_string(candidate_fit_runs(lo_steps)) + "-" +
                       std::to_string(candidate_fit_runs(hi_steps)) +
                       " per candidate fitted, in the order the residual points to";
    if (opt_.run_budget < full)
      note += "; fitting all " + std::to_string(C) + " candidates would need about " +
              std::to_string(full) + " (--run-budget " + std::to_string(full) +
              "): the screening decides which are fitted";
    const json cost = calibration_cost(data_, opt_);
    char cb[160];
    std::snprintf(cb, sizeof cb,
                  "; estimated at most %.3g CPU-hours (%.3g per run at the dearest row)",
                  cost["cpu_hours"].get<double>(), cost["dearest_row_cpu_hours"].get<double>());
    note += cb;
    budget["cost_estimate"] = cost;
    budget["plan_note"] = note;
    if (opt_.progress) {
      CalibrationProgress pr;
      pr.phase = "plan";
      pr.note = note;
      opt_.progress(pr);
    }
  }

  // 1. baseline: the declared properties at every row, at two packings; 2. the error model
  phase_ = "baseline";
  Model base = make_model("base");
  const std::vector<double> declared = {data_.material.mu};
  std::vector<std::size_t> all = fit_rows_;
  all.insert(all.end(), heldout_rows_.begin(), heldout_rows_.end());
  Evaluation e_all = evaluate(base, {declared}, all)[0];
  if (!e_all.ok)
    throw std::runtime_error("the declared properties cannot be simulated at " + e_all.failure);
  row_particles_.assign(R, opt_.particles);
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
  auto subset = [&](const Evaluation& e, const std::vector<std::size_t>& rows) {
    std::vector<RunSummary> s;
    for (std::size_t i : rows)
      s.push_back(e.runs[std::find(all.begin(), all.end(), i) - all.begin()]);
    return compare(rows, s);
  };
  const Evaluation e0 = subset(e_all, fit_rows_);
  const Evaluation h0 = heldout_rows_.empty()
                            ? Evaluation{}
                            : pair_mean(subset(e_all, heldout_rows_),
                                        e_rep.ok ? subset(e_rep, heldout_rows_) : Evaluation{});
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

  // 3. base fit: mu alone, with as many steps as leave the screening and two full fits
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
  const long n = e0.r.size();

  // held-out rows at two packings (the same two for every model): a choice that rests on a
  // few rows must not rest on one chaotic realisation of each
  auto heldout_eval = [&](const Fit& f) {
    if (heldout_rows_.empty()) return Evaluation{};
    phase_ = "held-out";
    return pair_mean(evaluate(f.model, {f.theta}, heldout_rows_)[0],
                     evaluate(f.model, {f.theta}, heldout_rows_, kReplicateSeedShift)[0]);
  };
  // The fit's own evaluation is the best of its trials, so the luckiest realisation of the
  // run noise; the criterion takes the mean of it and another packing at the same parameters
  // (the same second packing for every model: common random numbers across candidates). The
  // second packing alone never entered the fit: the candidates' evidence is taken there.
  auto final_eval = [&](Fit& f) {
    phase_ = "final evaluations";
    f.second = evaluate(f.model, {f.theta}, fit_rows_, kReplicateSeedShift)[0];
    f.final = pair_mean(f.eval, f.second);
  };
  final_eval(fb);
  const Evaluation hb = heldout_eval(fb);

  // 4. screening: the budget goes first to what the residual points to. The base fit's residual
  // (mu refit) is diagnosed; each candidate's signature (the covariates its effect moves the
  // residual along) gives its strongest |t|, and the candidates are fitted in that order, while
  // the budget lasts. Where no candidate's pattern reaches screen_min_t and the base fit's chi2
  // is consistent with the errors (p >= 0.05), there is nothing to explain and none is fitted.
  Evaluation fb_all;
  {
    std::vector<RunSummary> s = fb.eval.runs;
    if (hb.ok) s.insert(s.end(), hb.runs.begin(), hb.runs.end());
    fb_all = compare(all, s);
  }
  const json diagnosis_base = diagnose(fb_all, all, e_all.runs);
  const double base_dof = static_cast<double>(n - 1);
  const double base_p = base_dof > 0 && std::isfinite(fb.eval.chi2)
                            ? boost::math::cdf(boost::math::complement(
                                  boost::math::chi_squared(base_dof), fb.eval.chi2))
                            : NAN;
  const bool base_consistent = std::isfinite(base_p) && base_p >= 0.05;
  struct Screen {
    std::string name;
    double pattern_t = 0;  // the strongest |t| of the residual among its signature's
    std::string pattern;
    bool fitted = false;
    std::string reason;
  };
  std::vector<Screen> screens;
  for (const std::string& c : opt_.candidates) {
    Screen s;
    s.name = c;
    const auto& sig = signature(c);
    for (const json& rel : diagnosis_base["relations"])
      if (std::find(sig.begin(), sig.end(), rel["covariate"].get<std::string>()) != sig.end() &&
          std::abs(rel["t"].get<double>()) > s.pattern_t) {
        s.pattern_t = std::abs(rel["t"].get<double>());
        s.pattern =
            rel["residual"].get<std::string>() + " vs " + rel["covariate"].get<std::string>();
      }
    if (std::find(sig.begin(), sig.end(), "offset") != sig.end())
      for (const json& off : diagnosis_base["offsets"])
        if (off["residual"] == "stress_ratio" && std::abs(off["t"].get<double>()) > s.pattern_t) {
          s.pattern_t = std::abs(off["t"].get<double>());
          s.pattern = "offset of " + off["residual"].get<std::string>();
        }
    screens.push_back(s);
  }
  std::stable_sort(screens.begin(), screens.end(),
                   [](const Screen& a, const Screen& b) { return a.pattern_t > b.pattern_t; });
  std::vector<std::size_t> fit_order;
  for (std::size_t k = 0; k < screens.size(); ++k) {
    Screen& s = screens[k];
    if (base_consistent && s.pattern_t < opt_.screen_min_t)
      s.reason = "not fitted: the base fit's residual is consistent with the errors (p " +
                 fmt(base_p, 2) + ") and shows no pattern this effect makes (strongest |t| " +
                 fmt(s.pattern_t, 2) + " < " + fmt(opt_.screen_min_t, 2) + "); a fit would cost " +
                 std::to_string(candidate_fit_runs(lo_steps)) + "-" +
                 std::to_string(candidate_fit_runs(hi_steps)) + " runs";
    else
      fit_order.push_back(k);
  }

  // 5. full fits: mu and the effect's parameter, from the base fit with the effect off (mu's
  // sensitivity carries over; the effect's is probed), the base fit's points beside it
  std::vector<Fit> fits;
  std::vector<Evaluation> held;
  std::vector<std::size_t> fit_screen;  // fits[k] is screens[fit_screen[k]]
  for (std::size_t pos = 0; pos < fit_order.size(); ++pos) {
    Screen& s = screens[fit_order[pos]];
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
      f.rejected_early = "its parameter lies within " + fmt(opt_.adopt_min_parameter_z) +
                         " s.e. of the effect switched off (z " + fmt(own.z_off) + ")";
    if (f.rejected_early.empty()) {
      final_eval(f);
      held.push_back(heldout_eval(f));
    } else {
      f.rejected_early += "; its second packing and held-out rows were not run (" +
                          std::to_string(nf() + 2 * nh()) + " runs left to the next candidate)";
      held.push_back(Evaluation{});
    }
    fits.push_back(std::move(f));
    fit_screen.push_back(fit_order[pos]);
    s.fitted = true;
    s.reason = s.pattern.empty() ? "fitted: the base fit's residual is not consistent with the "
                                   "errors (p " +
                                       fmt(base_p, 2) + ")"
                                 : "fitted: the residual shows " + s.pattern + " (|t| " +
                                       fmt(s.pattern_t, 2) + ")";
    step_.clear();
  }
  json screening = json::array();
  for (std::size_t k = 0; k < screens.size(); ++k) {
    const Screen& s = screens[k];
    screening.push_back(
        {{"name", s.name},
         {"order", k + 1},
         {"pattern_t", s.pattern_t},
         {"pattern", s.pattern.empty() ? json(nullptr) : json(s.pattern)},
         {"fitted", s.fitted},
         {"reason", s.reason},
         {"fit_cost_runs",
          {{"min", candidate_fit_runs(lo_steps)}, {"max", candidate_fit_runs(hi_steps)}}}});
  }

  // 4. choose: QAICc with the overdispersion of the best-fitting model, and held-out error.
  // The criterion's chi2 counts every row: the fitted rows plus the held-out rows as
  // predictions at the fitted parameters. Fitted rows alone let the chaotic run noise decide (a
  // candidate whose runs happened to land close to a few noisy rows wins, as restitution did
  // over the true, load-dependent friction on another build of the engine); predictions of rows
  // the fit never saw weigh only what generalises, and over-fitting costs chi2 there.
  // Packings that disagree at a model's fitted parameters: a row near jamming can be stable at
  // the declared properties and bistable at a candidate's (one packing jams, the other flows;
  // on the worked example the friction fit's second packing lost 6500 in chi2 at one such row).
  // Each quantity's simulation variance in the comparison is at least what the two packings'
  // difference d at the same parameters shows (d^2 / 2 for one packing, d^2 / 4 for their mean),
  // the largest over the models compared, so that one row's bistability decides no choice.
  Eigen::ArrayXd spread2 = Eigen::ArrayXd::Zero(n);
  auto widen_spread = [&](const Fit& f) {
    if (f.eval.ok && f.second.ok && f.second.r.size() == n)
      spread2 = spread2.max((f.eval.r - f.second.r).array().square());
  };
  widen_spread(fb);
  for (const Fit& f : fits) widen_spread(f);
  auto reweigh = [&](Evaluation& e, double share) {
    if (!e.ok || e.r.size() != n) return;
    for (long k = 0; k < n; ++k)
      e.sigma[k] = std::sqrt(
          std::max(e.sigma[k] * e.sigma[k], e.meas_rel[k] * e.meas_rel[k] + share * spread2[k]));
    e.chi2 = (e.r.array() / e.sigma.array()).square().sum();
  };
  auto reweigh_fit = [&](Fit& f) {
    reweigh(f.final, 0.25);
    reweigh(f.second, 0.5);
  };
  reweigh_fit(fb);
  for (Fit& f : fits) reweigh_fit(f);
  json bistable_at_fit = json::array();
  {
    const std::vector<Quantity> q = quantities(fit_rows_);
    for (long k = 0; k < n; ++k)
      if (std::sqrt(spread2[k]) > 3.0 * std::sqrt(2.0) * fb.eval.sigma[k])
        bistable_at_fit.push_back({{"line", data_.rows[q[k].row].line},
                                   {"quantity", q[k].what},
                                   {"packing_difference_ln", std::sqrt(spread2[k])}});
  }
  const long n_held = hb.ok ? static_cast<long>(hb.r.size()) : 0;
  const long n_ic = n + n_held;
  auto chi2_ic = [&](const Fit& f, const Evaluation& h) {
    if (!f.final.ok) return kInf;  // rejected by its own fit, never evaluated at two packings
    return f.final.chi2 + (n_held > 0 ? (h.ok ? h.chi2 : kInf) : 0.0);
  };
  const double base_chi2_ic = chi2_ic(fb, hb);
  double c_hat = base_chi2_ic / std::max<long>(1, n_ic - 1);
  for (std::size_t k = 0; k < fits.size(); ++k)
    c_hat = std::min(c_hat, chi2_ic(fits[k], held[k]) / std::max<long>(1, n_ic - 2));
  c_hat = std::max(1.0, c_hat);
  const double base_ic = aicc(base_chi2_ic, c_hat, n_ic, 1);
  const double base_heldout = hb.ok ? rms(hb.r) : NAN;
  json candidates = json::array();
  std::vector<std::size_t> supported;
  int chosen = -1;
  double chosen_ic = base_ic;
  for (std::size_t k = 0; k < fits.size(); ++k) {
    const Fit& f = fits[k];
    const double chi2_all = chi2_ic(f, held[k]);
    const double ic = aicc(chi2_all, c_hat, n_ic, 2), b = bic(chi2_all, c_hat, n_ic, 2);
    const double hr = held[k].ok ? rms(held[k].r) : NAN;
    const OwnVerdict own = own_verdict(f);
    const bool at_bound = own.at_bound;
    const double z_off = own.z_off;
    // the evidence from the fit: what moving the parameter from "off" to its fitted value did
    // to the chi2 of the second packing, which the fit never saw (mu at each model's own fit):
    // a likelihood-ratio z, sqrt(delta chi2 / c). A fit that merely followed its own runs'
    // noise gains nothing there.
    const double d_chi2_second = fb.second.ok && f.second.ok ? fb.second.chi2 - f.second.chi2 : NAN;
    const double z_second =
        std::isfinite(d_chi2_second) ? std::sqrt(std::max(0.0, d_chi2_second) / c_hat) : NAN;
    const bool holds = std::isfinite(z_second) && z_second >= opt_.adopt_min_parameter_z;
    const bool significant =
        holds && (!std::isfinite(z_off) || z_off >= opt_.adopt_min_parameter_z);
    const bool ic_ok = ic <= base_ic - opt_.adopt_min_ic_gain && !at_bound && significant;
    // held out: clearly better than the base fit, and within a few noise levels of the data
    // (an effect that leaves most of the residual does not explain it)
    const double held_noise =
        held[k].ok ? std::sqrt(held[k].sigma.squaredNorm() / held[k].sigma.size()) : NAN;
    // The ratio rule has power only where the two held-out RMS errors differ by more than the
    // noise of an RMS over the held-out quantities, ~ noise sqrt(2 / n): on 3 rows at noise 0.05
    // that is 0.04, and 0.062 against 0.059 vetoed a candidate that won the criterion (which
    // counts the held-out rows too) by 18.8. There the ratio rule abstains and says so.
    const double ratio_resolution =
        held[k].ok ? held_noise * std::sqrt(2.0 / std::max<long>(1, held[k].r.size())) : NAN;
    const bool ratio_abstains = std::isfinite(hr) && std::abs(hr - base_heldout) < ratio_resolution;
    const bool ratio_ok =
        std::isfinite(hr) && (hr <= opt_.adopt_max_heldout_ratio * base_heldout || ratio_abstains);
    const bool noise_ok = std::isfinite(hr) && hr <= opt_.adopt_max_heldout_noise * held_noise;
    const bool held_ok = heldout_rows_.empty() || (ratio_ok && noise_ok);
    // which rule decided, in words
    std::string decided;
    if (!f.rejected_early.empty())
      decided = "rejected: " + f.rejected_early;
    else if (at_bound)
      decided = "rejected: its parameter ends on a bound of its range";
    else if (!holds)
      decided = "rejected: its fit does not hold at the second packing (delta chi2 " +
                fmt(d_chi2_second) + " from the effect switched off, z " + fmt(z_second) +
                "; needs " + fmt(opt_.adopt_min_parameter_z) + ")";
    else if (!significant)
      decided = "rejected: its parameter lies within " + fmt(opt_.adopt_min_parameter_z) +
                " s.e. of the effect switched off (z " + fmt(z_off) + ")";
    else if (!(ic <= base_ic - opt_.adopt_min_ic_gain))
      decided = "rejected by the criterion: delta QAICc " + fmt(ic - base_ic) + " (needs <= -" +
                fmt(opt_.adopt_min_ic_gain) + ")";
    else if (!heldout_rows_.empty() && !ratio_ok)
      decided = "rejected by the held-out rows: RMS " + fmt(hr) + " against the base fit's " +
                fmt(base_heldout) + " (needs <= " + fmt(opt_.adopt_max_heldout_ratio) +
                "x, resolvable to " + fmt(ratio_resolution, 2) + ")";
    else if (!heldout_rows_.empty() && !noise_ok)
      decided = "rejected by the held-out rows: RMS " + fmt(hr) + " is more than " +
                fmt(opt_.adopt_max_heldout_noise) + "x their noise " + fmt(held_noise, 2);
    else
      decided = "supported by the criterion (delta QAICc " + fmt(ic - base_ic) + ")" +
                (heldout_rows_.empty() ? std::string()
                 : ratio_abstains      ? "; the held-out ratio rule abstained: RMS " + fmt(hr) +
                                        " against " + fmt(base_heldout) +
                                        " is within their resolution " + fmt(ratio_resolution, 2)
                                  : "; held-out RMS " + fmt(hr) + " against " + fmt(base_heldout));
    json cj = {
        {"name", f.model.name},
        {"parameters", parameters_json(f)},
        {"aicc", std::isfinite(ic) ? json(ic) : json(nullptr)},
        {"bic", std::isfinite(b) ? json(b) : json(nullptr)},
        {"delta_aicc", std::isfinite(ic) ? json(ic - base_ic) : json(nullptr)},
        {"chi2", f.eval.chi2},
        {"chi2_two_packings", f.final.ok ? json(f.final.chi2) : json(nullptr)},
        {"rejected_early", !f.rejected_early.empty()},
        {"chi2_heldout", held[k].ok ? json(held[k].chi2) : json(nullptr)},
        {"rms_log_error", rms(f.eval.r)},
        {"heldout_rms_log_error", std::isfinite(hr) ? json(hr) : json(nullptr)},
        {"heldout_residuals", heldout_residuals_json(held[k])},
        {"supported", ic_ok && held_ok},
        {"decided_by", decided},
        {"heldout_ratio_abstained", ratio_abstains},
        {"parameter_at_bound", at_bound},
        {"parameter_z_from_off", std::isfinite(z_off) ? json(z_off) : json(nullptr)},
        {"se_from", f.se_from.back()},
        {"chi2_second_packing", f.second.ok ? json(f.second.chi2) : json(nullptr)},
        {"delta_chi2_second_packing",
         std::isfinite(d_chi2_second) ? json(d_chi2_second) : json(nullptr)},
        {"z_second_packing", std::isfinite(z_second) ? json(z_second) : json(nullptr)},
        {"converged", f.converged},
        {"stop", f.stop},
        {"screening_pattern_t", screens[fit_screen[k]].pattern_t},
        {"heldout_noise_rms_log", std::isfinite(held_noise) ? json(held_noise) : json(nullptr)},
        {"iterations", f.iterations},
        {"trace", f.trace}};
    if (!f.note.empty()) cj["note"] = f.note;
    candidates.push_back(cj);
    if (ic_ok && held_ok) supported.push_back(k);
  }
  // Of the supported candidates the best by QAICc. One within the margin is named as an
  // alternative the data cannot rule out. (The held-out RMS used to break such ties: an
  // unweighted statistic of 3 rows whose weighted chi2 is already in the criterion, it flipped
  // with the run noise, 0.067 against 0.071, and named cohesion for hidden friction.)
  std::string choice_note;
  for (std::size_t k : supported) {
    const double ic = candidates[k]["aicc"].get<double>();
    if (chosen < 0 || ic < chosen_ic) chosen = static_cast<int>(k), chosen_ic = ic;
  }
  json alternatives = json::array();
  for (std::size_t k : supported)
    if (static_cast<int>(k) != chosen &&
        candidates[k]["aicc"].get<double>() - candidates[chosen]["aicc"].get<double>() <
            opt_.adopt_min_ic_gain)
      alternatives.push_back(candidates[k]["name"]);
  if (!alternatives.empty())
    choice_note = "within " + fmt(opt_.adopt_min_ic_gain) +
                  " of the chosen QAICc: " + alternatives.dump() +
                  "; the data barely tell them apart";
  const Fit& final_fit = chosen >= 0 ? fits[chosen] : fb;
  const Evaluation& final_held = chosen >= 0 ? held[chosen] : hb;

  // 5. the verdict on what is left
  Evaluation final_all;
  {
    std::vector<RunSummary> s = final_fit.eval.runs;
    if (final_held.ok) s.insert(s.end(), final_held.runs.begin(), final_held.runs.end());
    final_all = compare(all, s);
  }
  const double dof = static_cast<double>(n - final_fit.theta.size());
  const double chi2_dof = final_fit.eval.chi2 / std::max(1.0, dof);
  const double noise = std::sqrt(e0.sigma.squaredNorm() / std::max<long>(1, n));
  const json diagnosis_after = diagnose(final_all, all, e_all.runs);
  // with errors that carry the real scatter between packings, a chi2 the errors make
  // improbable is a residual the model does not explain (not "consistent with the noise")
  const double chi2_p = dof > 0 && std::isfinite(final_fit.eval.chi2)
                            ? boost::math::cdf(boost::math::complement(
                                  boost::math::chi_squared(dof), final_fit.eval.chi2))
                            : NAN;
  const bool unexplained = std::isfinite(chi2_p) ? chi2_p < 0.01 : chi2_dof > 3.0;
  const json power = stated_power(fb, fits, chosen);
  const json limit = limit_report(final_fit);

  json j;
  j["effect"] = chosen >= 0 ? json(fits[chosen].model.name) : json(nullptr);
  j["parameters"] = parameters_json(final_fit);
  j["alternatives"] = alternatives;  // supported candidates the data cannot tell from the choice
  if (!choice_note.empty()) j["choice_note"] = choice_note;
  j["base_fit"] = {{"parameters", parameters_json(fb)},
                   {"trace", fb.trace},
                   {"converged", fb.converged},
                   {"stop", fb.stop},
                   {"chi2_second_packing", fb.second.ok ? json(fb.second.chi2) : json(nullptr)},
                   {"declared_mu", data_.material.mu},
                   {"aicc", base_ic},
                   {"bic", bic(base_chi2_ic, c_hat, n_ic, 1)},
                   {"chi2", fb.eval.chi2},
                   {"chi2_two_packings", fb.final.chi2},
                   {"chi2_heldout", hb.ok ? json(hb.chi2) : json(nullptr)},
                   {"rms_log_error", rms(fb.eval.r)},
                   {"heldout_rms_log_error", hb.ok ? json(rms(hb.r)) : json(nullptr)},
                   {"heldout_residuals", heldout_residuals_json(hb)}};
  j["rms_log_error_before"] = rms(e0.r);
  j["rms_log_error_after"] = rms(final_fit.eval.r);
  j["heldout_rms_log_error_before"] = h0.ok ? json(rms(h0.r)) : json(nullptr);
  j["heldout_rms_log_error_after"] = final_held.ok ? json(rms(final_held.r)) : json(nullptr);
  j["chi2_per_dof_before"] = e0.chi2 / std::max<long>(1, n);
  j["chi2_per_dof_after"] = chi2_dof;
  j["candidates"] = candidates;
  j["overdispersion"] = c_hat;
  j["replicate"] = scatter_report;  // the simulation's scatter between packings, per row
  j["power"] = power;
  j["unexplained_residual"] = {
      {"flag", unexplained},
      {"chi2_per_dof", chi2_dof},
      {"chi2_p_value", std::isfinite(chi2_p) ? json(chi2_p) : json(nullptr)},
      {"follows", unexplained && diagnosis_after["pattern"].is_object()
                      ? diagnosis_after["pattern"]["covariate"]
                      : json(nullptr)},
      {"noise_rms_log", noise},
      {"summary", unexplained
                      ? "a residual beyond the uncertainties remains (chi2/dof " + fmt(chi2_dof) +
                            ", p " + fmt(chi2_p, 2) + "), unexplained by the candidates; " +
                            diagnosis_after["summary"].get<std::string>()
                      : "the remaining residual is consistent with the uncertainties "
                        "(chi2/dof " +
                            fmt(chi2_dof) + ", p " + fmt(chi2_p, 2) + ")"}};
  j["diagnosis_before"] = diagnosis_before;
  j["diagnosis_base_fit"] = diagnosis_base;
  j["diagnosis_after"] = diagnosis_after;
  json rows = row_table(fit_rows_, e0, final_fit.eval, false);
  if (!heldout_rows_.empty())
    for (auto& e : row_table(heldout_rows_, h0, final_held, true)) rows.push_back(e);
  if (!limit.is_null()) {  // every mapped row says what was simulated
    for (json& r : rows)
      for (const json& m : limit["rows"])
        if (m["line"] == r["line"]) r["simulated_at"] = m["simulated"];
  }
  j["rows"] = rows;
  j["rate_independent_limit"] = limit;
  j["fit_rows"] = fit_rows_.size();
  j["heldout_rows"] = heldout_rows_.size();
  j["material"] = {{"name", data_.material.name},
                   {"diameter_m", data_.material.diameter_m},
                   {"density_kg_m3", data_.material.density_kg_m3},
                   {"exponent", data_.material.exponent},
                   {"k_n", data_.material.k_n},
                   {"mu", data_.material.mu},
                   {"eps", data_.material.eps}};
  j["settings"] = {{"particles", opt_.particles},
                   {"max_particles", opt_.max_particles},
                   {"run_budget", opt_.run_budget},
                   {"seed", opt_.seed},
                   {"target_se", opt_.target_se},
                   {"max_strain", opt_.max_strain},
                   {"candidates", opt_.candidates},
                   {"engine_version", engine::engine_version()},
                   {"adopt_min_ic_gain", opt_.adopt_min_ic_gain},
                   {"adopt_max_heldout_ratio", opt_.adopt_max_heldout_ratio},
                   {"adopt_max_heldout_noise", opt_.adopt_max_heldout_noise},
                   {"adopt_min_parameter_z", opt_.adopt_min_parameter_z},
                   {"max_row_noise", opt_.max_row_noise},
                   {"screen_min_t", opt_.screen_min_t},
                   {"max_packing_sd", opt_.max_packing_sd}};
  j["runs"] = runs_;
  j["run_budget"] = opt_.run_budget;
  j["runs_by_phase"] = phase_runs_;
  budget["used"] = phase_runs_;
  // points of shear to failure: their shear tests' stage runs per phase (within "used"), run in
  // this process even where the other runs went to a server
  if (!shear_phase_runs_.empty()) {
    budget["shear_test_stage_runs"] = shear_phase_runs_;
    budget["shear_tests_ran_here"] = true;
  }
  budget["total"] = runs_;
  j["budget"] = budget;
  j["screening"] = screening;
  j["packings_disagree_at_fit"] = bistable_at_fit;
  j["lm_steps"] = {{"base_fit", base_steps}, {"max", hi_steps}, {"min", lo_steps}};
  j["runs_executed"] = executed_;
  j["runs_cached"] = cached_;
  j["runs_failed"] = failed_;
  j["wall_seconds"] = elapsed();
  return j;
}

json Calibrator::plan(std::size_t n_rows, double noise) {
  const std::size_t R = data_.rows.size();
  for (const std::string& c : opt_.candidates) make_model(c);
  fit_rows_.resize(R);
  std::iota(fit_rows_.begin(), fit_rows_.end(), 0);
  row_particles_.assign(R, opt_.particles);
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
  sens.push_back(ln_values(evaluate(base, {{mu + mu_step}}, fit_rows_)[0]) - ln0);
  steps.push_back(mu_step);
  for (const std::string& c : opt_.candidates) {
    phase_ = "plan " + c;
    const Model m = make_model(c);
    const Parameter& ep = m.params[1];
    const double probe = std::clamp(ep.start + ep.step, ep.lo, ep.hi);
    names.push_back(c);
    sens.push_back(ln_values(evaluate(m, {{mu, probe}}, fit_rows_)[0]) - ln0);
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
      dropped.push_back({{"mode", r.mode == engine::Mode::volume ? "volume" : "stress"},
                         {"nu", r.nu},
                         {"tau0_pa", r.tau0_pa},
                         {"shear_rate_s", r.shear_rate},
                         {"failed_for", who}});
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
  // greedy forward selection of rows
  std::vector<std::size_t> chosen;
  const std::size_t want = std::min(n_rows, pool.size());
  while (chosen.size() < want) {
    double best = -1;
    std::size_t pick = pool.front();
    for (std::size_t i : pool) {
      std::vector<std::size_t> d = chosen;
      d.push_back(i);
      const double sc = separation(d, nullptr);
      if (sc > best) best = sc, pick = i;
    }
    chosen.push_back(pick);
    pool.erase(std::find(pool.begin(), pool.end(), pick));
  }
  json out;
  json rows = json::array();
  for (std::size_t i : chosen) {
    const MeasuredRow& r = data_.rows[i];
    json e = {{"mode", r.mode == engine::Mode::volume ? "volume" : "stress"},
              {"shear_rate_s", r.shear_rate},
              {"kstar", e0.runs[i].params.kstar}};
    if (r.mode == engine::Mode::volume)
      e["nu"] = r.nu;
    else
      e["tau0_pa"] = r.tau0_pa;
    json sj = json::object();
    for (std::size_t k = 0; k < q.size(); ++k)
      if (q[k].row == i && q[k].what == "tau_xy")
        for (std::size_t c = 0; c < names.size(); ++c) sj[names[c]] = sens[c][k];
    e["tau_xy_ln_change_per_probe"] = sj;
    rows.push_back(e);
  }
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
              {"shear_test_stage_runs", shear_phase_runs_[phase_]}};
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

}  // namespace

nlohmann::json plan_rows(const Dataset& data, const CalibrationOptions& options,
                         const PlanOptions& plan) {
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
  auto add = [&](engine::Mode mode, double nu, double tau0, double g) {
    MeasuredRow r;
    r.line = static_cast<int>(grid.rows.size()) + 1;  // the grid's own numbering
    r.mode = mode;
    r.nu = nu;
    r.tau0_pa = tau0;
    r.shear_rate = g;
    r.tau_yy = r.tau_xy = 1.0;  // placeholders: the plan compares simulations with each other
    r.tau_yy_u = r.tau_xy_u = plan.noise;
    if (mode == engine::Mode::stress) r.nu_measured = 0.5, r.nu_u = 0.25 * plan.noise * 0.5;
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
  if (tau_ref > 0)
    for (double g : rates)
      for (double f : {0.1, 0.316, 1.0, 3.16}) add(engine::Mode::stress, 0, f * tau_ref, g);
  Calibrator c(grid, options);
  json out = c.plan(plan.rows, plan.noise);
  out["tau_ref_pa"] = tau_ref;
  out["shear_rates_s"] = rates;
  return out;
}

BudgetNeeds budget_needs(const Dataset& data, const CalibrationOptions& options) {
  Calibrator c(data, options);
  c.split_rows();
  return c.needs();
}

nlohmann::json calibration_cost(const Dataset& data, const CalibrationOptions& options) {
  engine::RunCostEstimator estimate;
  double dearest = 0, mean = 0;
  for (const MeasuredRow& row : data.rows) {
    RunParams p = run_settings(options);
    set_condition(p, data.material, row.mode, row.nu, row.tau0_pa, row.shear_rate);
    into_limit(p, options);
    if (is_failure_point(row)) {  // its stage 2: at sigma_S, the protocol's strain limit
      p.tstar *= load_ratio(row);
      p.max_strain = options.shear_test.failure_strain;
    }
    const engine::RunCost c = estimate(p);
    dearest = std::max(dearest, c.cpu_hours);
    mean += c.cpu_hours / static_cast<double>(data.rows.size());
  }
  return {{"runs", options.run_budget},
          {"cpu_hours", dearest * static_cast<double>(options.run_budget)},
          {"mean_row_cpu_hours", mean},
          {"dearest_row_cpu_hours", dearest},
          {"ns_per_particle_step", engine::kNsPerParticleStep}};
}

nlohmann::json evaluate_declared(const Dataset& data, const CalibrationOptions& options) {
  Calibrator c(data, options);
  return c.declared_rows();
}

nlohmann::json run_calibration(const Dataset& data, const CalibrationOptions& options) {
  Calibrator c(data, options);
  return c.run();
}

}  // namespace regimemap::calibrate
