// Runs -> residuals: the quantities a row compares, the simulated values in measured units,
// and the log residuals with their errors (the measurement's and the run's, widened by the
// packings' scatter).
#include <cmath>

#include "calibrate/calibrator.hpp"

namespace regimemap::calibrate::internal {

std::vector<Quantity> Calibrator::quantities(const std::vector<std::size_t>& rows) const {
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

// A run's stress unit [Pa] for its row. A stress row's stresses scale with its applied
// stress (tau0_sim = t* k* in simulation units): the same as the material's stress unit at
// its own rate, and right inside the rate-independent limit, where the run's k* is not the
// row's. Forces alike: F / (tau0 d^2) is what the limit keeps.
double Calibrator::stress_unit_pa(const RunSummary& s, const MeasuredRow& row) const {
  return row.mode == engine::Mode::stress ? row.tau0_pa / (s.params.tstar * s.params.kstar)
                                          : engine::stress_unit_pa(data_.material, row.shear_rate);
}

double Calibrator::force_unit_n(const RunSummary& s, const MeasuredRow& row) const {
  const double d = data_.material.diameter_m;
  return stress_unit_pa(s, row) * d * d;
}

// the row's own inertial number (inside the limit the run's is the limit's)
double Calibrator::inertial_number(const RunSummary& s, const MeasuredRow& row) const {
  const engine::Material& m = data_.material;
  if (row.mode != engine::Mode::stress ||
      std::abs(engine::tstar_of(m, row.tau0_pa) / s.params.tstar - 1) < 1e-9)
    return s.inertial_number;
  return row.shear_rate * m.diameter_m * std::sqrt(m.density_kg_m3 / row.tau0_pa);
}

// simulated value and its standard error in the measured units
std::pair<double, double> Calibrator::simulated(const RunSummary& s, const MeasuredRow& row,
                                                const std::string& what) const {
  const double unit = stress_unit_pa(s, row);
  if (what == "tau_yy") return {s.stress.yy * unit, s.stress_se.yy * unit};
  if (what == "tau_xy") return {s.stress.xy * unit, s.stress_se.xy * unit};
  return {s.nu, s.nu_se};
}

double Calibrator::kappa(std::size_t row, const std::string& what) const {
  const auto it = scatter_.find({row, what});
  return it == scatter_.end() ? 1.0 : it->second.kappa;
}

void widen_by(Evaluation& e, const Eigen::ArrayXd& d2, double share) {
  if (!e.ok || e.r.size() != d2.size()) return;
  for (long k = 0; k < d2.size(); ++k)
    e.sigma[k] =
        std::sqrt(std::max(e.sigma[k] * e.sigma[k], e.meas_rel[k] * e.meas_rel[k] + share * d2[k]));
  e.chi2 = (e.r.array() / e.sigma.array()).square().sum();
}

// The same rows at two packings (seed shifts 0 and 1, the same for every model: common random
// numbers across candidates kept): mean residual, simulation variance halved.
Evaluation Calibrator::pair_mean(const Evaluation& a, const Evaluation& b) const {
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

Evaluation Calibrator::compare(const std::vector<std::size_t>& rows,
                               std::vector<RunSummary> runs) const {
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
      e.failure = "line " + std::to_string(data_.rows[q[k].row].line) + ": simulated " + q[k].what +
                  " is not positive";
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

// A run's contact forces relative to k_n d^n scale with t* (at a fixed Bond number): the
// factor to the row's own t* from the one simulated (1 unless the row ran inside the limit).
double Calibrator::limit_factor(const RunSummary& s, std::size_t row) const {
  const MeasuredRow& r = data_.rows[row];
  if (r.mode != engine::Mode::stress || !(s.params.tstar > 0)) return 1.0;
  return engine::tstar_of(data_.material, r.tau0_pa) / s.params.tstar;
}

}  // namespace regimemap::calibrate::internal
