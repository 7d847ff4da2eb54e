#include "calibrate/calibration.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <stdexcept>

#include "calibrate/effects.hpp"
#include "engine/run.hpp"

namespace regimemap::calibrate {

using engine::RunParams;
using engine::RunSummary;
using nlohmann::json;

const std::vector<std::string>& candidate_names() {
  static const std::vector<std::string> names = {"load_dependent_friction", "cohesion",
                                                 "rolling_resistance", "restitution",
                                                 "contact_exponent"};
  return names;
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
  // variance of a run about the mean of its packings / the batch-means variance of one run
  // (>= 1): measured by a replicate of the baseline at another seed
  double replica_inflation = 1;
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
  std::vector<RunSummary> runs;  // per row of the subset
  double chi2 = kInf;
};

class Calibrator {
 public:
  Calibrator(const Dataset& d, const CalibrationOptions& o) : data_(d), opt_(o) {
    t0_ = std::chrono::steady_clock::now();
  }

  json run();

 private:
  const Dataset& data_;
  const CalibrationOptions& opt_;
  std::chrono::steady_clock::time_point t0_;
  std::vector<std::size_t> fit_rows_, heldout_rows_;
  Scales scales_;
  std::size_t runs_ = 0, executed_ = 0, cached_ = 0, failed_ = 0;
  std::string phase_;

  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }

  // ---- parameters -> runs ----------------------------------------------------------------

  RunParams params_for(const MeasuredRow& row, const Model& m, const std::vector<double>& th,
                       std::uint64_t seed_shift) const {
    engine::Material mat = data_.material;
    RunParams p;
    p.particles = opt_.particles;
    p.seed = opt_.seed + seed_shift;
    p.target_se = opt_.target_se;
    p.max_strain = opt_.max_strain;
    p.min_blocks = opt_.min_blocks;
    p.block_strain = opt_.block_strain;
    p.threads = 1;
    if (m.name == "restitution") mat.eps = th[1];
    if (m.name == "contact_exponent") {
      // keep the force at the typical overlap: k_n' (d delta)^n' = k_n (d delta)^n
      const double x = mat.diameter_m * scales_.overlap_ref;
      mat.k_n *= std::pow(x, mat.exponent - th[1]);
      mat.exponent = th[1];
    }
    mat.mu = th[0];
    set_condition(p, mat, row.mode, row.nu, row.tau0_pa, row.shear_rate);
    switch_on_effect(p, m.name, th.size() > 1 ? th[1] : 0.0, scales_.force_ref);
    return p;
  }

  Model make_model(const std::string& name) const {
    Model m;
    m.name = name;
    const engine::Material& mat = data_.material;
    m.params.push_back({"mu", "", "sliding friction (at the reference load for load-dependent)",
                        mat.mu, std::max(0.05, 0.3 * mat.mu), 0.0, 2.0});
    if (name == "load_dependent_friction")
      m.params.push_back({"alpha", "", "mu = mu0 (F_n/F_ref)^(alpha-1)", 1.0, -0.3, 0.1, 1.5});
    else if (name == "cohesion")
      m.params.push_back({"cohesion_force", "F_c/(k_n d^n)", "constant pull-off force", 0.0,
                          0.5 * scales_.force_ref, 0.0, 0.9 * std::pow(0.05, mat.exponent)});
    else if (name == "rolling_resistance")
      m.params.push_back({"rolling_mu", "", "rolling torque mu_r R* F_n", 0.0, 0.05, 0.0, 0.5});
    else if (name == "restitution")
      m.params.push_back(
          {"eps", "", "normal restitution", mat.eps, mat.eps > 0.4 ? -0.2 : 0.2, 0.05, 1.0});
    else if (name == "contact_exponent")
      m.params.push_back(
          {"exponent", "", "normal contact law exponent n", mat.exponent, 0.25, 0.8, 2.5});
    else if (name != "base")
      throw engine::ParamError(
          "candidates", "unknown candidate '" + name + "' (known: " + [] {
            std::string s;
            for (auto& n : candidate_names()) s += (s.empty() ? "" : ", ") + n;
            return s;
          }() + ")");
    return m;
  }

  // Runs every (theta, row) pair in one batch; returns the evaluations in order.
  // seed_shift: another packing (the baseline replicate); otherwise common random numbers
  std::vector<Evaluation> evaluate(const Model& m, const std::vector<std::vector<double>>& thetas,
                                   const std::vector<std::size_t>& rows,
                                   std::uint64_t seed_shift = 0) {
    std::vector<RunParams> runs;
    for (const auto& th : thetas)
      for (std::size_t i : rows) runs.push_back(params_for(data_.rows[i], m, th, seed_shift));
    regime::BatchOptions bo;
    bo.cache_dir = opt_.cache_dir;
    bo.jobs = std::max(1, opt_.jobs);
    bo.runner = opt_.runner;
    const std::size_t runs0 = runs_, ex0 = executed_, ca0 = cached_;
    bo.progress = [&](const regime::BatchProgress& bp) {
      if (!opt_.progress || !bp.run_finished) return;
      CalibrationProgress pr;
      pr.phase = phase_;
      pr.runs = runs0 + bp.done;
      pr.executed = ex0 + bp.executed;
      pr.cached = ca0 + bp.cached;
      pr.elapsed_seconds = elapsed();
      opt_.progress(pr);
    };
    const regime::BatchResult res = regime::run_batch(runs, bo);
    runs_ += res.distinct;
    executed_ += res.executed;
    cached_ += res.cached;
    failed_ += res.failed;
    std::vector<Evaluation> out;
    for (std::size_t t = 0; t < thetas.size(); ++t) {
      std::vector<RunSummary> s(res.summaries.begin() + t * rows.size(),
                                res.summaries.begin() + (t + 1) * rows.size());
      out.push_back(compare(rows, std::move(s)));
    }
    return out;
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
  std::pair<double, double> simulated(const RunSummary& s, const MeasuredRow& row,
                                      const std::string& what) const {
    const double g = row.shear_rate, unit = engine::stress_unit_pa(data_.material, g);
    if (what == "tau_yy") return {s.stress.yy * unit, s.stress_se.yy * unit};
    if (what == "tau_xy") return {s.stress.xy * unit, s.stress_se.xy * unit};
    return {s.nu, s.nu_se};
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
      e.sigma[k] = std::sqrt(a * a + scales_.replica_inflation * b * b);
    }
    e.chi2 = (e.r.array() / e.sigma.array()).square().sum();
    e.ok = true;
    return e;
  }

  // ---- fitting -----------------------------------------------------------------------------

  struct Fit {
    Model model;
    std::vector<double> theta, se;
    Evaluation eval;
    Eigen::MatrixXd J;  // d r / d theta at theta
    int iterations = 0;
    std::string note;
    json trace = json::array();  // (theta, chi2) of every LM trial
  };

  std::vector<double> clamp(const Model& m, std::vector<double> th) const {
    for (std::size_t k = 0; k < th.size(); ++k)
      th[k] = std::clamp(th[k], m.params[k].lo, m.params[k].hi);
    return th;
  }

  // Levenberg-Marquardt from theta0 (evaluated: e0). Columns of J0 that are NaN are found by
  // forward differences (one batch); later steps update J by Broyden's rule, so each step costs
  // one run per row.
  Fit fit(const Model& m, std::vector<double> theta0, Evaluation e0, Eigen::MatrixXd J0) {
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
    std::vector<std::pair<std::vector<double>, Evaluation>> seen = {{theta0, e0}};
    Eigen::MatrixXd J = Eigen::MatrixXd::Zero(e0.r.size(), P);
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
        seen.emplace_back(probes[c], pe[c]);
      }
    }
    std::vector<double> theta = theta0;
    Evaluation best = e0;
    double lambda = 1e-3, trust = 1.0;
    const Eigen::VectorXd w = e0.sigma.array().inverse().square();
    for (int it = 0; it < opt_.max_iterations; ++it) {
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
      if (!moved) break;
      const Evaluation et = evaluate(m, {trial}, fit_rows_)[0];
      ++f.iterations;
      f.trace.push_back({{"theta", trial}, {"chi2", et.ok ? json(et.chi2) : json(nullptr)}});
      if (et.ok) seen.emplace_back(trial, et);
      if (et.ok && et.chi2 < best.chi2) {
        const bool small_gain = best.chi2 - et.chi2 < 0.01 * best.chi2;
        Eigen::VectorXd dth(P);
        for (std::size_t k = 0; k < P; ++k) dth[k] = trial[k] - theta[k];
        J += ((et.r - best.r) - J * dth) * dth.transpose() / dth.squaredNorm();  // Broyden
        theta = trial;
        best = et;
        lambda *= 0.1;
        trust = std::min(2.0, trust * 1.5);
        if (small_gain) break;  // converged to within the noise of the runs
      } else {
        lambda *= 10.0;
        trust *= 0.4;
        if (!et.ok) f.note += "trial step failed (" + et.failure + "); ";
      }
    }
    // Response surface: a linear model of r(theta) fitted to every evaluation near the best
    // one. Runs at nearly equal parameters differ by their chaotic noise, so the minimum of the
    // model is a better estimate than the luckiest run; one more evaluation there ends the fit.
    {
      std::vector<std::size_t> near;
      for (std::size_t i = 0; i < seen.size(); ++i) {
        bool in = true;
        for (std::size_t k = 0; k < P; ++k)
          in = in && std::abs(seen[i].first[k] - theta[k]) <= 2.5 * std::abs(m.params[k].step);
        if (in) near.push_back(i);
      }
      if (near.size() >= P + 2) {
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
        const Eigen::VectorXd w = best.sigma.array().inverse().square();
        const Eigen::MatrixXd H = B.transpose() * w.asDiagonal() * B;
        if (H.determinant() > 0) {
          Eigen::VectorXd d = -H.ldlt().solve(B.transpose() * w.asDiagonal() * a);
          std::vector<double> th = theta;
          for (std::size_t k = 0; k < P; ++k)
            th[k] +=
                std::clamp(d[k], -2 * std::abs(m.params[k].step), 2 * std::abs(m.params[k].step));
          th = clamp(m, th);
          const Evaluation es = evaluate(m, {th}, fit_rows_)[0];
          ++f.iterations;
          f.trace.push_back({{"theta", th},
                             {"chi2", es.ok ? json(es.chi2) : json(nullptr)},
                             {"response_surface", true}});
          if (es.ok && es.chi2 < 2.0 * best.chi2) {
            theta = th;
            best = es;
            J = B;
          }
        }
      }
    }
    f.theta = theta;
    f.eval = best;
    f.J = J;
    // covariance (J' W J)^-1, inflated by the misfit when chi2/dof > 1
    const long n = best.r.size();
    const Eigen::VectorXd wb = best.sigma.array().inverse().square();
    const Eigen::MatrixXd A = J.transpose() * wb.asDiagonal() * J;
    const double scale = std::max(1.0, best.chi2 / std::max<long>(1, n - static_cast<long>(P)));
    Eigen::MatrixXd cov = Eigen::MatrixXd::Constant(P, P, NAN);
    if (A.determinant() > 0) cov = A.inverse() * scale;
    for (std::size_t k = 0; k < P; ++k) f.se.push_back(std::sqrt(std::max(0.0, cov(k, k))));
    return f;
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
      if (p.name == "cohesion_force") {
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
      if (c == "ln_contact_force")
        return std::log(s.contact_force_mean * engine::force_unit_n(data_.material, g));
      if (c == "ln_stress")
        return std::log(s.stress.yy * engine::stress_unit_pa(data_.material, g));
      if (c == "ln_shear_rate") return std::log(g);
      if (c == "nu") return r.mode == engine::Mode::volume ? r.nu : s.nu;
      if (c == "ln_inertial_number") return std::log(s.inertial_number);
      if (c == "ln_contact_time_ratio") return std::log(std::max(s.contact_time_ratio, 1e-3));
      auto it = r.covariates.find(c);
      return it == r.covariates.end() ? NAN : it->second;
    };
    std::vector<std::string> covs = {"ln_contact_force",   "ln_stress",
                                     "ln_shear_rate",      "nu",
                                     "ln_inertial_number", "ln_contact_time_ratio"};
    for (const MeasuredRow& r : data_.rows)
      for (const auto& [k, _] : r.covariates)
        if (std::find(covs.begin(), covs.end(), k) == covs.end()) covs.push_back(k);
    json out = json::array();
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
    json d = {{"relations", out}};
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
                {"contact_force_mean_n",
                 sb.contact_force_mean * engine::force_unit_n(data_.material, r.shear_rate)},
                {"inertial_number", sb.inertial_number},
                {"contact_time_ratio", sb.contact_time_ratio}};
      if (r.mode == engine::Mode::volume)
        e["nu"] = r.nu;
      else
        e["tau0_pa"] = r.tau0_pa;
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

json Calibrator::run() {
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

  // 1. baseline: the declared properties at every row
  phase_ = "baseline";
  Model base = make_model("base");
  const std::vector<double> declared = {data_.material.mu};
  std::vector<std::size_t> all = fit_rows_;
  all.insert(all.end(), heldout_rows_.begin(), heldout_rows_.end());
  Evaluation e_all = evaluate(base, {declared}, all)[0];
  if (!e_all.ok)
    throw std::runtime_error("the declared properties cannot be simulated at " + e_all.failure);
  // Replicate at another seed (another packing). The batch-means error of one run sees only
  // the fluctuations within its trajectory, not how far its packing's mean lies from other
  // packings' (slow structures, clusters, a packing near jamming): at N = 200 that scatter was
  // 2-3x the stated error, and fits weighted by the stated error chased it. The pooled ratio
  // of replicate differences to stated errors scales every simulation error from here on.
  json replicate = {{"seed", opt_.seed + kReplicateSeedShift}};
  {
    phase_ = "baseline replicate";
    const Evaluation e_rep = evaluate(base, {declared}, all, kReplicateSeedShift)[0];
    if (e_rep.ok) {
      const double d2 = (e_all.r - e_rep.r).squaredNorm();
      const double v = e_all.sim_rel_se.squaredNorm() + e_rep.sim_rel_se.squaredNorm();
      scales_.replica_inflation = v > 0 ? std::max(1.0, d2 / v) : 1.0;
      replicate["quantities"] = e_all.r.size();
      replicate["rms_log_difference"] = std::sqrt(d2 / std::max<long>(1, e_all.r.size()));
    } else {
      replicate["failure"] = e_rep.failure;
    }
    replicate["error_inflation"] = std::sqrt(scales_.replica_inflation);
    e_all = compare(all, e_all.runs);  // weights with the measured scatter
  }
  auto subset = [&](const Evaluation& e, const std::vector<std::size_t>& rows) {
    std::vector<RunSummary> s;
    for (std::size_t i : rows)
      s.push_back(e.runs[std::find(all.begin(), all.end(), i) - all.begin()]);
    return compare(rows, s);
  };
  const Evaluation e0 = subset(e_all, fit_rows_);
  const Evaluation h0 = heldout_rows_.empty() ? Evaluation{} : subset(e_all, heldout_rows_);
  {
    double lf = 0, lo = 0;
    for (const RunSummary& s : e_all.runs) {
      lf += std::log(std::max(1e-300, s.contact_force_mean / s.params.kstar));
      lo += std::log(std::max(1e-12, s.overlap_mean));
    }
    scales_.force_ref = std::exp(lf / e_all.runs.size());
    scales_.overlap_ref = std::exp(lo / e_all.runs.size());
  }
  const json diagnosis_before = diagnose(e_all, all, e_all.runs);

  // 2. base fit: mu alone
  phase_ = "base fit";
  Fit fb = fit(base, declared, e0, Eigen::MatrixXd());
  const long n = e0.r.size();

  auto heldout_eval = [&](const Fit& f) {
    if (heldout_rows_.empty()) return Evaluation{};
    return evaluate(f.model, {f.theta}, heldout_rows_)[0];
  };
  phase_ = "held-out";
  const Evaluation hb = heldout_eval(fb);

  // 3. candidates: mu and the effect's parameter, from the base fit with the effect off
  std::vector<Fit> fits;
  std::vector<Evaluation> held;
  for (const std::string& c : opt_.candidates) {
    phase_ = "candidate " + c;
    Model m = make_model(c);
    std::vector<double> th0 = {fb.theta[0], m.params[1].start};
    Eigen::MatrixXd J0 = Eigen::MatrixXd::Constant(n, 2, NAN);
    J0.col(0) = fb.J.col(0);  // mu's sensitivity carries over: the effect starts switched off
    // effects that start "off" reproduce the base fit exactly; restitution and exponent start
    // at the declared values, which is the base fit too
    Fit f = fit(m, th0, fb.eval, J0);
    phase_ = "held-out";
    held.push_back(heldout_eval(f));
    fits.push_back(std::move(f));
  }

  // 4. choose: QAICc with the overdispersion of the best-fitting model, and held-out error.
  // The criterion's chi2 counts every row: the fitted rows plus the held-out rows as
  // predictions at the fitted parameters. Fitted rows alone let the chaotic run noise decide (a
  // candidate whose runs happened to land close to a few noisy rows wins, as restitution did
  // over the true, load-dependent friction on another build of the engine); predictions of rows
  // the fit never saw weigh only what generalises, and over-fitting costs chi2 there.
  const long n_held = hb.ok ? static_cast<long>(hb.r.size()) : 0;
  const long n_ic = n + n_held;
  auto chi2_ic = [&](const Fit& f, const Evaluation& h) {
    return f.eval.chi2 + (n_held > 0 ? (h.ok ? h.chi2 : kInf) : 0.0);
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
    // an effect parameter that ends on its bound is not an optimum: within its physical range
    // the candidate cannot follow the residual, whatever part of it the bound soaks up
    const Parameter& ep = f.model.params.back();
    const double ev = f.theta.back();
    const bool at_bound = std::abs(ev - ep.lo) < 1e-9 || std::abs(ev - ep.hi) < 1e-9;
    // and it must differ from its "off" value (its start: alpha 1, no pull-off, the declared
    // eps or n) by more than its uncertainty allows: a fit that lands on about the base model
    // (alpha 1.06 +- 0.08) is the base model with other run noise, not an effect
    const double z_off = std::abs(ev - ep.start) / f.se.back();
    const bool significant = std::isfinite(z_off) && z_off >= opt_.adopt_min_parameter_z;
    const bool ic_ok = ic <= base_ic - opt_.adopt_min_ic_gain && !at_bound && significant;
    // held out: clearly better than the base fit, and within a few noise levels of the data
    // (an effect that leaves most of the residual does not explain it)
    const double held_noise =
        held[k].ok ? std::sqrt(held[k].sigma.squaredNorm() / held[k].sigma.size()) : NAN;
    const bool held_ok = heldout_rows_.empty() ||
                         (std::isfinite(hr) && hr <= opt_.adopt_max_heldout_ratio * base_heldout &&
                          hr <= opt_.adopt_max_heldout_noise * held_noise);
    json cj = {
        {"name", f.model.name},
        {"parameters", parameters_json(f)},
        {"aicc", ic},
        {"bic", b},
        {"delta_aicc", ic - base_ic},
        {"chi2", f.eval.chi2},
        {"chi2_heldout", held[k].ok ? json(held[k].chi2) : json(nullptr)},
        {"rms_log_error", rms(f.eval.r)},
        {"heldout_rms_log_error", std::isfinite(hr) ? json(hr) : json(nullptr)},
        {"supported", ic_ok && held_ok},
        {"parameter_at_bound", at_bound},
        {"parameter_z_from_off", std::isfinite(z_off) ? json(z_off) : json(nullptr)},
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
  const bool unexplained = chi2_dof > 3.0;

  json j;
  j["effect"] = chosen >= 0 ? json(fits[chosen].model.name) : json(nullptr);
  j["parameters"] = parameters_json(final_fit);
  j["alternatives"] = alternatives;  // supported candidates the data cannot tell from the choice
  if (!choice_note.empty()) j["choice_note"] = choice_note;
  j["base_fit"] = {{"parameters", parameters_json(fb)},
                   {"trace", fb.trace},
                   {"declared_mu", data_.material.mu},
                   {"aicc", base_ic},
                   {"bic", bic(base_chi2_ic, c_hat, n_ic, 1)},
                   {"chi2", fb.eval.chi2},
                   {"chi2_heldout", hb.ok ? json(hb.chi2) : json(nullptr)},
                   {"rms_log_error", rms(fb.eval.r)},
                   {"heldout_rms_log_error", hb.ok ? json(rms(hb.r)) : json(nullptr)}};
  j["rms_log_error_before"] = rms(e0.r);
  j["rms_log_error_after"] = rms(final_fit.eval.r);
  j["heldout_rms_log_error_before"] = h0.ok ? json(rms(h0.r)) : json(nullptr);
  j["heldout_rms_log_error_after"] = final_held.ok ? json(rms(final_held.r)) : json(nullptr);
  j["chi2_per_dof_before"] = e0.chi2 / std::max<long>(1, n);
  j["chi2_per_dof_after"] = chi2_dof;
  j["candidates"] = candidates;
  j["overdispersion"] = c_hat;
  j["replicate"] = replicate;  // the simulation's scatter between packings
  j["unexplained_residual"] = {
      {"flag", unexplained},
      {"chi2_per_dof", chi2_dof},
      {"noise_rms_log", noise},
      {"summary", unexplained
                      ? "a residual beyond the uncertainties remains (chi2/dof " + fmt(chi2_dof) +
                            "); " + diagnosis_after["summary"].get<std::string>()
                      : "the remaining residual is consistent with the uncertainties "
                        "(chi2/dof " +
                            fmt(chi2_dof) + ")"}};
  j["diagnosis_before"] = diagnosis_before;
  j["diagnosis_after"] = diagnosis_after;
  json rows = row_table(fit_rows_, e0, final_fit.eval, false);
  if (!heldout_rows_.empty())
    for (auto& e : row_table(heldout_rows_, h0, final_held, true)) rows.push_back(e);
  j["rows"] = rows;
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
                   {"seed", opt_.seed},
                   {"target_se", opt_.target_se},
                   {"max_strain", opt_.max_strain},
                   {"candidates", opt_.candidates},
                   {"engine_version", engine::engine_version()},
                   {"adopt_min_ic_gain", opt_.adopt_min_ic_gain},
                   {"adopt_max_heldout_ratio", opt_.adopt_max_heldout_ratio},
                   {"adopt_max_heldout_noise", opt_.adopt_max_heldout_noise},
                   {"adopt_min_parameter_z", opt_.adopt_min_parameter_z}};
  j["runs"] = runs_;
  j["runs_executed"] = executed_;
  j["runs_cached"] = cached_;
  j["runs_failed"] = failed_;
  j["wall_seconds"] = elapsed();
  return j;
}

}  // namespace

nlohmann::json run_calibration(const Dataset& data, const CalibrationOptions& options) {
  Calibrator c(data, options);
  return c.run();
}

}  // namespace regimemap::calibrate
