#include "engine/run_record.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "engine/steady_state.hpp"

namespace regimemap::engine::detail {

namespace {

const char* const kScalarNames[kVxSlab] = {"strain",
                                           "time",
                                           "stress_xx",
                                           "stress_yy",
                                           "stress_zz",
                                           "stress_xy",
                                           "stress_yx",
                                           "stress_contact_xx",
                                           "stress_contact_yy",
                                           "stress_contact_zz",
                                           "stress_contact_xy",
                                           "stress_contact_yx",
                                           "stress_streaming_xx",
                                           "stress_streaming_yy",
                                           "stress_streaming_zz",
                                           "stress_streaming_xy",
                                           "stress_streaming_yx",
                                           "coordination",
                                           "granular_temperature",
                                           "overlap_mean",
                                           "overlap_max",
                                           "contact_force_mean",
                                           "sliding_fraction",
                                           "nu",
                                           "box_ly",
                                           "contact_time_ratio_sum",
                                           "contact_events"};

}  // namespace

const std::vector<std::string> kNames = [] {
  std::vector<std::string> v(kScalarNames, kScalarNames + kVxSlab);
  for (int k = 0; k < kProfileSlabs; ++k) v.push_back("vx_relative_slab_" + std::to_string(k));
  for (int k = 0; k < kProfileSlabs; ++k) v.push_back("nu_slab_" + std::to_string(k));
  return v;
}();

void put_components(const Tensor3& p, double* out) {
  out[0] = p[0];
  out[1] = p[4];
  out[2] = p[8];
  out[3] = -p[3];  // y-plane, x-force
  out[4] = -p[1];
}

std::string fmt(double v, int prec) {
  std::ostringstream o;
  o.precision(prec);
  o << v;
  return o.str();
}

// ---- the sampler ---------------------------------------------------------------------------

ShearRecord::ShearRecord() : blocks_(kCount), rows_(kCount), acc_(kCount, 0.0) {}

ShearRecord::ShearRecord(std::vector<std::vector<double>> blocks,
                         std::vector<std::vector<double>> rows, std::vector<int> block_first_row)
    : blocks_(std::move(blocks)),
      rows_(std::move(rows)),
      block_first_row_(std::move(block_first_row)),
      acc_(kCount, 0.0) {}

void ShearRecord::row_of(const Sample& s, const SlabProfile& prof, double* rec) {
  rec[kStrain] = s.strain;
  rec[kTime] = s.time;
  Tensor3 tot;
  for (int u = 0; u < 9; ++u) tot[u] = s.pressure_contact[u] + s.pressure_streaming[u];
  put_components(tot, rec + kXX);
  put_components(s.pressure_contact, rec + kCXX);
  put_components(s.pressure_streaming, rec + kSXX);
  rec[kZ] = s.coordination;
  rec[kT] = s.granular_temperature;
  rec[kOverlapMean] = s.overlap_mean;
  rec[kOverlapMax] = s.overlap_max;
  rec[kContactForce] = s.contact_force_mean;
  rec[kSliding] = s.sliding_fraction;
  rec[kNu] = s.nu;
  rec[kLy] = s.box_ly;
  rec[kRatioSum] = s.contact_time_ratio_sum;
  rec[kEvents] = double(s.contact_events);
  for (int k = 0; k < kProfileSlabs; ++k) {
    rec[kVxSlab + k] = prof.vx_relative[k];
    rec[kNuSlab + k] = prof.nu[k];
  }
}

void ShearRecord::add_row(const double* rec) {
  for (int q = 0; q < kCount; ++q) rows_[q].push_back(rec[q]);
}

void ShearRecord::accumulate(const double* rec) {
  for (int q = 0; q < kCount; ++q) acc_[q] += rec[q];
  block_max_overlap_ = std::max(block_max_overlap_, rec[kOverlapMax]);
  ++in_block_;
}

bool ShearRecord::block_due(double strain, double block_strain) const {
  return !(strain + 1e-9 < (blocks_closed() + 1) * block_strain);
}

void ShearRecord::close_block() {
  for (int q = 0; q < kCount; ++q) blocks_[q].push_back(acc_[q] / in_block_);
  blocks_[kOverlapMax].back() = block_max_overlap_;
  blocks_[kRatioSum].back() = acc_[kRatioSum];  // sums, not means, for event statistics
  blocks_[kEvents].back() = acc_[kEvents];
  std::fill(acc_.begin(), acc_.end(), 0.0);
  block_max_overlap_ = 0;
  in_block_ = 0;
  block_first_row_.push_back(static_cast<int>(rows_[0].size()));
}

TimeSeries ShearRecord::series(std::size_t from, std::size_t to) const {
  TimeSeries ts;
  auto part = [&](int q) {
    return std::vector<double>(rows_[q].begin() + static_cast<long>(from),
                               rows_[q].begin() + static_cast<long>(to));
  };
  for (int q = 0; q < kCount; ++q) {
    if (q == kRatioSum || q == kEvents) continue;
    ts.column(kNames[q]) = part(q);
  }
  std::vector<double>& ctr = ts.column("contact_time_ratio");
  for (std::size_t r = from; r < to; ++r)
    ctr.push_back(rows_[kEvents][r] > 0 ? rows_[kRatioSum][r] / rows_[kEvents][r] : NAN);
  ts.column("contact_events") = part(kEvents);
  return ts;
}

// ---- failures a user can act on --------------------------------------------------------------

std::string sample_failure(const double* rec, const Sample& s, const RunParams& prm, double gamma,
                           double box_ly) {
  const bool stress = prm.mode == Mode::stress;
  bool finite = true;
  for (int q = kXX; q <= kSYX; ++q) finite = finite && std::isfinite(rec[q]);
  if (!finite || !std::isfinite(s.granular_temperature))
    return "simulation diverged (non-finite stress) at strain " + fmt(s.strain) +
           "; lower dt_fraction or raise k*";
  if (s.overlap_mean > prm.overlap_mean_limit || s.overlap_max > prm.overlap_max_limit)
    return (stress ? "t* too large (t*=" + fmt(prm.tstar) + ")"
                   : "k* too small for nu=" + fmt(prm.nu)) +
           ": mean overlap " + fmt(100 * s.overlap_mean, 2) + "% of d, max " +
           fmt(100 * s.overlap_max, 2) + "% (limits " + fmt(100 * prm.overlap_mean_limit, 2) +
           "%, " + fmt(100 * prm.overlap_max_limit, 2) + "%); raise k* or lower nu";
  if (stress && (s.nu > 0.74 || s.nu < 0.02))
    return "cannot hold tau0 (t*=" + fmt(prm.tstar) + "): solid fraction " + fmt(s.nu) +
           (s.nu > 0.74 ? "; lower t*" : "; raise t*");
  const double vmax = gamma * box_ly;
  if (s.granular_temperature > 100.0 * vmax * vmax)
    return "energy runaway: granular temperature " + fmt(s.granular_temperature) +
           " exceeds 100 (gamma L_y)^2; lower dt_fraction";
  return "";
}

// ---- the steady-state detector -------------------------------------------------------------

SteadyState detect_steady_state(const ShearRecord& r, const RunParams& prm) {
  const bool stress = prm.mode == Mode::stress;
  const auto& blocks = r.blocks();
  SteadyState st;
  st.blocks = r.blocks_closed();
  st.truncation = std::max(mser_truncation(blocks[kYY]), mser_truncation(blocks[kXY]));
  if (stress) st.truncation = std::max(st.truncation, mser_truncation(blocks[kNu]));
  st.enough = st.blocks - st.truncation >= prm.min_blocks;
  if (st.enough) {
    const BatchEstimate est_yy = batch_means(blocks[kYY], st.truncation);
    const BatchEstimate est_xy = batch_means(blocks[kXY], st.truncation);
    st.rel_se_yy = est_yy.se / std::abs(est_yy.mean);
    st.rel_se_xy = est_xy.se / std::abs(est_xy.mean);
    if (stress)
      st.nu_settled = batch_means(blocks[kNu], st.truncation).se <= prm.target_se_nu &&
                      !block_drift(blocks[kNu], st.truncation).significant;
  }
  st.converged =
      st.enough && st.rel_se_yy <= prm.target_se && st.rel_se_xy <= prm.target_se && st.nu_settled;
  return st;
}

// ---- the summary builder -------------------------------------------------------------------

std::string build_summary(RunSummary& sm, TimeSeries& ts, const ShearRecord& r,
                          const SteadyState& st, const RunParams& prm,
                          const contact::ContactSpec& spec, double gamma, double tau0,
                          double strain, const Particles& p, const ShearBox& box) {
  const bool stress = prm.mode == Mode::stress;
  const auto& blocks = r.blocks();
  const int trunc = st.truncation, m = st.blocks;
  sm.strain = strain;
  sm.transient_strain = trunc * prm.block_strain;
  sm.steady_blocks = m - trunc;
  auto mean_of = [&](int q) { return batch_means(blocks[q], trunc).mean; };
  auto se_of = [&](int q) { return batch_means(blocks[q], trunc).se; };
  auto fill = [&](StressComponents& c, int q0, StressComponents* se) {
    double* v = &c.xx;
    for (int u = 0; u < 5; ++u) v[u] = mean_of(q0 + u);
    if (se) {
      double* e = &se->xx;
      for (int u = 0; u < 5; ++u) e[u] = se_of(q0 + u);
    }
  };
  fill(sm.stress, kXX, &sm.stress_se);
  fill(sm.stress_contact, kCXX, nullptr);
  fill(sm.stress_streaming, kSXX, nullptr);
  const double kn = spec.k, ninv = 1.0 / spec.exponent;
  auto elastic_scaled = [&](double tau) {  // (tau d^(2-n)/k_n)^(1/n), sign kept
    return std::copysign(std::pow(std::abs(tau) / kn, ninv), tau);
  };
  sm.stress_elastic_scaled_yy = elastic_scaled(sm.stress.yy);
  sm.stress_elastic_scaled_xy = elastic_scaled(sm.stress.xy);
  sm.stress_inertial_scaled_yy = sm.stress.yy;  // rho = d = gamma = 1
  sm.stress_inertial_scaled_xy = sm.stress.xy;
  std::vector<double> ratio(m);
  for (int b = 0; b < m; ++b) ratio[b] = blocks[kXY][b] / blocks[kYY][b];
  const BatchEstimate er = batch_means(ratio, trunc);
  sm.stress_ratio = sm.stress.xy / sm.stress.yy;
  sm.stress_ratio_se = er.se;
  sm.inertial_number = sm.stress.yy > 0 ? gamma / std::sqrt(sm.stress.yy) : INFINITY;
  sm.coordination = mean_of(kZ);
  sm.coordination_se = se_of(kZ);
  sm.granular_temperature = mean_of(kT);
  sm.overlap_mean = mean_of(kOverlapMean);
  sm.overlap_max =
      *std::max_element(blocks[kOverlapMax].begin() + trunc, blocks[kOverlapMax].end());
  sm.sliding_fraction = mean_of(kSliding);
  sm.contact_force_mean = mean_of(kContactForce);
  sm.nu = mean_of(kNu);
  sm.nu_se = stress ? se_of(kNu) : 0.0;
  if (stress) {
    const DriftEstimate dr = block_drift(blocks[kNu], trunc);
    sm.nu_drift_per_strain = dr.slope / prm.block_strain;
    sm.nu_drift_per_strain_se = dr.se / prm.block_strain;
    sm.nu_drift_significant = dr.significant;
  }
  sm.box_ly = mean_of(kLy);
  if (stress) {
    sm.stress_control_ratio = sm.stress.yy / tau0;
    sm.stress_control_ratio_se = sm.stress_se.yy / tau0;
  }
  {
    const std::vector<std::vector<double>> vx(blocks.begin() + kVxSlab,
                                              blocks.begin() + kVxSlab + kProfileSlabs),
        nus(blocks.begin() + kNuSlab, blocks.begin() + kNuSlab + kProfileSlabs);
    const ProfileCheck pc = check_profiles(vx, nus, blocks[kLy], trunc, gamma);
    sm.homogeneous_window_fraction = pc.fraction();
    sm.local_shear_rate_min = pc.rate_min;
    sm.local_shear_rate_max = pc.rate_max;
    sm.nu_profile_deviation_max = pc.nu_deviation_max;
    sm.bond_order_q6 = bond_order_q6(p, box);
  }
  double rsum = 0, ev = 0;
  for (int b = trunc; b < m; ++b) {
    rsum += blocks[kRatioSum][b];
    ev += blocks[kEvents][b];
  }
  sm.contact_time_ratio = ev > 0 ? rsum / ev : 0.0;
  sm.contact_events = static_cast<long>(ev);

  // time series, with the per-sample contact-time ratio in place of the raw sums
  ts = r.series(0, r.rows_kept());
  ts.steady_start_row = r.block_first_row()[trunc];
  if (stress &&
      std::abs(sm.stress_control_ratio - 1.0) > std::max(0.05, 3.0 * sm.stress_control_ratio_se))
    return "could not hold tau0: mean tau_yy/tau0 = " + fmt(sm.stress_control_ratio) + " +- " +
           fmt(sm.stress_control_ratio_se);
  return "";
}

std::pair<std::string, std::string> run_outcome(const RunSummary& sm, const SteadyState& st,
                                                const RunParams& prm) {
  const bool stress = prm.mode == Mode::stress;
  if (st.converged)
    return {"converged",
            "relative standard errors of tau_yy and tau_xy below " + fmt(prm.target_se) +
                (stress ? ", s.e. of nu below " + fmt(prm.target_se_nu) + " and no drift of nu"
                        : std::string())};
  std::string why_not = "strain limit " + fmt(prm.max_strain) + " reached; relative s.e. tau_yy " +
                        fmt(st.rel_se_yy) + ", tau_xy " + fmt(st.rel_se_xy);
  if (stress)
    why_not += "; nu s.e. " + fmt(sm.nu_se) + " (target " + fmt(prm.target_se_nu) + "), drift " +
               fmt(sm.nu_drift_per_strain) + " +- " + fmt(sm.nu_drift_per_strain_se) +
               " per strain" + (sm.nu_drift_significant ? " (significant)" : "");
  return {"strain_limit", why_not};
}

}  // namespace regimemap::engine::detail
