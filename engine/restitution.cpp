#include "engine/restitution.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace regimemap::engine {
namespace {

// Linear law: alpha = 2 zeta with eps = exp(-pi zeta / sqrt(1 - zeta^2)).
double linear_alpha(double eps) {
  const double l = std::log(eps);
  return 2.0 * (-l) / std::sqrt(M_PI * M_PI + l * l);
}

}  // namespace

DimensionlessCollision dimensionless_collision(double alpha, double n) {
  if (n == 1.0) {
    const double zeta = alpha / 2.0;
    if (zeta >= 1.0) return {0.0, INFINITY, 0.0};
    const double wd = std::sqrt(1.0 - zeta * zeta);
    const double t = M_PI / wd;
    // x(t) = exp(-zeta t) sin(wd t) / wd; its maximum where tan(wd t) = wd / zeta
    const double tm = std::atan2(wd, zeta) / wd;
    return {std::exp(-zeta * t), t, std::exp(-zeta * tm) * std::sin(wd * tm) / wd};
  }
  // The dashpot coefficient x^beta, beta = (n - 1)/2, is singular at x = 0 for n < 1 (and has
  // a singular derivative for any n != 1), which a fixed-step integrator from x = 0 cannot
  // handle. Its impulse is a total derivative, alpha x^beta x' = d/dt [alpha x^(beta+1)/(beta+1)],
  // so with w = x' + alpha x^(beta+1)/(beta+1) the collision is
  //   x' = w - alpha x^(beta+1)/(beta+1),  w' = -x^n,  x(0) = 0, w(0) = 1,
  // whose right-hand sides are finite and continuous for every n > 0 (beta + 1 > 1/2). At the
  // ends, x = 0, w is the velocity itself.
  const double b1 = 0.5 * (n + 1.0);  // beta + 1
  const double c = alpha / b1;
  auto velocity = [&](double x, double w) { return w - c * std::pow(x > 0 ? x : 0.0, b1); };
  auto accel = [&](double x) { return -std::pow(x > 0 ? x : 0.0, n); };
  // RK4 with a step small against the O(1) duration; the exit is located by cubic Hermite
  // interpolation between the last two steps.
  const double h = 5e-4;
  double x = 0, w = 1, t = 0, xmax = 0;
  for (int it = 0; it < 2000000; ++it) {
    const double k1x = velocity(x, w), k1w = accel(x);
    const double k2x = velocity(x + 0.5 * h * k1x, w + 0.5 * h * k1w),
                 k2w = accel(x + 0.5 * h * k1x);
    const double k3x = velocity(x + 0.5 * h * k2x, w + 0.5 * h * k2w),
                 k3w = accel(x + 0.5 * h * k2x);
    const double k4x = velocity(x + h * k3x, w + h * k3w), k4w = accel(x + h * k3x);
    const double xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
    const double wn = w + h / 6 * (k1w + 2 * k2w + 2 * k3w + k4w);
    if (xn <= 0 && t > 0) {
      // root of the Hermite cubic on [t, t+h] by bisection (x' at the far end taken at x = 0)
      const double v = velocity(x, w), vn = velocity(0.0, wn);
      double lo = 0, hi = 1;
      auto herm = [&](double s) {
        const double s2 = s * s, s3 = s2 * s;
        return (2 * s3 - 3 * s2 + 1) * x + (s3 - 2 * s2 + s) * h * v + (-2 * s3 + 3 * s2) * xn +
               (s3 - s2) * h * vn;
      };
      for (int b = 0; b < 60; ++b) {
        const double mid = 0.5 * (lo + hi);
        (herm(mid) > 0 ? lo : hi) = mid;
      }
      const double s = 0.5 * (lo + hi);
      const double wend = w + s * (wn - w);  // w' = -x^n is small near x = 0
      return {-wend, t + s * h, xmax};
    }
    x = xn;
    w = wn;
    t += h;
    if (x > xmax) xmax = x;
  }
  return {0.0, INFINITY, xmax};
}

double damping_alpha_for_restitution(double eps, double n) {
  if (!(eps > 0.0 && eps <= 1.0))
    throw std::invalid_argument("eps must be in (0, 1], got " + std::to_string(eps));
  if (!(n > 0.0)) throw std::invalid_argument("exponent must be > 0");
  if (eps == 1.0) return 0.0;
  if (n == 1.0) return linear_alpha(eps);
  // restitution falls monotonically with alpha: bracket, then bisect
  double lo = 0.0, hi = 1.0;
  while (dimensionless_collision(hi, n).restitution > eps) {
    lo = hi;
    hi *= 2.0;
    if (hi > 1e4) throw std::invalid_argument("restitution too small to reach");
  }
  for (int it = 0; it < 48; ++it) {
    const double mid = 0.5 * (lo + hi);
    (dimensionless_collision(mid, n).restitution > eps ? lo : hi) = mid;
    if (hi - lo < 1e-10 * hi) break;
  }
  return 0.5 * (lo + hi);
}

double binary_collision_time(double k, double n, double alpha, double m_eff, double v) {
  const double tau = std::pow(m_eff * std::pow(v, 1.0 - n) / k, 1.0 / (n + 1.0));
  return dimensionless_collision(alpha, n).duration * tau;
}

}  // namespace regimemap::engine
