// The integrator and force loop for one compiled contact model: velocity Verlet for
// translation and rotation in a Lees-Edwards box. An updater in HOOMD's sense; it reads and
// changes a Particles state and a ShearBox, nothing else.
#pragma once
#include <algorithm>
#include <cmath>
#include <vector>

#include "engine/measurement.hpp"
#include "engine/neighbor_list.hpp"
#include "engine/particles.hpp"
#include "engine/restitution.hpp"
#include "engine/shear_box.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace regimemap::engine {

// Controlled stress: L_y follows tau_yy - tau0 (see update_stress_control).
struct StressControl {
  bool enabled = false;
  double tau0 = 0;             // target tau_yy (simulation units)
  double relax_time = 0;       // t_r, response time of the box (see update_stress_control)
  double max_rate = 0.2;       // cap on |d ln L_y/dt| / gamma until tau_yy first reaches tau0
  double max_rate_held = 5.0;  // safety cap once held: wide enough never to bite on fluctuations
};

struct SimulationSettings {
  double dt = 1e-4;
  double skin = 0.1;
  int threads = 1;
  double collision_time_dimensionless = M_PI;  // T~(n, alpha): T_bc = T~ (m v^(1-n)/k)^(1/(n+1))
  StressControl stress;
};

template <class Model>
class ShearSimulation {
 public:
  Model model;
  Particles p;
  ShearBox box;
  NeighborList nl;
  SimulationSettings set;
  double time = 0;
  long steps = 0;
  double dilation_rate = 0;  // d ln L_y / dt applied by the stress control
  double tau_yy_now = 0;     // instantaneous tau_yy seen by the stress control

  ShearSimulation(Model m, Particles parts, ShearBox b, SimulationSettings s)
      : model(m), p(std::move(parts)), box(b), set(s) {
    const int t = std::max(1, set.threads);
    set.threads = t;
    buffers_.resize(t);
    acc_.resize(t);
    for (std::size_t i = 0; i < p.size(); ++i) solid_volume_ += p.mass[i];  // rho = 1
    uniform_mass_ =
        std::all_of(p.mass.begin(), p.mass.end(), [&](double m) { return m == p.mass.front(); });
    nl.build(p, box, set.skin, t);
    compute_forces<false>();
  }

  // Binary collision time for a pair of reduced mass m_eff hitting at normal speed v.
  double collision_time(double m_eff, double v) const {
    const double n = model.normal.exponent();
    return set.collision_time_dimensionless *
           std::pow(m_eff * std::pow(v, 1.0 - n) / model.normal.k, 1.0 / (n + 1.0));
  }

  void set_threads(int t) {
    set.threads = std::max(1, t);
    buffers_.assign(set.threads, {});
    acc_.assign(set.threads, {});
  }

  void step() { advance<false>(nullptr); }
  void step_measured(Sample& s) { advance<true>(&s); }

 private:
  struct Accumulators {
    Tensor3 virial{};
    long contacts = 0, sliding = 0, events = 0;
    double overlap_sum = 0, overlap_max = 0, elastic = 0, ratio_sum = 0, load_sum = 0;
    double virial_yy = 0, stiffness_yy = 0;  // for the stress control
    char pad[64];                            // keep threads' accumulators on separate cache lines
  };
  struct Buffers {
    std::vector<Vec3> force, torque;
  };
  std::vector<Buffers> buffers_;
  std::vector<Accumulators> acc_;
  bool uniform_mass_ = false;
  double solid_volume_ = 0;
  double k_smooth_ = 0;       // smoothed compression stiffness (stress control)
  int error_sign_start_ = 0;  // sign of the error before tau_yy first reached tau0
  bool target_reached_ = false;
  double contact_ratio_sum_ = 0;
  long contact_events_ = 0;

  template <bool Measure>
  void advance(Sample* out) {
    const int n = static_cast<int>(p.size());
    const double dt = set.dt, h = 0.5 * set.dt;
    // controlled stress: affine rescaling of y about the cell centre with the box
    const double fy = set.stress.enabled ? std::exp(dilation_rate * dt) : 1.0;
#pragma omp parallel for num_threads(set.threads) schedule(static)
    for (int i = 0; i < n; ++i) {
      p.vel[i] += (h * p.inv_mass[i]) * p.force[i];
      p.omega[i] += (h * p.inv_inertia[i]) * p.torque[i];
      p.pos[i] += dt * p.vel[i];
      p.pos[i].y *= fy;
    }
    box.tilt += dt * box.shear_rate * box.ly;  // Lees-Edwards offset grows at gamma L_y
    box.ly *= fy;
    time += dt;
    ++steps;
    if (nl.needs_rebuild(p, box, set.threads)) nl.build(p, box, set.skin, set.threads);
    compute_forces<Measure>();
    double kin_yy = 0;
#pragma omp parallel for num_threads(set.threads) schedule(static) reduction(+ : kin_yy)
    for (int i = 0; i < n; ++i) {
      p.accel[i] = p.inv_mass[i] * p.force[i];
      p.vel[i] += h * p.accel[i];
      p.omega[i] += (h * p.inv_inertia[i]) * p.torque[i];
      kin_yy += p.mass[i] * p.vel[i].y * p.vel[i].y;
    }
    if (set.stress.enabled) update_stress_control(kin_yy);
    if constexpr (Measure) fill_sample(*out);
  }

  template <bool Measure>
  void compute_forces() {
    const int n = static_cast<int>(p.size());
    const int nt = set.threads;
    const double dt = set.dt;
    Vec3 shift[27];
    double vshift[27];
    for (int c = 0; c < 27; ++c) {
      shift[c] = box.image_shift(image_nx(c), image_ny(c), image_nz(c));
      vshift[c] = box.image_velocity_x(image_ny(c));
    }
    const Vec3* pos = p.pos.data();
    const Vec3* vel = p.vel.data();
    const Vec3* omg = p.omega.data();
    const double* rad = p.radius.data();
    const double* mass = p.mass.data();
    const double* inv_inertia = p.inv_inertia.data();
    const Vec3* acc = p.accel.data();
    const int* start = nl.start.data();
    const int* nbr = nl.nbr.data();
    const std::uint8_t* img = nl.image.data();
    contact::ContactHistory* hist = nl.hist.data();
    const double now = time;
    // equal masses (monodisperse): one reduced mass for all pairs, no sqrt per contact
    const bool uniform = uniform_mass_;
    const bool control = set.stress.enabled;
    const double sqrt_mk_uniform = std::sqrt(model.normal.k * 0.5 * (n ? mass[0] : 0.0));

#pragma omp parallel num_threads(nt)
    {
      int t = 0;
#ifdef _OPENMP
      t = omp_get_thread_num();
#endif
      Vec3* F;
      Vec3* T;
      if (nt == 1) {
        F = p.force.data();
        T = p.torque.data();
      } else {
        buffers_[t].force.resize(n);
        buffers_[t].torque.resize(n);
        F = buffers_[t].force.data();
        T = buffers_[t].torque.data();
      }
      std::fill(F, F + n, Vec3{});
      std::fill(T, T + n, Vec3{});
      Accumulators a{};
#pragma omp for schedule(static)
      for (int i = 0; i < n; ++i) {
        const Vec3 xi = pos[i], vi = vel[i], wi = omg[i];
        const double ri = rad[i], mi = mass[i];
        for (int k = start[i]; k < start[i + 1]; ++k) {
          const int j = nbr[k];
          const int c = img[k];
          const Vec3 d = xi - pos[j] - shift[c];
          const double r2 = norm2(d);
          const double rs = ri + rad[j];
          contact::ContactHistory& hk = hist[k];
          if (r2 >= rs * rs) {
            if (hk.t_start >= 0) {
              // contact ended within this step: interpolate the moment the gap opened
              const double r = std::sqrt(r2);
              Vec3 vj = vel[j];
              vj.x += vshift[c];
              const double vsep = dot(vi - vj, d) / r;
              const double back = vsep > 0 ? std::min((r - rs) / vsep, dt) : 0.0;
              const double m_eff = mi * mass[j] / (mi + mass[j]);
              a.ratio_sum += (now - back - hk.t_start) / collision_time(m_eff, hk.v_impact);
              ++a.events;
              hk = contact::ContactHistory{};
            }
            continue;
          }
          const double r = std::sqrt(r2);
          const double delta = rs - r;
          const Vec3 nrm = (1.0 / r) * d;
          Vec3 vj = vel[j];
          vj.x += vshift[c];
          const Vec3 vrel = vi - vj - cross(ri * wi + rad[j] * omg[j], nrm);
          const double sqrt_mk =
              uniform ? sqrt_mk_uniform : std::sqrt(model.normal.k * mi * mass[j] / (mi + mass[j]));
          const bool first = hk.t_start < 0;
          if (first) {
            const double approach = std::max(-dot(vrel, nrm), 1e-12);
            hk.t_start = now - std::min(delta / approach, dt);
            hk.v_impact = approach;
            hk.xi = Vec3{};
          }
          const double dvn = 0.5 * dt * dot(acc[i] - acc[j], nrm);
          const contact::PairForce pf =
              model.evaluate(delta, nrm, vrel, sqrt_mk, dt, hk, first, dvn);
          F[i] += pf.force;
          F[j] -= pf.force;
          if (control) {
            a.virial_yy += d.y * pf.force.y;
            // affine (Born) stiffness against uniaxial strain in y, k' d_y^4 / r^2, of the
            // contacts that outlive the control's response time: a collision's stiffness is
            // gone before the control acts, so a gas resists only with its ~3 tau_yy
            if (now - hk.t_start > set.stress.relax_time) {
              const double dy2 = d.y * d.y;
              a.stiffness_yy += pf.k_tangent * dy2 * dy2 / r2;
            }
          }
          const Vec3 nxf = cross(nrm, pf.ft);
          T[i] -= ri * nxf;
          T[j] -= rad[j] * nxf;
          if constexpr (Model::has_rolling) {
            const double r_eff = ri * rad[j] / (ri + rad[j]);
            const double inertia_rate = 1.0 / ((inv_inertia[i] + inv_inertia[j]) * dt);
            const Vec3 m = model.rolling.torque(wi - omg[j], nrm, pf.fn_load, r_eff, inertia_rate);
            T[i] += m;
            T[j] -= m;
          }
          if constexpr (Measure) {
            const double da[3] = {d.x, d.y, d.z};
            const double fb[3] = {pf.force.x, pf.force.y, pf.force.z};
            for (int u = 0; u < 3; ++u)
              for (int v = 0; v < 3; ++v) a.virial[u * 3 + v] += da[u] * fb[v];
            ++a.contacts;
            if (pf.sliding) ++a.sliding;
            a.overlap_sum += delta;
            a.load_sum += pf.fn_load;
            a.overlap_max = std::max(a.overlap_max, delta);
            a.elastic += model.elastic_energy(delta);
          }
        }
      }
      acc_[t] = a;
      if (nt > 1) {
#pragma omp barrier
#pragma omp for schedule(static)
        for (int i = 0; i < n; ++i) {
          Vec3 fs{}, ts{};
          for (int q = 0; q < nt; ++q) {
            fs += buffers_[q].force[i];
            ts += buffers_[q].torque[i];
          }
          p.force[i] = fs;
          p.torque[i] = ts;
        }
      }
    }
    for (int t = 0; t < nt; ++t) {
      contact_ratio_sum_ += acc_[t].ratio_sum;
      contact_events_ += acc_[t].events;
    }
  }

  // First-order feedback on ln L_y: d ln L_y/dt = (tau_yy - tau0) / (K t_r). K estimates the
  // packing's resistance to uniaxial compression (affine stiffness of enduring contacts plus ~3
  // tau0 for the kinetic/collisional part), so the stress error relaxes in about t_r whatever the
  // stiffness: no oscillation (first order) and no crawling (gain scaled by K). t_r (run_impl.hpp)
  // is 50 T_bc, cut to 0.2/gamma but not below 10 T_bc for soft particles, where 50 T_bc would be
  // several strain units and the mean stress of a run would carry the slow drift of L_y
  // (tau_yy/tau0 = 0.965 +- 0.013 at k* = 1e3). The rescaling is affine, so the whole cell feels
  // the change at once and no wave transit limits the response. The mean of tau_yy equals tau0 only
  // if the loop stays linear in steady state: zero mean of d ln L_y/dt is zero mean of (tau_yy -
  // tau0)/K. So (a) K is smoothed over the longer of 5 t_r and one strain unit (a gain that
  // fluctuated with the stress would weight its high and low excursions differently); it follows
  // sudden stiffening (K_now > 8 K_smooth) at once so the loop stays stable while the packing
  // forms; (b) the rate cap that keeps the start-up compaction gentle (max_rate) applies only until
  // tau_yy first reaches tau0. Kept in steady state it clipped the upward stress spikes of
  // collisions (the instantaneous stress is skewed) far more often than the downward ones: at t* =
  // 1e-5, k* = 1e6 it clipped 1.8% of the steps and biased tau_yy by +0.14% (3 s.e.). Afterwards
  // only a wide safety cap remains.
  void update_stress_control(double kin_yy) {
    const double vol = box.volume();
    double vir = 0, stiff = 0;
    for (const auto& a : acc_) vir += a.virial_yy, stiff += a.stiffness_yy;
    tau_yy_now = (vir + kin_yy) / vol;
    const double tau0 = set.stress.tau0;
    // kinetic/collisional part ~3 tau0 (the target, not the fluctuating stress: see above)
    const double k_now = stiff / vol + 3.0 * tau0;
    const double t_r = set.stress.relax_time;
    if (k_smooth_ <= 0) k_smooth_ = k_now;
    const double t_smooth = std::max(5.0 * t_r, 1.0 / std::abs(box.shear_rate));
    k_smooth_ += (k_now - k_smooth_) * std::min(1.0, set.dt / t_smooth);
    const double k_used = std::max(k_smooth_, 0.125 * k_now);
    const double error = tau_yy_now - tau0;
    if (!target_reached_) {
      if (error_sign_start_ == 0) error_sign_start_ = error < 0 ? -1 : 1;
      target_reached_ = error * error_sign_start_ <= 0;
    }
    const double cap = (target_reached_ ? set.stress.max_rate_held : set.stress.max_rate) *
                       std::abs(box.shear_rate);
    dilation_rate = std::clamp(error / (k_used * t_r), -cap, cap);
  }

  void fill_sample(Sample& s) {
    const int n = static_cast<int>(p.size());
    const double inv_v = 1.0 / box.volume();
    s = Sample{};
    s.time = time;
    Accumulators tot{};
    for (const auto& a : acc_) {
      for (int u = 0; u < 9; ++u) tot.virial[u] += a.virial[u];
      tot.contacts += a.contacts;
      tot.sliding += a.sliding;
      tot.overlap_sum += a.overlap_sum;
      tot.load_sum += a.load_sum;
      tot.overlap_max = std::max(tot.overlap_max, a.overlap_max);
      tot.elastic += a.elastic;
    }
    for (int u = 0; u < 9; ++u) s.pressure_contact[u] = tot.virial[u] * inv_v;
    Tensor3 kin{};
    double mc2 = 0, msum = 0, ke = 0, re = 0;
    for (int i = 0; i < n; ++i) {
      const double m = p.mass[i];
      const Vec3 v = p.vel[i];
      const double c[3] = {v.x - box.mean_flow_x(p.pos[i].y), v.y, v.z};
      for (int u = 0; u < 3; ++u)
        for (int w = 0; w < 3; ++w) kin[u * 3 + w] += m * c[u] * c[w];
      mc2 += m * (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
      msum += m;
      ke += 0.5 * m * norm2(v);
      re += 0.5 * norm2(p.omega[i]) / p.inv_inertia[i];
    }
    for (int u = 0; u < 9; ++u) s.pressure_streaming[u] = kin[u] * inv_v;
    s.contacts = tot.contacts;
    s.coordination = 2.0 * tot.contacts / n;
    // overlaps reported relative to the mean diameter (= 1 in simulation units)
    s.overlap_mean = tot.contacts ? tot.overlap_sum / tot.contacts : 0.0;
    s.overlap_max = tot.overlap_max;
    s.contact_force_mean = tot.contacts ? tot.load_sum / tot.contacts : 0.0;
    s.sliding_fraction = tot.contacts ? double(tot.sliding) / tot.contacts : 0.0;
    s.granular_temperature = mc2 / (3.0 * msum);
    s.kinetic_energy = ke;
    s.rotational_energy = re;
    s.elastic_energy = tot.elastic;
    s.nu = solid_volume_ * inv_v;
    s.box_ly = box.ly;
    s.contact_time_ratio_sum = contact_ratio_sum_;
    s.contact_events = contact_events_;
    contact_ratio_sum_ = 0;
    contact_events_ = 0;
  }
};

}  // namespace regimemap::engine
