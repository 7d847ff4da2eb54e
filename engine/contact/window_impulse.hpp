// The normal impulse of a contact over the step in which it opens or closes.
//
// Velocity Verlet treats a step's force as constant over [t - dt/2, t + dt/2]. In the step where a
// contact opens or closes the normal force is far from constant there: the dashpot force jumps
// (n = 1) or rises like delta^((n-1)/2), singular for n < 1, and a strong dashpot slows the pair
// noticeably within the step (5% of the impact speed per step at eps = 0.3, dt = T_bc/50). So
// in those steps the pair's own normal motion is integrated with the full law over the part of
// the window it is in contact (plus the overhang no other step covers), with the reduced mass,
// and the step's force is that impulse divided by dt.
//
// Both ends where delta -> 0 are integrated in a variable that makes the integrand smooth there:
// time s - s_touch = L sigma^q at the touch, overlap delta = delta_t r^q at the release, with
// q >= 2 / (1 + beta) and beta the damping coefficient's overlap exponent, so that
// delta^beta d(delta) and delta^beta ds vanish smoothly at sigma = 0 or r = 0.
#pragma once
#include <algorithm>
#include <cmath>

namespace regimemap::engine::contact {

struct WindowImpulse {
  double mean_force;  // impulse / dt, repulsive positive
  bool valid;         // false: the pair's motion left the cases integrated here (caller
                      // falls back)
  bool charged_to_release = false;  // includes the impulse up to the release, though the next
                                    // step will still see a sliver of overlap: charge it nothing
};

// force(delta, u): the repulsive normal force at overlap delta > 0 and approach rate
// u = d(delta)/dt. u_half: approach rate over the drift that led to t, before this step's kick
// (at the opening step, the free flight that opened the contact); u_now: approach rate at the
// force's time t (closing: u_now < 0). beta: the overlap exponent of the dashpot coefficient.
template <class Force>
WindowImpulse window_impulse(const Force& force, double m_eff, double beta, double delta_t,
                             double u_half, double u_now, bool opens, double dt) {
  constexpr int steps = 4;  // RK4 steps per piece: the integrands are smooth in the new variables
  // q >= 2 / (1 + beta) makes delta^beta ds and delta^beta d(delta) vanish smoothly at 0; an
  // integer q keeps pow out of the nodes: 2 for beta >= 0, 4 for beta in (-1/2, 0)
  const int q = beta >= 0 ? 2 : 4;
  auto power_q = [q](double x) { return q == 2 ? x * x : (x * x) * (x * x); };
  auto power_q1 = [q](double x) { return q == 2 ? x : x * x * x; };  // x^(q-1)
  const double inv_m = 1.0 / m_eff;
  struct State {
    double a, b;
  };
  auto rk4 = [](State y, double x0, double x1, auto&& rhs) {
    const double h = (x1 - x0) / steps;
    for (int i = 0; i < steps; ++i) {
      const double x = x0 + i * h;
      const State k1 = rhs(x, y);
      const State k2 = rhs(x + 0.5 * h, {y.a + 0.5 * h * k1.a, y.b + 0.5 * h * k1.b});
      const State k3 = rhs(x + 0.5 * h, {y.a + 0.5 * h * k2.a, y.b + 0.5 * h * k2.b});
      const State k4 = rhs(x + h, {y.a + h * k3.a, y.b + h * k3.b});
      y.a += h / 6.0 * (k1.a + 2 * k2.a + 2 * k3.a + k4.a);
      y.b += h / 6.0 * (k1.b + 2 * k2.b + 2 * k3.b + k4.b);
    }
    return y;
  };
  if (opens) {
    // touch at s0 = -tau_in (free flight), to the window's end dt/2. State: a = delta minus
    // the free flight's u_touch (s - s0) (small, keeps delta > 0 at every stage), b = u.
    const double u_touch = u_half;
    if (!(u_touch > 0)) return {0, false};
    const double tau_in = std::min(delta_t / u_touch, dt);
    const double length = tau_in + 0.5 * dt;
    const State end = rk4(State{0.0, u_touch}, 0.0, 1.0, [&](double sigma, State y) -> State {
      const double ds = q * length * power_q1(sigma);  // ds / d sigma
      const double delta = u_touch * length * power_q(sigma) + y.a;
      const double f = delta > 0 ? force(delta, y.b) : 0.0;
      return {ds * (y.b - u_touch), -ds * f * inv_m};
    });
    if (!(u_touch * length + end.a > 0)) return {0, false};  // released again within the step
    return {m_eff * (u_touch - end.b) / dt, true};
  }
  // release: back from t to the window's start -dt/2 (delta grows that way: smooth), then
  // forward from delta_t to delta = 0 in r (a = u, b = time since t), while the pair separates
  if (!(u_now < 0)) return {0, false};
  auto in_time = [&](double, State y) -> State {
    return {y.b, y.a > 0 ? -force(y.a, y.b) * inv_m : 0.0};
  };
  const State start = rk4(State{delta_t, u_now}, 0.0, -0.5 * dt, in_time);
  auto to_half = [&](bool& valid) {  // the window's second half, in time (only when needed)
    const State half = rk4(State{delta_t, u_now}, 0.0, 0.5 * dt, in_time);
    valid = half.a > 0;
    return m_eff * (start.b - half.b) / dt;
  };
  bool half_valid = false;
  bool separating = true;
  const State release = rk4(State{u_now, 0.0}, 1.0, 0.0, [&](double r, State y) -> State {
    const double dd = delta_t * q * power_q1(r);  // d delta / dr
    const double delta = delta_t * power_q(r);
    if (!(y.a < 0)) {
      separating = false;
      return {0, 0};
    }
    return {-(delta > 0 ? force(delta, y.a) : 0.0) * inv_m * dd / y.a, dd / y.a};
  });
  if (!separating || !(release.b > 0)) {
    const double f = to_half(half_valid);
    return {f, half_valid};
  }
  // The overhang past dt/2 belongs to this step if the next step will not see the contact. Its
  // overlap is delta_t + dt (u_half - dt F / m) (u_half: the velocity before this step's kick),
  // and Verlet's positions lag the true release by O(dt^2 F / m): the force up to the release
  // can leave a sliver of overlap at the next step, though the pair has parted. Then charge
  // the impulse up to the release here and tell the caller, so the sliver is charged nothing.
  const double to_release = m_eff * (start.b - release.a) / dt;
  const double releasing = m_eff * (delta_t + dt * u_half) / (dt * dt);  // next overlap 0
  if (to_release >= releasing) return {to_release, true};
  if (release.b > 0.5 * dt) {
    const double f = to_half(half_valid);
    if (half_valid && f < releasing) return {f, true};  // the next step takes the rest
  }
  return {to_release, true, true};
}

}  // namespace regimemap::engine::contact
