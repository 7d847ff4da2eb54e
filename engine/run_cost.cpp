#include "engine/run_cost.hpp"

#include <cmath>
#include <cstdio>

#include "engine/restitution.hpp"

namespace regimemap::engine {

RunCost RunCostEstimator::operator()(const RunParams& p) {
  const double n = law_exponent(p);
  const auto at = std::make_pair(p.eps, n);
  auto it = duration_.find(at);
  if (it == duration_.end()) {
    if (duration_.size() >= 256) duration_.clear();  // bounded, whatever the requests ask
    const double alpha = damping_alpha_for_restitution(p.eps, n);
    it = duration_.emplace(at, dimensionless_collision(alpha, n).duration).first;
  }
  // as run_impl.hpp's start_up: the binary collision at the shear velocity gamma d between
  // the two lightest spheres (diameters uniform in 1 -+ polydispersity, density 1), gamma = 1
  const double gamma = 1.0, dmin = 1.0 - p.polydispersity;
  const double m_eff = 0.5 * (M_PI / 6.0) * dmin * dmin * dmin;
  const double tbc =
      it->second * std::pow(m_eff * std::pow(gamma * 1.0, 1.0 - n) / p.kstar, 1.0 / (n + 1.0));
  RunCost c;
  c.ns_per_particle_step = ns_;
  c.dt = p.dt_fraction * tbc;
  c.steps_per_strain = 1.0 / (gamma * c.dt);
  // a volume run grows its spheres from nu0 = min(nu, 0.25) over growth_strain; a stress run
  // starts at full size
  const bool grows = p.mode == Mode::volume && p.nu > 0.25;
  c.strain = (grows ? p.growth_strain : 0.0) + p.max_strain;
  c.steps = std::ceil(c.strain * c.steps_per_strain);
  c.particle_steps = c.steps * p.particles;
  c.cpu_hours = c.particle_steps * ns_ * 1e-9 / 3600.0;
  return c;
}

std::string cost_text(const RunCost& c) {
  char b[200];
  std::snprintf(b, sizeof b,
                "%.3g steps (%.3g per unit strain), %.3g particle-steps, %.3g "
                "CPU-hours (at %g ns per particle-step)",
                c.steps, c.steps_per_strain, c.particle_steps, c.cpu_hours, c.ns_per_particle_step);
  return b;
}

void check_step_count(const RunCost& c) {
  if (!(c.steps <= kMaxRunSteps) || !(c.steps_per_strain <= kMaxRunSteps)) {
    char b[300];
    std::snprintf(b, sizeof b,
                  "this run needs %.3g steps (time step %.3g, %.3g steps per unit strain); no run "
                  "may need more than %.0e: lower kstar (the rate-independent limit, "
                  "docs/REGIMES.md) or raise dt_fraction",
                  c.steps, c.dt, c.steps_per_strain, kMaxRunSteps);
    throw ParamError("cost", b);
  }
}

}  // namespace regimemap::engine
