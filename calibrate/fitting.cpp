// Fitting: Levenberg-Marquardt with a coarse scan and a response surface, and standard errors
// with the runs' noise taken out of the sensitivities.
#include <algorithm>
#include <cmath>
#include <map>

#include "calibrate/calibrator.hpp"
#include "calibrate/candidates.hpp"

namespace regimemap::calibrate::internal {

OwnVerdict Calibrator::own_verdict(const Fit& f) {
  const Parameter& ep = f.model.params.back();
  const double ev = f.theta.back();
  return {std::abs(ev - ep.lo) < 1e-9 || std::abs(ev - ep.hi) < 1e-9,
          std::abs(ev - ep.start) / f.se.back(), !std::isfinite(f.se.back())};
}

std::string OwnVerdict::off_reason(double min_z) const {
  if (no_se)
    return "its parameter has no standard error (its sensitivity stands below the runs' noise "
           "and its chi2 profile has no minimum), so it cannot stand " +
           Calibrator::fmt(min_z) + " s.e. from the effect switched off";
  return "its parameter lies within " + Calibrator::fmt(min_z) +
         " s.e. of the effect switched off (z " + Calibrator::fmt(z_off) + ")";
}

std::vector<double> Calibrator::clamp(const Model& m, std::vector<double> th) const {
  for (std::size_t k = 0; k < th.size(); ++k)
    th[k] = std::clamp(th[k], m.params[k].lo, m.params[k].hi);
  return th;
}

Eigen::VectorXd gauss_newton_step(const Eigen::MatrixXd& J, const Eigen::VectorXd& w,
                                  const Eigen::VectorXd& r) {
  const Eigen::MatrixXd A = J.transpose() * w.asDiagonal() * J;
  return A.ldlt().solve(-(J.transpose() * w.asDiagonal() * r));
}

std::vector<std::size_t> flipped_rows(const Eigen::ArrayXd& z, const std::vector<Quantity>& q,
                                      double flip_z) {
  std::vector<std::size_t> rows;
  for (long k = 0; k < z.size(); ++k)
    if (z[k] > flip_z && std::find(rows.begin(), rows.end(), q[k].row) == rows.end())
      rows.push_back(q[k].row);
  if (rows.size() > 2) return {};
  return rows;
}

// One Levenberg-Marquardt fit in progress (Calibrator::fit): its state, and the parts that
// change it: the sensitivity batch, the coarse scan, the local steps, the response surface and
// the rows that flip within the fit. One object per fit; run() once.
class Calibrator::FitInProgress {
 public:
  FitInProgress(Calibrator& cal, const Model& m_in, std::vector<double> theta0, Evaluation e0,
                int steps, Seen seen0)
      : cal(cal),
        m(m_in),
        P(m.params.size()),
        steps(steps),
        theta0(std::move(theta0)),
        e0(std::move(e0)),
        seen0(std::move(seen0)) {}
  Fit run(const Eigen::MatrixXd& J0);

 private:
  // a trial's jump from the linear model, in combined errors, that may be a flip (settle_flips)
  static constexpr double kFlipZ = 10.0;  // (z 14-38 on the worked example at N 250)

  void sensitivities(const Eigen::MatrixXd& J0);
  int scan();
  bool response_surface();
  // false: the steps end (f.stop says why)
  bool step();
  json settle_flips(Evaluation& e, const std::vector<double>& th, int steps_planned);
  void widen_all(Evaluation& e);

  Calibrator& cal;
  Model m;  // a pull-off's step may shrink to the scale its scan finds
  const std::size_t P;
  int steps;  // the evaluations it may make (a probe's retry takes one)
  const std::vector<double> theta0;
  const Evaluation e0;
  Seen seen0;
  Fit f;
  std::vector<std::vector<double>> probes;
  std::vector<std::size_t> cols;
  Seen seen;
  Eigen::MatrixXd J;
  // per column: Var(J_ik) / s_i^2, what the runs' noise puts into it (see information());
  // a forward difference over h has 2 / h^2; columns taken from J0 came from one
  Eigen::ArrayXd jn;
  std::string probe_failed;  // parameters whose sensitivity runs failed on both sides
  std::vector<double> theta;
  Evaluation best;
  double lambda = 1e-3, trust = 1.0;
  bool last_refused = false;
  Eigen::VectorXd w;
  std::vector<Quantity> qs;
  Eigen::ArrayXd flip2;
};

// Levenberg-Marquardt from theta0 (evaluated: e0), `steps` evaluations at most, the last of
// them at the minimum of a response surface. Columns of J0 that are NaN are found by forward
// differences (one batch); later steps update J by Broyden's rule, so each step costs one run
// per row. seen0: evaluations of this model made before (the screening's probe, the base
// fit's points with the effect off), for the response surface and the chi2 profile.
Fit Calibrator::fit(const Model& m, std::vector<double> theta0, Evaluation e0, Eigen::MatrixXd J0,
                    int steps, Seen seen0) {
  return FitInProgress(*this, m, std::move(theta0), std::move(e0), steps, std::move(seen0)).run(J0);
}

Fit Calibrator::FitInProgress::run(const Eigen::MatrixXd& J0) {
  sensitivities(J0);
  theta = theta0;
  best = e0;
  w = e0.sigma.array().inverse().square();
  f.stop = "steps used up";
  qs = cal.quantities(cal.fit_rows_);
  flip2 = Eigen::ArrayXd::Zero(e0.r.size());
  const int first_step = scan();
  for (int it = first_step; it < steps; ++it) {
    // the last evaluation goes to the response surface's minimum where it can be fitted
    if (it == steps - 1 && it > 0 && response_surface()) {
      f.stop = last_refused ? "chi2 stopped falling; ended at the response surface"
                            : "steps used up; ended at the response surface";
      f.converged = last_refused;
      break;
    }
    if (!step()) break;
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
        if (z < 0.75 * cal.opt_.adopt_min_parameter_z) {
          f.stop = "the effect stays within " + fmt(0.75 * cal.opt_.adopt_min_parameter_z, 2) +
                   " s.e. of off after " + std::to_string(it + 1) + " steps (z " + fmt(z, 2) +
                   "): no optimum away from it to reach";
          f.converged = true;
          break;
        }
      }
    }
  }
  f.model = m;
  f.theta = theta;
  f.eval = best;
  f.J = J;
  f.J_noise = jn;
  f.flip2 = flip2;
  f.seen = seen;
  standard_errors(f);
  return f;
}

// J's columns: from J0, or by forward differences (one batch) where J0 has none (NaN)
void Calibrator::FitInProgress::sensitivities(const Eigen::MatrixXd& J0) {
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
      probes.push_back(cal.clamp(m, th));
      cols.push_back(k);
    }
  seen = {{theta0, e0}};
  for (auto& s : seen0) seen.push_back(std::move(s));
  J = Eigen::MatrixXd::Zero(e0.r.size(), P);
  jn.resize(P);
  for (std::size_t k = 0; k < P; ++k) jn[k] = 2.0 / std::pow(m.params[k].step, 2);
  for (std::size_t k = 0; k < P && static_cast<long>(k) < J0.cols(); ++k)
    if (!std::isnan(J0(0, k))) J.col(k) = J0.col(k);
  if (probes.empty()) return;
  std::vector<Evaluation> pe = cal.evaluate(m, probes, cal.fit_rows_);
  // a probe that failed (e.g. a run that could not hold its load) is tried once on the
  // other side of the start: one failed run must not leave a parameter unmoved and without
  // an error (the wet-bead set's mu probe at +0.09 could not hold tau0 at N 250)
  std::vector<std::size_t> again;
  std::vector<std::vector<double>> other;
  for (std::size_t c = 0; c < cols.size(); ++c) {
    if (pe[c].ok) continue;
    const std::size_t k = cols[c];
    f.note += "sensitivity run for " + m.params[k].name + " at " + fmt(probes[c][k], 4) +
              " failed (" + pe[c].failure + "); ";
    std::vector<double> th = theta0;
    th[k] = 2 * theta0[k] - probes[c][k];
    if (th[k] > m.params[k].hi || th[k] < m.params[k].lo) continue;
    again.push_back(c);
    other.push_back(cal.clamp(m, th));
  }
  if (!other.empty()) {
    --steps;  // the retry is one of the fit's planned evaluations: the budget still binds
    const std::vector<Evaluation> pe2 = cal.evaluate(m, other, cal.fit_rows_);
    for (std::size_t a = 0; a < again.size(); ++a) {
      probes[again[a]] = other[a];
      pe[again[a]] = pe2[a];
      if (pe2[a].ok)
        f.note += "tried on the other side, at " + fmt(other[a][cols[again[a]]], 4) + "; ";
    }
  }
  for (std::size_t c = 0; c < cols.size(); ++c) {
    const std::size_t k = cols[c];
    const double h = probes[c][k] - theta0[k];
    if (!pe[c].ok) {
      probe_failed += (probe_failed.empty() ? "" : ", ") + m.params[k].name;
      continue;  // column stays 0: the parameter is not moved
    }
    J.col(k) = (pe[c].r - e0.r) / h;
    jn[k] = 2.0 / (h * h);
    seen.emplace_back(probes[c], pe[c]);
  }
}

// Rows that flip between flowing and jammed (error_model.cpp, "rows raised after the error
// model"): a trial e at th that departs from best + J dtheta by more than kFlipZ combined
// errors at one or two rows, whose second packing there disagrees (below), has those rows run
// at 4x N, and this fit's best, its trials near it (within the response surface's reach) and
// e rerun there before e is compared; trials farther away leave the response surface. Where the
// budget cannot cover it and this fit's remaining steps and ends, the note says so and nothing
// changes. Returns the lines raised (null: none).
json Calibrator::FitInProgress::settle_flips(Evaluation& e, const std::vector<double>& th,
                                             int steps_planned) {
  if (!e.ok || !best.ok || e.r.size() != best.r.size() ||
      static_cast<std::size_t>(e.r.size()) != qs.size())
    return nullptr;
  Eigen::VectorXd dth(P);
  for (std::size_t k = 0; k < P; ++k) dth[k] = th[k] - theta[k];
  const Eigen::VectorXd jump = e.r - best.r - J * dth;
  const Eigen::ArrayXd z =
      jump.array().abs() / (e.sigma.array().square() + best.sigma.array().square()).sqrt();
  std::vector<std::size_t> rows = flipped_rows(z, qs, kFlipZ);
  if (rows.empty()) return nullptr;
  const double z_max = z.maxCoeff();
  json lines = json::array();
  for (std::size_t i : rows) lines.push_back(cal.data_.rows[i].line);
  const std::string at =
      "line(s) " + lines.dump() + " flipped at " + json(th).dump() + " (z " + fmt(z_max, 3) + ")";
  const long need = static_cast<long>(std::max(0, steps_planned - f.iterations) * cal.nf() +
                                      cal.nf() + 2 * cal.nh());
  // A jump is a flip only where the row is bistable there, by the error model's own rule: its
  // second packing at th lies more than max_packing_sd from this one in ln sd. A row whose two
  // packings agree responded to the step itself (the cohesion scan's pull-off clustering the
  // dilute row of the weak-rolling set), and its runs at a larger N would buy nothing.
  {
    if (cal.budget_left() - static_cast<long>(rows.size()) < need) {
      f.note += at + "; no budget to run its second packing there; ";
      return nullptr;
    }
    const Evaluation e2 = [&] {
      const PhaseScope phase(cal, "error model (rows raised after it)");
      return cal.evaluate(m, {th}, rows, kReplicateSeedShift)[0];
    }();
    if (!e2.ok) {
      f.note += at + "; its second packing there failed (" + e2.failure + "); ";
      return nullptr;
    }
    const std::vector<Quantity> q2 = cal.quantities(rows);
    std::vector<std::size_t> bistable;
    double sd_max = 0;
    for (std::size_t k2 = 0; k2 < q2.size(); ++k2)
      for (std::size_t k = 0; k < qs.size(); ++k)
        if (qs[k].row == q2[k2].row && qs[k].what == q2[k2].what) {
          const double sd = std::abs(e.r[k] - e2.r[k2]) / std::sqrt(2.0);
          sd_max = std::max(sd_max, sd);
          if (sd > cal.opt_.max_packing_sd &&
              std::find(bistable.begin(), bistable.end(), qs[k].row) == bistable.end())
            bistable.push_back(qs[k].row);
        }
    if (bistable.empty()) {
      f.note += at + ", but its two packings there agree (ln sd " + fmt(sd_max, 2) +
                "): a response to the step, not a flip; ";
      return nullptr;
    }
    rows = bistable;
  }
  // a row at --max-particles has no larger N left: it stays in the fit, its errors widened
  // by its jump (d^2 / 2, as one packing of a pair that disagrees) in every evaluation of the
  // fit and in the comparison of models, and its jump is no slope for J (Broyden)
  auto at_max = [&](std::size_t i) { return cal.row_particles_[i] >= cal.opt_.max_particles; };
  if (std::any_of(rows.begin(), rows.end(), at_max)) {
    for (long k = 0; k < z.size(); ++k)
      if (at_max(qs[k].row) && std::find(rows.begin(), rows.end(), qs[k].row) != rows.end())
        flip2[k] = std::max(flip2[k], jump[k] * jump[k]);
    widen_all(e);
    f.note += at + ", already at --max-particles: its errors widened by the jump; ";
  }
  std::erase_if(rows, at_max);
  if (rows.empty()) return nullptr;
  auto near = [&](const std::vector<double>& t) {
    bool in = true;
    for (std::size_t k = 0; k < P; ++k)
      in = in && std::abs(t[k] - theta[k]) <= 2.5 * std::abs(m.params[k].step);
    return in;
  };
  std::size_t n_near = 0;
  for (const auto& [t, s] : seen) n_near += s.ok && near(t);
  const long cost = static_cast<long>(cal.raise_cost_outside(rows) + rows.size() * (n_near + 1));
  if (cal.budget_left() - cost < need) {
    f.note += at + "; rerunning it at a larger N needs " + std::to_string(cost) +
              " runs, and the budget left (" + std::to_string(std::max(0L, cal.budget_left())) +
              ") must keep " + std::to_string(need) + " for this fit; ";
    return nullptr;
  }
  if (!cal.raise_rows(rows, {{"model", m.name},
                             {"theta", th},
                             {"seen", "a trial of its fit that jumped from the linear model"},
                             {"largest_z", z_max}})) {
    f.note += at + "; a run at the larger N failed, the rows stay at their N; ";
    return nullptr;
  }
  {
    const PhaseScope phase(cal, "error model (rows raised after it)");
    Seen kept;
    for (auto& [t, s] : seen) {
      if (!s.ok || !near(t)) continue;
      Evaluation p = cal.patched(m, t, s, cal.fit_rows_, rows, 0);
      if (t == theta && p.ok) best = p;
      if (p.ok) kept.emplace_back(t, std::move(p));
    }
    seen = std::move(kept);
    e = cal.patched(m, th, e, cal.fit_rows_, rows, 0);
  }
  widen_all(e);  // (a patched evaluation is compared afresh)
  json raised = json::array();
  for (std::size_t i : rows) raised.push_back(cal.data_.rows[i].line);
  f.note += at + ": rerun at N " + std::to_string(cal.row_particles_[rows[0]]) + "; ";
  return raised;
}

// widen every evaluation of the fit by the flips at --max-particles (flip2), e included
void Calibrator::FitInProgress::widen_all(Evaluation& e) {
  widen_by(e, flip2, 0.5);
  widen_by(best, flip2, 0.5);
  for (auto& [t, s] : seen) widen_by(s, flip2, 0.5);
  w = best.sigma.array().inverse().square();
}

// the response surface: a linear model of r(theta) fitted to every evaluation near the best
// one. Runs at nearly equal parameters differ by their chaotic noise, so the minimum of the
// model is a better estimate than the luckiest run. Returns false when too few points.
bool Calibrator::FitInProgress::response_surface() {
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
  th = cal.clamp(m, th);
  Evaluation es = cal.evaluate(m, {th}, cal.fit_rows_)[0];
  ++f.iterations;
  const json raised = settle_flips(es, th, steps);
  f.trace.push_back(
      {{"theta", th}, {"chi2", es.ok ? json(es.chi2) : json(nullptr)}, {"response_surface", true}});
  if (!raised.is_null()) f.trace.back()["raised_lines"] = raised;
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
}

// A coarse scan before the local steps (a candidate's fit: mu and the effect): one
// evaluation at twice the probe's distance from "off" (or where the probe's Gauss-Newton step
// points, when that is 0.5x to 2x the probe: below), mu moved along its sensitivity to
// keep the mean stress, then the response surface through it, the probe, the start and the
// base fit's points. One probe's difference is a noisy slope: on the weak-rolling set the
// first Gauss-Newton step from it went to mu_r 0.011 (truth 0.04, probe 0.05), the next
// trials were refused on run noise alone (chi2 23 -> 48 at a 1e-2 change of mu) and the fit
// ended at 0.020 +- 0.011, rejected at z 1.84. The scan's baseline, twice as long, is the
// slope the steps need, and its point stays in the response surface after.
// A pull-off force (cohesion, liquid bridges) on yield loci scans where the measured cohesion
// intercept says instead: tau_c grows with the force nearly in proportion, so the secant
// through "off" and the probe, level by level, puts the scan near the force the data hold.
// On the wet-bead set the probe (half the mean contact force) stood at 3.6x the truth's
// force and the doubled scan at 7.2x; the fit went back to "off" and never came near it.
int Calibrator::FitInProgress::scan() {
  int first_step = 0;
  const Candidate* cand = find_candidate(m.name);
  if (P == 2 && steps >= 2 && probes.size() == 1 && cols[0] == 1 && J.col(1).norm() > 0) {
    const Parameter& ep = m.params[1];
    const double h = probes[0][1] - theta0[1];
    double scale = 2.0;
    if (cand && cand->pull_off && seen.size() > 1 && seen.back().first == probes[0]) {
      const double sc = cal.intercept_secant(cal.fit_rows_, e0, seen.back().second);
      if (std::isfinite(sc) && sc > 0) {
        scale = std::clamp(sc, 0.1, 4.0);
        f.note += "scan at " + fmt(scale, 3) + "x the probe, where the measured cohesion " +
                  "intercepts put the force (secant " + fmt(sc, 3) + "); ";
        if (scale < 1.0) m.params[1].step = scale * h;  // the trust region at the data's scale
      }
    } else {
      // where the probe's Gauss-Newton step points, when that lies between 0.5x and 2x the
      // probe on its side of "off": the probe's slope is noisy, but a step it puts near the
      // probe is where the data are; further out (or back towards "off") the doubled scan
      const Eigen::VectorXd gn = gauss_newton_step(J, w, e0.r);
      const double ratio = gn.allFinite() && h != 0.0 ? gn[1] / h : NAN;
      if (ratio >= 0.5 && ratio <= 2.0) {
        scale = ratio;
        f.note += "scan at " + fmt(scale, 3) + "x the probe, where its Gauss-Newton step points; ";
      }
    }
    double x = std::clamp(theta0[1] + scale * h, ep.lo, ep.hi);
    if (std::abs(x - theta0[1]) >= 0.75 * std::min(scale, 2.0) * std::abs(h)) {
      const Eigen::VectorXd jm = J.col(0), jx = J.col(1);
      const double a = jm.dot(w.asDiagonal() * jm);
      const Eigen::VectorXd r_at = e0.r + jx * (x - theta0[1]);
      double dmu = a > 0 ? -jm.dot(w.asDiagonal() * r_at) / a : 0.0;
      const double mu_step = std::abs(m.params[0].step);
      dmu = std::clamp(dmu, -2.0 * mu_step, 2.0 * mu_step);  // within the response surface
      const std::vector<double> th = cal.clamp(m, {theta0[0] + dmu, x});
      Evaluation es = cal.evaluate(m, {th}, cal.fit_rows_)[0];
      ++f.iterations;
      const json raised = settle_flips(es, th, steps);
      f.trace.push_back(
          {{"theta", th}, {"chi2", es.ok ? json(es.chi2) : json(nullptr)}, {"scan", true}});
      if (!raised.is_null()) f.trace.back()["raised_lines"] = raised;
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
  return first_step;
}

// one Levenberg-Marquardt step from the best point: taken where chi2 falls, refused where not
bool Calibrator::FitInProgress::step() {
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
  trial = cal.clamp(m, trial);
  bool moved = false;
  for (std::size_t k = 0; k < P; ++k) moved = moved || std::abs(trial[k] - theta[k]) > 1e-9;
  if (!moved) {
    if (probe_failed.empty()) {
      f.stop = "the step did not move (gradient zero or held by a bound)";
      f.converged = true;
    } else {  // not an optimum: nothing was learnt of how the data move with it
      f.stop = "not fitted: the sensitivity runs for " + probe_failed + " failed";
      f.converged = false;
    }
    return false;
  }
  Evaluation et = cal.evaluate(m, {trial}, cal.fit_rows_)[0];
  ++f.iterations;
  const json raised = settle_flips(et, trial, steps);
  f.trace.push_back({{"theta", trial}, {"chi2", et.ok ? json(et.chi2) : json(nullptr)}});
  if (!raised.is_null()) f.trace.back()["raised_lines"] = raised;
  if (et.ok) seen.emplace_back(trial, et);
  if (et.ok && et.chi2 < best.chi2) {
    const bool small_gain = best.chi2 - et.chi2 < 0.01 * best.chi2;
    Eigen::VectorXd dth(P);
    for (std::size_t k = 0; k < P; ++k) dth[k] = trial[k] - theta[k];
    Eigen::VectorXd miss = (et.r - best.r) - J * dth;
    for (long k = 0; k < miss.size(); ++k)
      if (flip2[k] > 0) miss[k] = 0;                  // a flip is no slope
    J += miss * dth.transpose() / dth.squaredNorm();  // Broyden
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
      return false;
    }
  } else {
    lambda *= 10.0;
    trust *= 0.4;
    last_refused = true;
    f.converged = true;  // unless a later step gains again
    f.stop = "chi2 stopped falling (the last step was refused)";
    if (!et.ok) f.note += "trial step failed (" + et.failure + "); ";
  }
  return true;
}

// covariance (J' W J)^-1 with the runs' noise taken out of J (information()), inflated by
// the misfit when chi2/dof > 1. A parameter whose local sensitivity is all run noise gets
// its s.e. from the chi2 profile of every evaluation instead (profile_se).
void Calibrator::standard_errors(Fit& f) {
  const Evaluation& best = f.eval;
  const std::size_t P = f.theta.size();
  const long n = best.r.size();
  const Information info = information(f.J, f.J_noise, best);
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
  if (!std::isfinite(f.se.back())) {
    const double sp = profile_se(f, scale);
    if (std::isfinite(sp)) {
      f.se.back() = sp;
      f.se_from.back() = "chi2 profile";
    }
  }
}

// Per level of points of shear to failure among `rows` (its preshear stress and rate), the
// cohesion intercept [Pa] of a least-squares line through its (sigma_S, tau_y): measured where e
// is null, else evaluation e's (one run per row, in the rows' order). NAN for a level under two
// points or with a failed run.
std::vector<double> Calibrator::level_intercepts(const std::vector<std::size_t>& rows,
                                                 const Evaluation* e) const {
  struct Level {
    std::vector<std::pair<double, double>> points;
    bool failed = false;
  };
  std::map<std::pair<double, double>, Level> levels;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const MeasuredRow& row = data_.rows[rows[r]];
    if (!is_failure_point(row)) continue;
    Level& l = levels[{row.tau0_pa, row.shear_rate}];
    if (e && e->runs[r].status == "failed") {
      l.failed = true;
      continue;
    }
    l.points.push_back(
        {row.sigma_s_pa, e ? simulated(e->runs[r], row, "tau_xy").first : row.tau_xy});
  }
  std::vector<double> c;
  for (const auto& [key, l] : levels) c.push_back(l.failed ? NAN : cohesion_intercept(l.points));
  return c;
}

double cohesion_intercept(const std::vector<std::pair<double, double>>& points) {
  const double n = static_cast<double>(points.size());
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const auto& [x, y] : points) sx += x, sy += y, sxx += x * x, sxy += x * y;
  const double det = n * sxx - sx * sx;
  return n < 2 || !(det > 0) ? NAN : (sy - (n * sxy - sx * sy) / det * sx) / n;
}

double intercept_secant(const std::vector<double>& measured, const std::vector<double>& off,
                        const std::vector<double>& probe) {
  double num = 0, den = 0;
  for (std::size_t k = 0; k < measured.size() && k < off.size() && k < probe.size(); ++k) {
    if (!std::isfinite(measured[k] + off[k] + probe[k])) continue;
    num += (probe[k] - off[k]) * (measured[k] - off[k]);
    den += (probe[k] - off[k]) * (probe[k] - off[k]);
  }
  return den > 0 ? num / den : NAN;
}

// How far along the probe the effect's force must go for the simulated cohesion intercepts to
// meet the measured ones, each level's tau_c taken as linear in the force: the least-squares
// s of (c_data - c_off) = s (c_probe - c_off) over the levels. NAN where no level has one.
double Calibrator::intercept_secant(const std::vector<std::size_t>& rows, const Evaluation& off,
                                    const Evaluation& probe) const {
  if (!off.ok || !probe.ok) return NAN;
  return internal::intercept_secant(level_intercepts(rows, nullptr), level_intercepts(rows, &off),
                                    level_intercepts(rows, &probe));
}

// The last parameter's s.e. from the chi2 profile over every evaluation of the fit: with an
// effect, mu profiled out along its sensitivity; for the base fit's mu alone, its chi2 itself.
// A parabola through chi2_p(theta_last) by least squares, s.e. = sqrt(scale / c2) for chi2_p = c0 +
// c1 x + c2 x^2. The points span the screening's probe and the LM steps, a baseline far longer than
// a probe step, so the run noise that swamps a local difference is a small part of the curvature.
// Infinite when the parabola does not curve upwards or fewer than 3 distinct values were evaluated.
double Calibrator::profile_se(const Fit& f, double scale) {
  const long P = static_cast<long>(f.theta.size());
  std::vector<std::pair<double, double>> pts;  // (theta_1 - fitted, profiled chi2)
  for (const auto& [th, e] : f.seen) {
    if (!e.ok || e.r.size() != f.J.rows()) continue;
    const Eigen::VectorXd w = e.sigma.array().inverse().square();
    const Eigen::VectorXd jm = f.J.col(0);
    const double a = jm.dot(w.asDiagonal() * jm);
    const double dmu = P > 1 && a > 0 ? -jm.dot(w.asDiagonal() * e.r) / a : 0.0;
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

// jn: per column, Var(J_ik) / s_i^2 (2 / h^2 for a forward difference over h, less where
// later secant steps or the response surface measured the slope over a longer baseline).
Information Calibrator::information(const Eigen::MatrixXd& J, const Eigen::ArrayXd& jn,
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
Eigen::ArrayXd Calibrator::run_noise_weights(const Evaluation& e) {
  const Eigen::ArrayXd s2 = e.sigma.array().square(), a2 = e.meas_rel.array().square();
  return (s2 - a2).max(0.0) / s2;
}

}  // namespace regimemap::calibrate::internal
