#pragma once
// The calibration loop's own parts (not an interface: calibrate/calibration.hpp is). One
// Calibrator runs one calibration; its member functions live in the file of what they do:
//   calibration.cpp         the loop (run) and its phases: baseline, base fit, candidate fits
//   calibration_budget.cpp  the run budget: what each part costs, the plan said up front
//   calibrator_runs.cpp     parameters -> runs: a model's runs at rows, batches, shear tests
//   comparison.cpp          runs -> residuals: quantities, units, weights, two packings
//   error_model.cpp         the simulation's scatter between packings, settled before any fit
//   fitting.cpp             Levenberg-Marquardt with a scan and a response surface, the s.e.
//   selection.cpp           screening by the residual's pattern and the adoption rules
//   diagnosis.cpp           the residual against the covariates
//   limit_probe.cpp         the rate-independent limit's rows and its probe
//   calibration_report.cpp  the report's tables: parameters, rows, power, held-out residuals
//   calibration_plan.cpp    --plan and the declared properties' rows

#include <Eigen/Dense>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "batch/run_batch.hpp"
#include "calibrate/calibration.hpp"
#include "calibrate/yield_rows.hpp"
#include "engine/rate_independent_limit.hpp"

namespace regimemap::calibrate::internal {

using engine::RunParams;
using engine::RunSummary;
using nlohmann::json;

constexpr double kInf = std::numeric_limits<double>::infinity();

constexpr std::uint64_t kReplicateSeedShift = 1000003;

// The K a level's shear test is raised to where one packing's points scatter more than the data
// allow (one step: at K 4 a point's structural scatter of ~0.15 in ln falls to ~0.075,
// calibrate/measurements/yield_point_n/).
constexpr int kShearTestPackings = 4;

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

using Seen = std::vector<std::pair<std::vector<double>, Evaluation>>;  // (theta, evaluation)

// Each quantity's simulation variance at least share * d2 (a packing difference or a flip's
// jump d: d^2 / 2 for one packing, d^2 / 4 for the mean of two), beside the measurement's own
// (comparison.cpp).
void widen_by(Evaluation& e, const Eigen::ArrayXd& d2, double share);

struct Fit {
  Model model;
  std::vector<double> theta, se;
  std::vector<bool> resolved;        // per parameter: its sensitivity stands above the runs' noise
  std::vector<std::string> se_from;  // per parameter: "sensitivities" | "chi2 profile" | ""
  Evaluation eval;
  Evaluation second;       // the fitted rows at the fit's parameters at the second packing
  Evaluation final;        // mean of eval and second: the criterion's
  Eigen::MatrixXd J;       // d r / d theta at theta
  Eigen::ArrayXd J_noise;  // per column: Var(J_ik) / (run variance of quantity i)
  // per quantity: the squared jump (ln) of a row that flipped within the fit at --max-particles,
  // where no larger N is left (its errors widened by it, fitting.cpp); 0 elsewhere
  Eigen::ArrayXd flip2;
  // fitted rows were raised to a larger N after this fit ended: its result was rerun there, its
  // parameters not yet (refit_after_raises)
  bool rows_raised_after = false;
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
  bool no_se = false;  // the parameter's s.e. could not be taken (z_off is then 0)
  // why it is not min_z s.e. from "off", in words
  std::string off_reason(double min_z) const;
};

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

// One candidate in the screening: the residual's strongest pattern among those its effect
// makes, and whether it was fitted and why (or why not).
struct Screen {
  std::string name;
  double pattern_t = 0;  // the strongest |t| of the residual among its signature's
  int relations = 0;     // how many relations that strongest |t| was taken from
  double min_t = 0;      // the |t| it must reach: screen_min_t corrected for them (Sidak)
  std::string pattern;
  bool fitted = false;
  std::string reason;
  // why its place is not its pattern's: it cannot make the pattern where every row runs at one
  // rate and stiffness (the rate-independent limit), or the material's liquid content
  std::string placed;
  bool preferred = false;  // first among equal patterns (a liquid-bridge effect, wet material)
  bool excluded = false;   // not fitted whatever the residual shows (needs a liquid, dry)
};

// The screening's pieces (selection.cpp; exposed for tests): one candidate's place from the
// base fit's diagnosis ({"relations": [{residual, covariate, t}], "offsets": [...]}), and the
// order they are fitted in.
Screen screen_candidate(const std::string& candidate, const json& diagnosis, double screen_min_t,
                        bool one_rate_and_stiffness, double liquid);
void order_screens(std::vector<Screen>& screens);

// The choice among the supported candidates (indices into ic, their QAICc): the lowest, with
// those within min_ic_gain of it as alternatives; where any lies within min_ic_separation of it,
// none (chosen -1) and the tied named, the lowest first (selection.cpp).
struct IcChoice {
  int chosen = -1;
  std::vector<std::size_t> alternatives, tied;
};
IcChoice choose_by_ic(const std::vector<double>& ic, const std::vector<std::size_t>& supported,
                      double min_ic_gain, double min_ic_separation);

// The Gauss-Newton step d that minimises |W^1/2 (r + J d)|^2 (w: the weights W's diagonal)
Eigen::VectorXd gauss_newton_step(const Eigen::MatrixXd& J, const Eigen::VectorXd& w,
                                  const Eigen::VectorXd& r);

// The rows of a trial that jumped from the linear model: z per quantity (q's order) is its
// departure from best + J dtheta in combined errors; the rows of the quantities above flip_z
// where they are one or two (at three or more the step itself moved the data: the fit's trust
// region, not the error model, answers that). Empty: none (fitting.cpp).
std::vector<std::size_t> flipped_rows(const Eigen::ArrayXd& z, const std::vector<Quantity>& q,
                                      double flip_z);

// The cohesion intercept of a least-squares line through (sigma_S, tau_y); NAN under 2 points.
double cohesion_intercept(const std::vector<std::pair<double, double>>& points);
// The s of (measured - off) = s (probe - off), least squares over the levels whose three
// intercepts are finite; NAN where none is, or the probe moved none.
double intercept_secant(const std::vector<double>& measured, const std::vector<double>& off,
                        const std::vector<double>& probe);

// One calibration's state between the phases of Calibrator::run(), in the order they fill it.
struct Loop {
  // 0. the budget
  int lo_steps = 1, hi_steps = 1;  // the LM steps a fit may take
  json budget;                     // planned up front; "used" is added at the end
  // 1-2. baseline and error model
  std::vector<std::size_t> all;  // the fitted rows, then the held-out ones (the rows kept)
  Evaluation e_all, e_rep;       // the declared properties at every kept row, two packings
  Evaluation e0, h0;             // of them: the fitted rows; the held-out rows (their mean)
  json scatter_report, diagnosis_before;
  // 3. base fit, and the error model again at its parameters (rescatter_at_base_fit)
  int base_steps = 0;
  long n = 0;  // quantities fitted
  Fit fb;
  Evaluation hb;             // its held-out rows (the mean of its two packings)
  Evaluation hb_a, hb_b;     // the two
  json scatter_at_base_fit;  // the packings' scatter there, per row (replicate.at_base_fit)
  // 4-5. screening and candidate fits
  json diagnosis_base;
  double base_p = NAN;                  // the base fit's chi2 p-value
  bool one_rate_and_stiffness = false;  // every row inside the limit at one (t*_sim, I_sim)
  std::vector<Screen> screens;
  std::vector<std::size_t> fit_order;  // indices into screens, in the order they are fitted
  std::vector<Fit> fits;
  std::vector<Evaluation> held;            // per fit: its held-out rows (the mean of two packings)
  std::vector<Evaluation> held_a, held_b;  // per fit: the two (not run: not ok)
  std::vector<std::size_t> fit_screen;     // fits[k] is screens[fit_screen[k]]
  // 6. the choice
  json candidates, alternatives, bistable_at_fit;
  std::string choice_note;
  int chosen = -1;  // index into fits, -1: no effect adopted
  long n_ic = 0;    // quantities the criterion counts (fitted and held out)
  double c_hat = 1, base_ic = 0, base_chi2_ic = 0;
  json limit;  // the rate-independent limit's rows and probe (null: no row mapped)
};

class Calibrator {
 public:
  static std::string fmt(double v, int p = 3) {  // "%.*g": the reports' numbers
    char b[64];
    std::snprintf(b, sizeof b, "%.*g", p, v);
    return b;
  }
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
  // the last parameter's s.e. from the chi2 profile of the fit's evaluations (fitting.cpp; a
  // pure function of the fit)
  static double profile_se(const Fit& f, double scale);
  std::vector<double> level_intercepts(const std::vector<std::size_t>& rows,
                                       const Evaluation* e) const;  // fitting.cpp
  double intercept_secant(const std::vector<std::size_t>& rows, const Evaluation& off,
                          const Evaluation& probe) const;
  // why the error model set row i aside (its quantity `what`, simulated and stated noise)
  std::string set_aside_reason(std::size_t i, const std::string& what, double sim_sd,
                               double stated) const;

 private:
  const Dataset& data_;
  const CalibrationOptions& opt_;
  std::chrono::steady_clock::time_point t0_;
  std::vector<std::size_t> fit_rows_, heldout_rows_;
  Scales scales_;
  std::vector<int> row_particles_;  // per data row: N (raised where packings disagree)
  std::vector<int> row_packings_;   // per data row: K of its shear test (points of failure)
  std::map<std::pair<std::size_t, std::string>, Scatter> scatter_;  // per (row, quantity)
  // the error model's packings at the declared properties: per (row, quantity), each packing's
  // ln value and its run's relative s.e. (measure_scatter)
  std::map<std::pair<std::size_t, std::string>, std::vector<std::pair<double, double>>>
      declared_packings_;
  std::map<std::string, std::size_t> phase_runs_;          // where the runs went
  std::map<std::string, std::size_t> shear_phase_tests_;   // of them, shear tests (one run each)
  std::map<std::string, std::size_t> shear_phase_stages_;  // their stages (1 + points each)
  std::size_t runs_ = 0, executed_ = 0, cached_ = 0, failed_ = 0;
  std::size_t error_model_shortfall_ = 0;  // runs the error model needed beyond its share
  std::size_t reserved_ = 0;               // kept for the end: the probe of the limit
  std::string phase_;                      // the budget's phase the runs go to
  // the runs made while it lives go to `phase`, then the phase before is restored
  class PhaseScope {
   public:
    PhaseScope(Calibrator& c, std::string phase)
        : c_(c), before_(std::exchange(c.phase_, std::move(phase))) {}
    ~PhaseScope() { c_.phase_ = std::move(before_); }
    PhaseScope(const PhaseScope&) = delete;
    PhaseScope& operator=(const PhaseScope&) = delete;

   private:
    Calibrator& c_;
    std::string before_;
  };
  std::string step_;  // what in it (a candidate's name), for the progress

  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

  // ---- the loop's phases (calibration.cpp unless said) -------------------------------------
  void plan_budget(Loop& loop);  // calibration_budget.cpp
  void settle_baseline(Loop& loop);
  void fit_base(Loop& loop);
  void screen(Loop& loop);  // selection.cpp
  void fit_candidates(Loop& loop);
  // one Gauss-Newton step at the new N (its second packing and held-out pair) for every model
  // whose fitted rows were raised after its fit (Fit::rows_raised_after), the base fit first
  void refit_after_raises(Loop& loop);
  bool refit_at_new_n(Fit& f, Evaluation& held, Evaluation& held_a, Evaluation& held_b);
  std::size_t base_refit_runs() const { return 2 * nf() + 2 * nh(); }
  void rescreen_after(Loop& loop, std::size_t pos);  // selection.cpp
  json diagnose_fit(const Loop& loop, const Fit& f, const Evaluation& held) const;
  void choose(Loop& loop);                      // selection.cpp
  json report(const Loop& loop) const;          // calibration_report.cpp
  json screening_json(const Loop& loop) const;  // selection.cpp
  Evaluation subset(const Loop& loop, const Evaluation& e,
                    const std::vector<std::size_t>& rows) const;
  // the held-out rows' pair mean; a and b, when given, get its two packings
  Evaluation heldout_eval(const Fit& f, Evaluation* a = nullptr, Evaluation* b = nullptr);
  void final_eval(Fit& f);

  // ---- parameters -> runs (calibrator_runs.cpp) --------------------------------------------
  // mapping: where the row lies below the rate-independent limit, what was simulated instead
  RunParams params_for(std::size_t i, const Model& m, const std::vector<double>& th,
                       std::uint64_t seed_shift, engine::LimitMapping* mapping = nullptr) const;
  Model make_model(const std::string& name) const;
  std::vector<Evaluation> evaluate(const Model& m, const std::vector<std::vector<double>>& thetas,
                                   const std::vector<std::size_t>& rows,
                                   std::uint64_t seed_shift = 0);
  batch::BatchResult run_all(const std::vector<RunParams>& runs);
  std::vector<RunSummary> run_failure_points(const FailurePointPlan& plan);

  // ---- runs -> residuals (comparison.cpp) --------------------------------------------------
  std::vector<Quantity> quantities(const std::vector<std::size_t>& rows) const;
  double stress_unit_pa(const RunSummary& s, const MeasuredRow& row) const;
  double force_unit_n(const RunSummary& s, const MeasuredRow& row) const;
  double inertial_number(const RunSummary& s, const MeasuredRow& row) const;
  std::pair<double, double> simulated(const RunSummary& s, const MeasuredRow& row,
                                      const std::string& what) const;
  double kappa(std::size_t row, const std::string& what) const;
  Evaluation pair_mean(const Evaluation& a, const Evaluation& b) const;
  Evaluation compare(const std::vector<std::size_t>& rows, std::vector<RunSummary> runs) const;
  double limit_factor(const RunSummary& s, std::size_t row) const;

  // ---- the run budget (calibration_budget.cpp) ---------------------------------------------
  // Runs of each part of the loop, from the numbers of fitted (nf) and held-out (nh) rows: every
  // model's fit ends with its fitted rows at a second packing and its held-out rows at two.
  // (in runs: a level's points of shear to failure cost one shear test, calibrate/yield_rows.hpp)
  std::size_t nf() const { return evaluation_runs(data_, fit_rows_); }
  std::size_t nh() const { return evaluation_runs(data_, heldout_rows_); }
  std::size_t all_runs() const;
  std::size_t base_fit_runs(int steps) const;
  std::size_t candidate_fit_runs(int steps) const;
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

  // ---- the error model (error_model.cpp) ---------------------------------------------------
  json measure_scatter(const Model& base, const std::vector<double>& declared,
                       const std::vector<std::size_t>& all, Evaluation& e_all, Evaluation& e_rep,
                       long cap, std::vector<std::size_t>& set_aside);
  // 3b. the scatter measured again where the fits start, from the runs the base fit made there
  // anyway, and every evaluation so far weighed with it
  void rescatter_at_base_fit(Loop& loop);
  // kappa of one (row, quantity) from `dof` degrees of freedom of ln scatter (sum of squares ss
  // about the packing groups' means) against the runs' mean squared relative s.e. b2, shrunk
  // towards the median of all quantities' (kappa_pool) with 2 degrees of freedom of prior
  static Scatter shrunk_scatter(double ss, int dof, double b2, double kappa_pool, int packings);

  // ---- rows raised after the error model (error_model.cpp) -------------------------------
  Loop* loop_ = nullptr;   // the calibration in progress (run()), whose evaluations a raise patches
  double kappa_pool_ = 1;  // the error model's median kappa (measure_scatter)
  // e (over `rows_of_e`) with its runs at `rows` replaced by model m's at th (seed shift), and
  // compared again; not ok where a new run failed
  Evaluation patched(const Model& m, const std::vector<double>& th, const Evaluation& e,
                     const std::vector<std::size_t>& rows_of_e,
                     const std::vector<std::size_t>& rows, std::uint64_t seed_shift);
  // target (over rows_of_target) with its runs at `rows` taken from src (one run per row of
  // `rows`, in order), compared again
  Evaluation with_runs(const Evaluation& target, const std::vector<std::size_t>& rows_of_target,
                       const std::vector<std::size_t>& rows, const Evaluation& src) const;
  // runs a raise of these rows costs outside the fit in progress: the declared properties at
  // two packings, and every finished evaluation of them (each fit's result and second packing,
  // each model's held-out pair)
  std::size_t raise_cost_outside(const std::vector<std::size_t>& rows) const;
  // rows whose runs flipped between flowing and jammed within a fit, or whose two packings at a
  // model's result disagree as the error model's bistable rows do: each to 4x N (up to
  // max_particles), its scatter measured again at the declared properties there, and every
  // finished evaluation of it rerun; `why` goes to the report (replicate.rows_raised_after_it).
  // false (nothing changed) where a run at the larger N failed.
  bool raise_rows(const std::vector<std::size_t>& rows, json why);
  // after a model's result is run at two packings (f.eval and f.second; its held-out pair ha,
  // hb): the rows whose packings lie more than max_packing_sd apart in ln, raised where the
  // budget covers it
  void settle_pairs(const Fit& f, const Evaluation& ha, const Evaluation& hb);

  // ---- fitting (fitting.cpp) ---------------------------------------------------------------
  static OwnVerdict own_verdict(const Fit& f);
  std::vector<double> clamp(const Model& m, std::vector<double> th) const;
  Fit fit(const Model& m, std::vector<double> theta0, Evaluation e0, Eigen::MatrixXd J0, int steps,
          Seen seen0 = {});
  class FitInProgress;  // one fit's state and its parts (fitting.cpp)
  // f.se, f.se_from and f.resolved from f.J, f.J_noise and f.eval's weights (end of fit)
  static void standard_errors(Fit& f);
  static Information information(const Eigen::MatrixXd& J, const Eigen::ArrayXd& jn,
                                 const Evaluation& e);
  static Eigen::ArrayXd run_noise_weights(const Evaluation& e);

  // ---- the rate-independent limit (limit_probe.cpp) ----------------------------------------
  std::vector<std::pair<std::size_t, engine::LimitMapping>> mapped_rows() const;
  std::size_t probe_runs() const { return mapped_rows().empty() ? 0 : 1; }
  json limit_report(const Fit& final_fit);

  // ---- the residual against the covariates (diagnosis.cpp) ---------------------------------
  json diagnose(const Evaluation& e, const std::vector<std::size_t>& rows,
                const std::vector<RunSummary>& baseline) const;
  static std::string pattern_text(const json& rel);

  // ---- the report's tables (calibration_report.cpp) ----------------------------------------
  json heldout_residuals_json(const Evaluation& h) const;
  json stated_power(const Fit& fb, const std::vector<Fit>& fits, int chosen) const;
  json parameters_json(const Fit& f) const;
  json row_table(const std::vector<std::size_t>& rows, const Evaluation& before,
                 const Evaluation& after, bool heldout) const;

  // ---- statistics and formatting -----------------------------------------------------------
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
  // Why the declared model's runs fail, and where a run that only ran out of strain says what
  // would let it settle (on the wet-bead set the default strain limit 30 left one preshear at
  // nu s.e. 0.000523 against its target 0.0005, and the message named no way out).
  std::string declared_failure(const std::string& failure) const {
    std::string m = "the declared properties cannot be simulated at " + failure;
    if (failure.find("strain limit") != std::string::npos)
      m += "; a longer run (--max-strain, now " + fmt(opt_.max_strain) +
           ") or looser targets (--target-se, now " + fmt(opt_.target_se) +
           "; a level's preshear --preshear-nu-target, now " +
           fmt(opt_.shear_test.preshear.target_se_nu) + ") or more particles (--particles, now " +
           std::to_string(opt_.particles) + ") let it settle";
    return m;
  }
};

}  // namespace regimemap::calibrate::internal
