// Internal to engine/run*.cpp: the run loop as templates over the compiled contact model,
// instantiated per normal law in run_linear.cpp, run_hertz.cpp and run_power.cpp so the build
// compiles the force-loop variants in parallel.
#pragma once
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>
#include <thread>
#include <vector>

#include "engine/contact/registry.hpp"
#include "engine/restitution.hpp"
#include "engine/run.hpp"
#include "engine/shear_simulation.hpp"
#include "engine/steady_state.hpp"
#include "engine/structure.hpp"

namespace regimemap::engine::detail {

// Quantities recorded per sample; the block statistics and the time series share this list.
enum Q {
  kStrain,
  kTime,
  kXX,
  kYY,
  kZZ,
  kXY,
  kYX,  // total
  kCXX,
  kCYY,
  kCZZ,
  kCXY,
  kCYX,  // contact
  kSXX,
  kSYY,
  kSZZ,
  kSXY,
  kSYX,  // streaming
  kZ,
  kT,
  kOverlapMean,
  kOverlapMax,
  kContactForce,
  kSliding,
  kNu,
  kLy,
  kRatioSum,
  kEvents,
  kVxSlab,                            // kProfileSlabs columns: v_x - gamma y per slab
  kNuSlab = kVxSlab + kProfileSlabs,  // kProfileSlabs columns: solid fraction per slab
  kCount = kNuSlab + kProfileSlabs
};
inline const char* const kScalarNames[kVxSlab] = {"strain",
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
inline const std::vector<std::string> kNames = [] {
  std::vector<std::string> v(kScalarNames, kScalarNames + kVxSlab);
  for (int k = 0; k < kProfileSlabs; ++k) v.push_back("vx_relative_slab_" + std::to_string(k));
  for (int k = 0; k < kProfileSlabs; ++k) v.push_back("nu_slab_" + std::to_string(k));
  return v;
}();

// Pressure tensor -> summary components (shear components change sign: they resist shear).
void put_components(const Tensor3& p, double* out);
std::string fmt(double v, int prec = 3);

struct Start {
  Particles particles;
  ShearBox box;
  double growth_from = 1.0;  // initial radius scale
};
// Random non-overlapping placement at a low solid fraction in the final box; the particles
// then grow to full size while sheared.
Start random_start(const RunParams& prm, double skin);

// A simulation after the start-up (growth to full size while sheared) and the facts about it.
template <class Model>
struct Started {
  ShearSimulation<Model> sim;
  double tbc;
  bool cancelled;
};

// The integrator's settings for a run whose binary collision time is tbc.
inline SimulationSettings simulation_settings(const RunParams& prm,
                                              const contact::ContactSpec& spec, double tbc,
                                              double gamma) {
  const DimensionlessCollision dc = dimensionless_collision(spec.alpha, spec.exponent);
  SimulationSettings set;
  set.dt = prm.dt_fraction * tbc;
  set.skin = prm.skin;
  set.threads = prm.threads;
  set.collision_time_dimensionless = dc.duration;
  // t_c/T_bc: T_bc at each contact's impact speed, floored at 0.1 gamma d (docs/REGIMES.md)
  set.contact_time_speed_floor = 0.1 * std::abs(gamma) * 1.0;
  set.torque_arm_overlap_share = prm.torque_arm == "contact_point" ? 0.5 : 0.0;
  if (prm.mode == Mode::stress) {
    set.stress.enabled = true;
    set.stress.tau0 = prm.tstar * spec.k;  // tau0 = t* k_n / d^(2-n), d = 1
    // box response: slower than a collision, faster than the flow's strain scale (see
    // ShearSimulation::update_stress_control)
    set.stress.relax_time = std::clamp(0.2 / std::abs(gamma), 10.0 * tbc, 50.0 * tbc);
  }
  return set;
}

template <class Model>
Started<Model> start_up(const Model& model, const RunParams& prm, const contact::ContactSpec& spec,
                        const RunHooks& hooks) {
  Start st = random_start(prm, prm.skin);
  const int n = prm.particles;
  double mmin = INFINITY;
  for (double m : st.particles.mass) mmin = std::min(mmin, m);
  const double gamma = st.box.shear_rate;
  // binary collision at the shear velocity over one diameter, between the two lightest spheres
  const double tbc =
      binary_collision_time(spec.k, spec.exponent, spec.alpha, 0.5 * mmin, gamma * 1.0);
  const SimulationSettings set = simulation_settings(prm, spec, tbc, gamma);
  std::vector<double> final_radius(st.particles.cut_radius);

  // frictionless growth under shear (friction would jam the packing below nu)
  const Model growth_model = model.for_growth();
  Started<Model> out{ShearSimulation<Model>(growth_model, std::move(st.particles), st.box, set),
                     tbc, false};
  ShearSimulation<Model>& sim = out.sim;
  sim.nl.sort_min_particles = spatial_sort_threshold(prm.spatial_sort);
  const long growth_steps =
      st.growth_from < 1.0 ? static_cast<long>(std::ceil(prm.growth_strain / (gamma * set.dt))) : 0;
  const long report_every = std::max(1L, growth_steps / 20);
  for (long s = 0; s < growth_steps; ++s) {
    const double g = st.growth_from + (1.0 - st.growth_from) * double(s + 1) / growth_steps;
    for (int i = 0; i < n; ++i) sim.p.radius[i] = g * final_radius[i];
    sim.step();
    if (hooks.progress && (s + 1) % report_every == 0) {
      Progress pr;
      pr.phase = "start-up";
      pr.strain = gamma * sim.time;
      pr.max_strain = prm.growth_strain;
      pr.steps = sim.steps;
      if (!hooks.progress(pr)) {
        out.cancelled = true;
        break;
      }
    }
  }
  sim.model = model;
  return out;
}

// The simulation of a checkpoint, as it was when saved.
template <class Model>
Started<Model> resume_from(const Model& model, const RunParams& prm,
                           const contact::ContactSpec& spec, const RunCheckpoint& cp) {
  const double tbc = cp.binary_collision_time;
  SimulationSettings set = simulation_settings(prm, spec, tbc, cp.simulation.box.shear_rate);
  Started<Model> out{ShearSimulation<Model>(model, cp.simulation, set), tbc, false};
  out.sim.nl.sort_min_particles = spatial_sort_threshold(prm.spatial_sort);
  return out;
}

// Time-series rows [from, to) of the per-sample record, in the run file's columns: the
// per-sample contact-time ratio in place of the raw sums.
inline TimeSeries series_rows(const std::vector<std::vector<double>>& rows, std::size_t from,
                              std::size_t to) {
  TimeSeries ts;
  auto part = [&](int q) {
    return std::vector<double>(rows[q].begin() + static_cast<long>(from),
                               rows[q].begin() + static_cast<long>(to));
  };
  for (int q = 0; q < kCount; ++q) {
    if (q == kRatioSum || q == kEvents) continue;
    ts.column(kNames[q]) = part(q);
  }
  std::vector<double>& ctr = ts.column("contact_time_ratio");
  for (std::size_t r = from; r < to; ++r)
    ctr.push_back(rows[kEvents][r] > 0 ? rows[kRatioSum][r] / rows[kEvents][r] : NAN);
  ts.column("contact_events") = part(kEvents);
  return ts;
}

template <class Model>
RunResult run_with_model(const Model& model, const RunParams& prm, const contact::ContactSpec& spec,
                         const RunHooks& hooks, const RunCheckpoint* resume) {
  const auto wall0 = std::chrono::steady_clock::now() -
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(resume ? resume->wall_seconds : 0.0));
  RunResult res;
  RunSummary& sm = res.summary;
  sm.params = prm;
  sm.engine_version = engine_version();
  sm.threads = prm.threads;
  sm.spatial_sort = prm.particles >= spatial_sort_threshold(prm.spatial_sort);
  sm.exponent = spec.exponent;
  sm.damping_alpha = spec.alpha;
  sm.nu = prm.nu;
  const int n = prm.particles;

  const bool stress = prm.mode == Mode::stress;
  if (resume) {
    bool same = resume->quantities.size() == std::size_t(kCount) &&
                resume->block_means.size() == std::size_t(kCount) &&
                resume->samples.size() == std::size_t(kCount) &&
                resume->simulation.particles.size() == std::size_t(prm.particles);
    for (int q = 0; same && q < kCount; ++q)
      same = resume->quantities[q] == kNames[q] &&
             resume->block_means[q].size() == resume->block_means[0].size() &&
             resume->samples[q].size() == resume->samples[0].size();
    same = same && resume->block_first_row.size() == resume->block_means[0].size() + 1;
    if (!same) throw ParamError("resume", "the checkpoint's record does not fit this engine");
  }
  Started<Model> su =
      resume ? resume_from(model, prm, spec, *resume) : start_up(model, prm, spec, hooks);
  ShearSimulation<Model>& sim = su.sim;
  const double gamma = sim.box.shear_rate;
  sm.dt = sim.set.dt;
  sm.binary_collision_time = su.tbc;
  sm.box_lx = sim.box.lx;
  sm.box_ly = sim.box.ly;
  sm.box_lz = sim.box.lz;
  auto finish = [&](const std::string& status, const std::string& reason) {
    sm.status = status;
    sm.reason = reason;
    sm.steps = sim.steps;
    sm.neighbor_builds = sim.nl.builds;
    sm.steps_per_neighbor_build = sim.nl.builds ? double(sim.steps) / sim.nl.builds : 0;
    sm.wall_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    sm.particle_steps_per_second =
        sm.wall_seconds > 0 ? double(n) * sim.steps / sm.wall_seconds : 0;
    // snapshot in particle-id order (the engine reorders particles by cell)
    Snapshot& snap = res.final_state;
    snap.pos.resize(n);
    snap.vel.resize(n);
    snap.omega.resize(n);
    snap.id.resize(n);
    snap.diameter.resize(n);
    for (int i = 0; i < n; ++i) {
      const int k = sim.p.id[i];
      snap.pos[k] = sim.p.pos[i];
      snap.vel[k] = sim.p.vel[i];
      snap.omega[k] = sim.p.omega[i];
      snap.id[k] = k;
      snap.diameter[k] = 2 * sim.p.radius[i];
    }
    snap.box = sim.box;
    snap.time = sim.time;
    return res;
  };
  if (su.cancelled) return finish("failed", "cancelled");

  // shear phase
  const double t0 = resume ? resume->shear_start_time : sim.time;
  const long sample_every = std::max(1L, std::lround(0.01 / (gamma * sim.set.dt)));
  std::vector<std::vector<double>> blocks(kCount);  // block means
  std::vector<double> acc(kCount, 0.0);
  double block_max_overlap = 0;
  long in_block = 0;
  std::vector<std::vector<double>> rows(kCount);
  std::vector<int> block_first_row{0};
  int trunc = 0;
  if (resume) {
    blocks = resume->block_means;
    rows = resume->samples;
    block_first_row = resume->block_first_row;
    if (hooks.on_rows) hooks.on_rows(series_rows(rows, 0, rows[0].size()), 0);
  }

  for (;;) {
    for (long k = 1; k < sample_every; ++k) sim.step();
    Sample s;
    sim.step_measured(s);
    s.strain = gamma * (sim.time - t0);
    double rec[kCount];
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
    {
      const SlabProfile prof = slab_profile(sim.p, sim.box);
      for (int k = 0; k < kProfileSlabs; ++k) {
        rec[kVxSlab + k] = prof.vx_relative[k];
        rec[kNuSlab + k] = prof.nu[k];
      }
    }
    for (int q = 0; q < kCount; ++q) rows[q].push_back(rec[q]);
    if (hooks.on_sample) hooks.on_sample(sim.p, sim.box, s);

    // failures a user can act on
    bool finite = true;
    for (int q = kXX; q <= kSYX; ++q) finite = finite && std::isfinite(rec[q]);
    if (!finite || !std::isfinite(s.granular_temperature))
      return finish("failed", "simulation diverged (non-finite stress) at strain " + fmt(s.strain) +
                                  "; lower dt_fraction or raise k*");
    if (s.overlap_mean > prm.overlap_mean_limit || s.overlap_max > prm.overlap_max_limit)
      return finish("failed", (stress ? "t* too large (t*=" + fmt(prm.tstar) + ")"
                                      : "k* too small for nu=" + fmt(prm.nu)) +
                                  ": mean overlap " + fmt(100 * s.overlap_mean, 2) +
                                  "% of d, max " + fmt(100 * s.overlap_max, 2) + "% (limits " +
                                  fmt(100 * prm.overlap_mean_limit, 2) + "%, " +
                                  fmt(100 * prm.overlap_max_limit, 2) + "%); raise k* or lower nu");
    if (stress && (s.nu > 0.74 || s.nu < 0.02))
      return finish("failed", "cannot hold tau0 (t*=" + fmt(prm.tstar) + "): solid fraction " +
                                  fmt(s.nu) + (s.nu > 0.74 ? "; lower t*" : "; raise t*"));
    const double vmax = gamma * sim.box.ly;
    if (s.granular_temperature > 100.0 * vmax * vmax)
      return finish("failed", "energy runaway: granular temperature " +
                                  fmt(s.granular_temperature) +
                                  " exceeds 100 (gamma L_y)^2; lower dt_fraction");

    for (int q = 0; q < kCount; ++q) acc[q] += rec[q];
    block_max_overlap = std::max(block_max_overlap, s.overlap_max);
    ++in_block;
    const int nblocks = static_cast<int>(blocks[0].size());
    if (s.strain + 1e-9 < (nblocks + 1) * prm.block_strain) continue;

    // close a block
    for (int q = 0; q < kCount; ++q) blocks[q].push_back(acc[q] / in_block);
    blocks[kOverlapMax].back() = block_max_overlap;
    blocks[kRatioSum].back() = acc[kRatioSum];  // sums, not means, for event statistics
    blocks[kEvents].back() = acc[kEvents];
    std::fill(acc.begin(), acc.end(), 0.0);
    block_max_overlap = 0;
    in_block = 0;
    block_first_row.push_back(static_cast<int>(rows[0].size()));
    if (hooks.on_rows)
      hooks.on_rows(series_rows(rows, block_first_row[nblocks], rows[0].size()),
                    block_first_row[nblocks]);
    const int m = nblocks + 1;
    trunc = std::max(mser_truncation(blocks[kYY]), mser_truncation(blocks[kXY]));
    if (stress) trunc = std::max(trunc, mser_truncation(blocks[kNu]));
    const bool enough = m - trunc >= prm.min_blocks;
    double rel_yy = -1, rel_xy = -1;
    bool nu_settled = true;  // stress mode: nu's s.e. at its absolute target and no drift
    if (enough) {
      const BatchEstimate est_yy = batch_means(blocks[kYY], trunc);
      const BatchEstimate est_xy = batch_means(blocks[kXY], trunc);
      rel_yy = est_yy.se / std::abs(est_yy.mean);
      rel_xy = est_xy.se / std::abs(est_xy.mean);
      if (stress)
        nu_settled = batch_means(blocks[kNu], trunc).se <= prm.target_se_nu &&
                     !block_drift(blocks[kNu], trunc).significant;
    }
    Progress pr;
    pr.phase = "shear";
    pr.strain = s.strain;
    pr.max_strain = prm.max_strain;
    pr.rel_se_yy = rel_yy;
    pr.rel_se_xy = rel_xy;
    pr.nu = blocks[kNu].back();
    pr.tau_yy = blocks[kYY].back();
    pr.tau_xy = blocks[kXY].back();
    pr.tau0 = stress ? sim.set.stress.tau0 : 0.0;
    pr.steps = sim.steps;
    if (hooks.progress && !hooks.progress(pr)) return finish("failed", "cancelled");
    const bool converged =
        enough && rel_yy <= prm.target_se && rel_xy <= prm.target_se && nu_settled;
    const bool limit = s.strain >= prm.max_strain - 1e-9;
    if (!converged && !limit) {
      if (hooks.checkpoint && hooks.checkpoint_due && hooks.checkpoint_due(pr)) {
        RunCheckpoint cp;
        cp.params = prm;
        cp.engine_version = sm.engine_version;
        cp.simulation = sim.state();
        cp.binary_collision_time = su.tbc;
        cp.shear_start_time = t0;
        cp.wall_seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
        cp.strain = s.strain;
        cp.quantities.assign(kNames.begin(), kNames.end());
        cp.block_means = blocks;
        cp.samples = rows;
        cp.block_first_row = block_first_row;
        hooks.checkpoint(cp);
      }
      continue;
    }

    // steady-state statistics over blocks [trunc, m)
    sm.strain = s.strain;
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
      const double tau0 = sim.set.stress.tau0;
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
      sm.bond_order_q6 = bond_order_q6(sim.p, sim.box);
    }
    double rsum = 0, ev = 0;
    for (int b = trunc; b < m; ++b) {
      rsum += blocks[kRatioSum][b];
      ev += blocks[kEvents][b];
    }
    sm.contact_time_ratio = ev > 0 ? rsum / ev : 0.0;
    sm.contact_events = static_cast<long>(ev);

    // time series, with the per-sample contact-time ratio in place of the raw sums
    TimeSeries& ts = res.series;
    ts = series_rows(rows, 0, rows[0].size());
    ts.steady_start_row = block_first_row[trunc];
    const bool ok = converged;
    if (stress &&
        std::abs(sm.stress_control_ratio - 1.0) > std::max(0.05, 3.0 * sm.stress_control_ratio_se))
      return finish("failed",
                    "could not hold tau0: mean tau_yy/tau0 = " + fmt(sm.stress_control_ratio) +
                        " +- " + fmt(sm.stress_control_ratio_se));
    std::string why_not = "strain limit " + fmt(prm.max_strain) +
                          " reached; relative s.e. tau_yy " + fmt(rel_yy) + ", tau_xy " +
                          fmt(rel_xy);
    if (stress)
      why_not += "; nu s.e. " + fmt(sm.nu_se) + " (target " + fmt(prm.target_se_nu) + "), drift " +
                 fmt(sm.nu_drift_per_strain) + " +- " + fmt(sm.nu_drift_per_strain_se) +
                 " per strain" + (sm.nu_drift_significant ? " (significant)" : "");
    return finish(
        ok ? "converged" : "strain_limit",
        ok ? "relative standard errors of tau_yy and tau_xy below " + fmt(prm.target_se) +
                 (stress ? ", s.e. of nu below " + fmt(prm.target_se_nu) + " and no drift of nu"
                         : std::string())
           : why_not);
  }
}

// Median of a non-empty sample.
inline double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
}

template <class Model>
std::vector<SteadyShearTiming> time_with_model(const Model& model, const RunParams& prm,
                                               const contact::ContactSpec& spec,
                                               const TimingPlan& plan) {
  const std::vector<int>& threads = plan.threads;
  const long steps = plan.steps;
  using clock = std::chrono::steady_clock;
  Started<Model> su = start_up(model, prm, spec, {});
  ShearSimulation<Model>& sim = su.sim;
  const long warm =
      static_cast<long>(std::ceil(plan.warmup_strain / (sim.box.shear_rate * sim.set.dt)));
  for (long s = 0; s < warm; ++s) sim.step();
  // The thread counts take turns in rounds of short blocks, so a slow spell of a shared machine
  // falls on all of them alike and the ratios of one round compare like with like.
  const int rounds = static_cast<int>(std::clamp(steps / 200, 1L, 5L));
  const long block = std::max(1L, steps / rounds);
  const long settle = std::max(1L, block / 10);  // caches and thread pool after a switch
  const int copies = *std::max_element(threads.begin(), threads.end());
  // as many independent one-thread copies as the largest thread count, run at once: their
  // combined rate over one copy's is the best speed-up this machine can give (cores that
  // slow each other down, shared caches, a host's other tenants), with no sharing of data
  if (plan.before_copies) plan.before_copies();
  std::vector<ShearSimulation<Model>> twins;
  if (copies > 1) twins.assign(copies, sim);
  for (auto& t : twins) t.set_threads(1);
  std::vector<std::vector<double>> sec(threads.size());
  std::vector<double> sec_copies;
  std::vector<long> builds(threads.size(), 0);
  Sample smp;
  for (int r = 0; r < rounds; ++r) {
    for (std::size_t q = 0; q < threads.size(); ++q) {
      sim.set_threads(threads[q]);
      for (long s = 0; s < settle; ++s) sim.step();
      const long builds0 = sim.nl.builds;
      const auto t0 = clock::now();
      for (long s = 0; s < block; ++s) sim.step();
      sec[q].push_back(std::chrono::duration<double>(clock::now() - t0).count());
      builds[q] += sim.nl.builds - builds0;
    }
    if (copies > 1) {
      for (auto& t : twins)
        for (long s = 0; s < settle; ++s) t.step();
      const auto t0 = clock::now();
      std::vector<std::thread> run;
      for (auto& t : twins)
        run.emplace_back([&t, block] {
          for (long s = 0; s < block; ++s) t.step();
        });
      for (auto& th : run) th.join();
      sec_copies.push_back(std::chrono::duration<double>(clock::now() - t0).count());
    }
  }
  sim.step_measured(smp);
  const auto one = std::find(threads.begin(), threads.end(), 1);
  std::vector<SteadyShearTiming> out;
  for (std::size_t q = 0; q < threads.size(); ++q) {
    SteadyShearTiming t;
    t.threads = threads[q];
    t.steps = block * rounds;
    t.rounds = rounds;
    t.seconds = std::accumulate(sec[q].begin(), sec[q].end(), 0.0);
    const double per = 1e9 / (double(block) * prm.particles);
    t.ns_per_particle_step = per * median_of(sec[q]);
    t.ns_per_particle_step_best = per * *std::min_element(sec[q].begin(), sec[q].end());
    if (one != threads.end() && threads[q] > 1) {
      std::vector<double> ratio, ceiling;
      const auto& s1 = sec[one - threads.begin()];
      for (int r = 0; r < rounds; ++r) ratio.push_back(s1[r] / sec[q][r]);
      t.speedup = median_of(ratio);
      if (threads[q] == copies) {
        for (int r = 0; r < rounds; ++r) ceiling.push_back(copies * s1[r] / sec_copies[r]);
        t.speedup_ceiling = median_of(ceiling);
      }
    }
    t.steps_per_neighbor_build =
        builds[q] > 0 ? double(t.steps) / double(builds[q]) : double(t.steps);
    t.coordination = smp.coordination;
    t.pairs_per_particle = double(sim.nl.nbr.size()) / prm.particles;
    t.dt = sim.set.dt;
    out.push_back(t);
  }
  return out;
}

// Runs (or times) with the damping, tangential, friction, cohesion and rolling slots resolved
// for one normal law.
template <class Normal>
RunResult run_normal(const Normal& normal, const RunParams& prm, const contact::ContactSpec& spec,
                     const RunHooks& hooks, const RunCheckpoint* resume) {
  return contact::detail::pick_damping(spec, normal, [&](const auto& model) {
    return run_with_model(model, prm, spec, hooks, resume);
  });
}
template <class Normal>
std::vector<SteadyShearTiming> time_normal(const Normal& normal, const RunParams& prm,
                                           const contact::ContactSpec& spec,
                                           const TimingPlan& plan) {
  return contact::detail::pick_damping(
      spec, normal, [&](const auto& model) { return time_with_model(model, prm, spec, plan); });
}

RunResult run_linear(const RunParams&, const contact::ContactSpec&, const RunHooks&,
                     const RunCheckpoint*);
RunResult run_hertz(const RunParams&, const contact::ContactSpec&, const RunHooks&,
                    const RunCheckpoint*);
RunResult run_power(const RunParams&, const contact::ContactSpec&, const RunHooks&,
                    const RunCheckpoint*);
std::vector<SteadyShearTiming> time_linear(const RunParams&, const contact::ContactSpec&,
                                           const TimingPlan&);
std::vector<SteadyShearTiming> time_hertz(const RunParams&, const contact::ContactSpec&,
                                          const TimingPlan&);
std::vector<SteadyShearTiming> time_power(const RunParams&, const contact::ContactSpec&,
                                          const TimingPlan&);

}  // namespace regimemap::engine::detail
