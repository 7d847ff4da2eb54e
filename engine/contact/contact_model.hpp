// A contact model is six slots, each a small sub-model chosen by name (the composition of
// LAMMPS pair granular): normal x damping x tangential x friction x cohesion x rolling. The
// composition is a template, so the force loop is compiled once per combination with no
// per-contact virtual call and the "none" slots compile to nothing;
// engine/contact/registry.hpp turns run-time names into one of these types.
#pragma once
#include <cmath>
#include <vector>

#include "engine/contact/cohesion_none.hpp"
#include "engine/contact/history.hpp"
#include "engine/contact/normal_state.hpp"
#include "engine/contact/rolling_none.hpp"
#include "engine/contact/window_impulse.hpp"
#include "engine/vec3.hpp"

namespace regimemap::engine::contact {

// Per-contact memory kept across steps and neighbour-list rebuilds while the surfaces touch (the
// contact-lifetime fields of ContactModel::history()); bond-lifetime state lives in the
// neighbour list's bond block (history.hpp).
struct ContactHistory {
  Vec3 xi;              // tangential spring displacement (in the current tangent plane)
  double t_start = -1;  // contact start time (interpolated); < 0 when not in contact
  double v_impact = 0;  // normal approach speed at first touch (for t_c / T_bc)
};

struct PairForce {
  Vec3 force;             // total contact force on i (minus on j)
  Vec3 ft;                // its tangential part (for torques)
  double fn;              // total normal force (positive repulsive; adhesion makes it negative)
  double fn_load;         // repulsive load (elastic + dashpot): what friction and rolling act on
  bool sliding;           // Coulomb limit reached this step
  double k_normal_local;  // dF_n/d delta of the normal spring, n k_n delta^(n-1) (not tangential)
  bool window_step;       // the contact opens or closes within this step (see evaluate)
};

template <class Normal, class Damping, class Tangential, class Friction,
          class Cohesion = CohesionNone, class Rolling = RollingNone>
struct ContactModel {
  Normal normal;
  Damping damping;
  Tangential tangential;
  Friction friction;
  Cohesion cohesion{};
  Rolling rolling{};
  static constexpr bool has_rolling = Rolling::active;
  // Doubles of bond-lifetime state per listed pair (the cohesion slot's, history.hpp): 0, and no
  // bond pass in the force loop, for every model whose sub-models declare none.
  static constexpr int bond_width = [] {
    if constexpr (requires { Cohesion::bond_width; })
      return Cohesion::bond_width;
    else
      return 0;
  }();
  static constexpr bool has_bonds = bond_width > 0;

  // Every per-contact field the model keeps, as declared (history.hpp): the contact record's
  // (the tangential spring, which flips with the pair, and the contact's start time and impact
  // speed, the engine's contact bookkeeping), then the sub-models' own.
  static std::vector<HistoryField> history() {
    std::vector<HistoryField> h = {{"xi", 3, PairSwap::flips, Lifetime::contact},
                                   {"t_start", 1, PairSwap::keeps, Lifetime::contact},
                                   {"v_impact", 1, PairSwap::keeps, Lifetime::contact}};
    auto add = [&h](auto slot) {
      using M = decltype(slot);
      if constexpr (requires { M::history(); })
        for (const HistoryField& f : M::history()) h.push_back(f);
    };
    add(Normal{}), add(Damping{}), add(Tangential{}), add(Friction{}), add(Cohesion{});
    add(Rolling{});
    return h;
  }
  // How far beyond contact a pair can interact (a bond's reach): the neighbour list covers it.
  double bond_reach() const {
    if constexpr (has_bonds)
      return cohesion.reach();
    else
      return 0.0;
  }

  // The model the start-up grows particles with: no friction, adhesion or rolling resistance,
  // which would jam or cluster the packing before it reaches its target density.
  ContactModel for_growth() const {
    ContactModel m = *this;
    m.friction.mu = 0.0;
    m.cohesion.switch_off();
    m.rolling.switch_off();
    return m;
  }

  // delta > 0 overlap, n unit normal from j to i, vrel velocity of i's contact point relative
  // to j's (at the half step), sqrt_mk = sqrt(m_eff k_n) with m_eff the reduced mass; first_step
  // when the contact began within this step; dvn_half_step the normal velocity gained over the
  // coming half step, so the dashpot sees the velocity at the force's own time (its lag otherwise
  // costs O(dt) in eps).
  //
  // WithWindow = false leaves out the open/close-step weighting below (which needs pow) and so
  // vectorises over contacts; its result is exact unless PairForce::window_step is set, and the
  // force loop re-evaluates those (few) contacts with the full law.
  //
  // bridged: the pair's bond holds from before this step (has_bonds), so its pull goes on
  // across the surfaces' opening or closing and takes no window weighting.
  template <bool WithWindow = true>
  PairForce evaluate(double delta, Vec3 n, Vec3 vrel, double sqrt_mk, double dt, ContactHistory& h,
                     bool first_step, double dvn_half_step,
                     [[maybe_unused]] bool bridged = false) const {
    const double vn_half = dot(vrel, n);
    const double vn = vn_half + dvn_half_step;  // < 0 while approaching
    const NormalState ns = normal.evaluate(delta);
    const bool opens = first_step & (vn < 0);
    const bool closes = (vn > 0) & (delta < vn * dt);
    double fn_load = ns.f_elastic + damping.alpha * sqrt_mk * damping.scale(ns) * (-vn);
    // The step where the contact opens or closes: velocity Verlet treats a step's force as
    // acting over [t - dt/2, t + dt/2], where the force is not smooth in time (window_impulse.hpp).
    // There the step's force is the impulse of the pair's own normal motion over the part of that
    // window it is in contact, divided by dt: at dt = T_bc/50, eps = 0.3, this takes the worst
    // restitution error over touch phases from -2.7% (linear) and -4.1% (n = 0.8) to 0.3%.
    // window: the contact's share of it to first order in time, for the step function of
    // adhesion and for the (grazing) steps the integration does not cover.
    double window = -1;
    if constexpr (WithWindow) {
      const double speed = std::abs(vn);  // delta(t + s) = delta(t) - vn s about the force's time
      if (opens)
        window = std::min(delta / speed, dt) + 0.5 * dt;  // opened tau_in before t
      else if (closes)
        window = delta / speed + 0.5 * dt;  // closes tau_out after t
      bool integrated = false;
      if (closes & (h.v_impact < 0)) {
        fn_load = 0;  // a sliver of overlap left after a release already charged
        integrated = true;
      } else if ((opens | closes) & (damping.alpha > 0)) {
        const double c = damping.alpha * sqrt_mk;
        auto law = [&](double d, double u) {
          const NormalState st = normal.evaluate(d);
          return st.f_elastic + c * damping.scale(st) * u;
        };
        const WindowImpulse w = window_impulse(law, sqrt_mk * sqrt_mk / normal.k, damping.beta,
                                               delta, -vn_half, -vn, opens, dt);
        if (w.valid) {
          fn_load = w.mean_force;
          // (the sign of v_impact marks a release charged in advance; end_contact reads |v|)
          if (w.charged_to_release) h.v_impact = -std::abs(h.v_impact);
          integrated = true;
        }
      }
      if (!integrated && window > 0) {
        // A conservative contact (no dashpot) keeps Verlet's own step, which conserves a shadow
        // energy (the integrated impulse, not symplectic, lets an elastic gas gain 3e-4 of its
        // energy in 1e5 steps), with the weighting of the window to first order in time for
        // n <= 1, where the spring force has a kink; so do the steps the integration skips.
        // int_0^L (v s)^p ds / dt = v^p L^(p+1) / ((p+1) dt), with delta linear in time
        auto mean_power = [&](double p) {
          return p == 0.0 ? window / dt
                          : std::pow(speed, p) * std::pow(window, p + 1.0) / ((p + 1.0) * dt);
        };
        const double f_el =
            normal.exponent() <= 1.0 ? normal.k * mean_power(normal.exponent()) : ns.f_elastic;
        fn_load = f_el + damping.alpha * sqrt_mk * mean_power(damping.beta) * (-vn);
      }
    }
    // a contact that goes on after all (the pair approached again) loses the mark
    h.v_impact = (opens | closes) ? h.v_impact : std::abs(h.v_impact);
    double fn = fn_load;
    if constexpr (has_bonds)  // a step where the bridge forms; continuous where it holds
      fn -= cohesion.pull_off() * ((window > 0) & !bridged ? window / dt : 1.0);
    else if constexpr (Cohesion::active)  // a step function of delta: same window weighting
      fn -= cohesion.pull_off() * (window > 0 ? window / dt : 1.0);

    // Rotate the stored spring into the current tangent plane, keeping its length, so a
    // rolling pair does not turn tangential history into a spurious normal force. The normal
    // turns by a tiny angle per step, so the length correction sqrt(old2/new2) is taken to
    // second order, 1 + xn^2/(2 old2), saving a sqrt in the hot loop. (Written without
    // branches so the loop vectorises: with no spring, xi = 0 and both steps leave it 0.)
    Vec3 xi = h.xi;
    const double xn = dot(xi, n);
    const double old2 = norm2(xi);
    xi -= xn * n;
    xi = (1.0 + 0.5 * xn * xn / (old2 > 0.0 ? old2 : 1.0)) * xi;
    const Vec3 vt = vrel - vn_half * n;  // midpoint velocity: second-order spring increment
    double kt;                           // ft = -kt xi
    if constexpr (requires { Tangential::incremental; }) {
      // xi is F_t / k_ref (tangential_mindlin_rescale_force.hpp): it grows at the stiffness of
      // the moment and shrinks with it while the overlap falls (delta a step ago: delta + dt vn)
      const double k_ref = tangential.kappa * normal.k;
      const double delta_before = delta + dt * vn_half;
      const double ks_before =
          normal.evaluate(delta_before > delta ? delta_before : delta).k_secant;
      xi = (ks_before > 0.0 ? ns.k_secant / ks_before : 1.0) * xi;
      xi += (tangential.stiffness(ns) / k_ref) * dt * vt;
      kt = k_ref;
    } else {
      xi += dt * vt;
      kt = tangential.stiffness(ns);
    }
    Vec3 ft = (-kt) * xi;
    const double limit = friction.limit(fn_load, ns);
    const double ft2 = norm2(ft);
    // slider: cap the force and shorten the spring to match it (ft = -kt xi, so both scale)
    const bool sliding = ft2 > limit * limit;
    const double cap = limit / std::sqrt(ft2 > 0.0 ? ft2 : 1.0);
    const double shorten = sliding ? cap : 1.0;
    ft = shorten * ft;
    xi = shorten * xi;
    h.xi = xi;
    return {fn * n + ft,         ft, fn, fn_load, sliding, normal.exponent() * ns.k_secant,
            bool(opens | closes)};
  }

  // The torques of a contact about the two centres, from its force (evaluate) and the pair's
  // geometry: the tangential force's couple over the lever arms r - arm_share delta
  // (RunParams::torque_arm), and the rolling resistance (on i; minus on j; zero without it or
  // at a zero coefficient, `rolls` false). w_rel = omega_i - omega_j; inv_inertia_sum = 1/I_i
  // + 1/I_j. The force loop applies them in a fixed order (T_i -= arm_i, T_i += rolling;
  // T_j -= arm_j, T_j -= rolling), the order its sums have always had.
  struct Torques {
    Vec3 arm_i, arm_j, rolling;
  };
  Torques torques(const PairForce& pf, Vec3 n, double ri, double rj, double delta, double arm_share,
                  [[maybe_unused]] Vec3 w_rel, [[maybe_unused]] double inv_inertia_sum,
                  [[maybe_unused]] double dt, [[maybe_unused]] bool rolls) const {
    const Vec3 nxf = cross(n, pf.ft);
    const double arm_cut = arm_share * delta;
    Torques t{(ri - arm_cut) * nxf, (rj - arm_cut) * nxf, {}};
    if constexpr (has_rolling)
      if (rolls) {
        const double r_eff = ri * rj / (ri + rj);
        const double inertia_rate = 1.0 / (inv_inertia_sum * dt);
        t.rolling = rolling.torque(w_rel, n, pf.fn_load, r_eff, inertia_rate);
      }
    return t;
  }

  double elastic_energy(double delta) const { return normal.energy(delta); }
};

}  // namespace regimemap::engine::contact
