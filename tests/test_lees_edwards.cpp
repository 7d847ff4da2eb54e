// Lees-Edwards boundaries: a pair touching across the sheared y boundary feels what the same
// pair feels inside the box; peculiar momentum is conserved; the mean velocity profile of
// steady shear is the imposed linear one.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/run.hpp"
#include "test_support.hpp"

using namespace regimemap::test;

TEST(LeesEdwards, PairAcrossBoundaryFeelsInteriorForce) {
  const contact::ContactSpec spec = spec_for("linear", 1e5, 0.7, 0.5);
  ShearBox box;
  box.lx = box.ly = box.lz = 8.0;
  box.tilt = 1.3;
  box.shear_rate = 1.0;
  // interior: j sits at x_i - r; boundary: the image of j across +y sits there instead
  const Vec3 r{-0.6, -0.75, -0.1};
  const Vec3 dv{-0.45, 0.05, -0.1};  // v_i - v_j(image)
  auto make = [&](double yi) {
    const Vec3 xi{0.3, yi, 0.0};
    const Vec3 vi{yi + 0.1, 0.05, 0.0};
    Vec3 xj = xi - r, vj = vi - dv;
    if (xj.y > 0.5 * box.ly) {  // real particle is one lattice vector b below its image
      xj -= box.image_shift(0, 1, 0);
      vj.x -= box.image_velocity_x(1);
    }
    Particles p = spheres({xi, xj}, {vi, vj});
    p.omega[0] = {0, 0, 2.0};
    return p;
  };
  contact::with_contact_model(spec, [&](const auto& model) {
    SimulationSettings set;
    set.dt = 1e-4;
    ShearSimulation in(model, make(0.2), box, set);
    ShearSimulation across(model, make(3.7), box, set);
    ASSERT_LT(across.p.pos[1].y, 0.0) << "partner really is on the other side";
    for (int s = 0; s <= 10; ++s) {  // while the pair still overlaps
      const Vec3 a = in.p.force[0], b = across.p.force[0];
      const double scale = std::sqrt(norm2(a));
      ASSERT_GT(scale, 1.0);
      EXPECT_NEAR(a.x, b.x, 1e-9 * scale) << "step " << s;
      EXPECT_NEAR(a.y, b.y, 1e-9 * scale);
      EXPECT_NEAR(a.z, b.z, 1e-9 * scale);
      EXPECT_NEAR(in.p.torque[0].z, across.p.torque[0].z, 1e-9 * scale);
      in.step();
      across.step();
    }
  });
}

TEST(LeesEdwards, MomentumConservedAndProfileLinear) {
  RunParams p;
  p.nu = 0.5;
  p.kstar = 1e5;
  p.particles = 500;
  p.max_strain = 8;
  p.target_se = 1e-6;  // run to the strain limit
  p.threads = 2;
  const int bins = 10;
  std::vector<double> sum(bins, 0.0), cnt(bins, 0.0);
  double worst_momentum = 0;
  RunHooks hooks;
  hooks.on_sample = [&](const Particles& ps, const ShearBox& box, const Sample& s) {
    Vec3 pc{};
    double scale = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      Vec3 c = ps.vel[i];
      c.x -= box.mean_flow_x(ps.pos[i].y);
      pc += ps.mass[i] * c;
      scale += ps.mass[i] * std::sqrt(norm2(c));
    }
    worst_momentum = std::max(worst_momentum, std::sqrt(norm2(pc)) / scale);
    if (s.strain < 2.0) return;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      // fold into the primary cell the way the Lees-Edwards images do
      double y = ps.pos[i].y, vx = ps.vel[i].x;
      const double m = std::floor(y / box.ly + 0.5);
      y -= m * box.ly;
      vx -= m * box.image_velocity_x(1);
      const int b = std::min(bins - 1, std::max(0, int((y / box.ly + 0.5) * bins)));
      sum[b] += vx;
      cnt[b] += 1;
    }
  };
  const RunResult r = run_point(p, hooks);
  ASSERT_NE(r.summary.status, "failed") << r.summary.reason;
  EXPECT_LT(worst_momentum, 1e-9) << "peculiar momentum must stay zero";
  // least squares of bin means against bin centres
  const double ly = r.summary.box_ly;
  double sy = 0, sv = 0, syy = 0, syv = 0, svv = 0;
  for (int b = 0; b < bins; ++b) {
    const double y = ((b + 0.5) / bins - 0.5) * ly, v = sum[b] / cnt[b];
    sy += y, sv += v, syy += y * y, syv += y * v, svv += v * v;
  }
  const double nb = bins;
  const double slope = (nb * syv - sy * sv) / (nb * syy - sy * sy);
  const double r2 = std::pow(nb * syv - sy * sv, 2) / ((nb * syy - sy * sy) * (nb * svv - sv * sv));
  EXPECT_GT(r2, 0.99);
  EXPECT_NEAR(slope, 1.0, 0.05) << "mean shear rate equals the imposed gamma";
}
