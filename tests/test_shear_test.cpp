// The shear-cell protocol (engine/shear_test.hpp; Schulze, "Powders and Bulk Solids", 2008,
// ch. 3; ASTM D6773): preshear at sigma_p to steady flow, lower the load to sigma_S with the
// shear stopped, shear to failure; the peak tau_y against sigma_S is the yield locus. Small
// cells (N = 200) at t* = 1e-2, I ~ 0.02, so each test stays under a minute; label calibration.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "calibrate/simulated_yield_locus.hpp"
#include "engine/shear_test.hpp"

using namespace regimemap;
using engine::FailurePoint;
using engine::ShearTestParams;

namespace {

ShearTestParams small_test(double mu, std::vector<double> ratios) {
  ShearTestParams t;
  engine::RunParams& p = t.preshear;
  p.mode = engine::Mode::stress;
  p.tstar = 1e-2;
  p.kstar = 2.5e5;  // I = 1 / sqrt(k* t*) = 0.02
  p.mu = mu;
  p.eps = 0.7;
  p.particles = 200;
  p.polydispersity = 0.2;
  p.block_strain = 0.5;
  p.min_blocks = 5;
  p.target_se = 0.05;
  p.target_se_nu = 2e-3;
  p.max_strain = 25;
  p.threads = 1;
  t.load_ratios = std::move(ratios);
  t.pause_strain = 1.0;
  t.failure_strain = 2.0;
  t.failure_block_strain = 0.15;
  return t;
}

void print(const engine::ShearTestResult& r) {
  std::printf(
      "preshear: %s, strain %.1f, tau_p %.5g, sigma_p %.5g (applied %.5g), nu %.4f, %.1f s\n",
      r.preshear.status.c_str(), r.preshear.strain, r.preshear.stress.xy, r.preshear.stress.yy,
      r.sigma_p, r.preshear.nu, r.preshear.wall_seconds);
  for (const FailurePoint& f : r.points)
    std::printf(
        "  sigma_S/sigma_p %.2f: paused sigma %.5g tau %.5g | tau_y %.5g at %.2f (%s) | "
        "steady tau %.5g +- %.2g sigma %.5g from %.2f, %s\n",
        f.load_ratio, f.paused_sigma, f.paused_tau, f.tau_y, f.strain_at_peak,
        f.peak ? "peak" : "no peak", f.tau_steady, f.tau_steady_se, f.sigma_steady,
        f.steady_start_strain, f.status.c_str());
}

}  // namespace

// The tester lowers the load before shearing: at the pause's end and in stage 2's steady flow
// the measured sigma_yy is the new applied sigma_S.
TEST(ShearTest, StageTwoReachesItsAppliedStress) {
  const engine::ShearTestResult r = engine::run_shear_test(small_test(0.5, {0.4}));
  print(r);
  ASSERT_TRUE(r.ok) << r.reason;
  const FailurePoint& f = r.points.at(0);
  EXPECT_NEAR(f.paused_sigma / f.sigma_s, 1.0, 0.02);
  // (the stage's steady window still carries the recompaction after the peak's dilation: 4% low
  // at N = 200 over 2 strain)
  EXPECT_NEAR(f.sigma_steady / f.sigma_s, 1.0, 0.06);
  // at the peak the sample dilates faster than the cell follows: sigma_yy overshoots (17% here)
  EXPECT_NEAR(f.sigma_at_peak / f.sigma_s, 1.0, 0.25);
  // and stage 1 held sigma_p
  EXPECT_NEAR(r.preshear.stress.yy / r.sigma_p, 1.0, 0.03);
}

// The point of failure lies on or above the steady flow at the same load (the preconsolidated
// sample is at least as strong), and the locus rises with the load.
TEST(ShearTest, YieldStressIsAtLeastSteadyAndRisesWithLoad) {
  const engine::ShearTestResult r = engine::run_shear_test(small_test(0.5, {0.3, 0.6, 0.9}));
  print(r);
  ASSERT_TRUE(r.ok) << r.reason;
  for (const FailurePoint& f : r.points) EXPECT_GE(f.tau_y, f.tau_steady) << f.load_ratio;
  for (std::size_t i = 1; i < r.points.size(); ++i)
    EXPECT_GT(r.points[i].tau_y, r.points[i - 1].tau_y) << r.points[i].load_ratio;
}

// Frictionless spheres flow at a much lower stress ratio (mu_eff ~ 0.1 against ~0.35 at
// mu = 0.5; da Cruz et al. 2005, PRE 72, 021309): their locus angle is lower.
TEST(ShearTest, FrictionlessLocusAngleIsLower) {
  calibrate::SimulatedYieldLocusRequest rq;
  rq.replicas = 2;  // (errors per point: a frictionless locus's intercept is 0 within them)
  rq.test = small_test(0.0, {0.3, 0.8});
  rq.test.pause_strain = 0.5;
  rq.test.failure_strain = 1.2;
  const calibrate::SimulatedYieldLocus smooth = calibrate::simulate_yield_locus(rq);
  rq.test.preshear.mu = 0.5;
  const calibrate::SimulatedYieldLocus rough = calibrate::simulate_yield_locus(rq);
  ASSERT_TRUE(smooth.ok && rough.ok) << smooth.reason << rough.reason;
  ASSERT_TRUE(smooth.locus && rough.locus) << smooth.locus_error << rough.locus_error;
  const double a0 = smooth.locus->phi_lin_deg, a1 = rough.locus->phi_lin_deg;
  const double se = std::hypot(smooth.locus->phi_lin_se_deg, rough.locus->phi_lin_se_deg);
  std::printf("phi_lin: mu 0 %.2f +- %.2f deg, mu 0.5 %.2f +- %.2f deg\n", a0,
              smooth.locus->phi_lin_se_deg, a1, rough.locus->phi_lin_se_deg);
  EXPECT_LT(a0 + 3.0 * se, a1);
}

// A constant pull-off force gives the locus an intercept, tau_c > 0 beyond 3 of its s.e.; a
// dry sample's tau_c is 0 within 3 s.e. (3 packings each, the replica errors weight the fit;
// two tests so each stays under a minute).
static calibrate::SimulatedYieldLocus cohesion_locus(double cohesion_force) {
  calibrate::SimulatedYieldLocusRequest rq;
  rq.replicas = 3;
  rq.test = small_test(0.5, {0.3, 0.7});
  rq.test.pause_strain = 0.5;
  rq.test.failure_strain = 1.2;
  if (cohesion_force > 0) {
    rq.test.preshear.cohesion = "constant";
    rq.test.preshear.set_coefficient("cohesion_force", cohesion_force);
  }
  const calibrate::SimulatedYieldLocus y = calibrate::simulate_yield_locus(rq);
  if (y.locus)
    std::printf("F_c/(k_n d) %g: tau_c / sigma_p %.4f +- %.4f, phi_lin %.2f +- %.2f deg\n",
                cohesion_force, y.locus->tau_c / y.sigma_p, y.locus->tau_c_se / y.sigma_p,
                y.locus->phi_lin_deg, y.locus->phi_lin_se_deg);
  return y;
}

TEST(ShearTest, CohesiveSampleHasCohesion) {
  const calibrate::SimulatedYieldLocus wet = cohesion_locus(2e-3);  // ~0.3 sigma_p of pull
  ASSERT_TRUE(wet.ok) << wet.reason;
  ASSERT_TRUE(wet.locus) << wet.locus_error;
  EXPECT_GT(wet.locus->tau_c, 3.0 * wet.locus->tau_c_se);
}

TEST(ShearTest, DrySampleHasNoCohesion) {
  const calibrate::SimulatedYieldLocus dry = cohesion_locus(0);
  ASSERT_TRUE(dry.ok) << dry.reason;
  ASSERT_TRUE(dry.locus) << dry.locus_error;
  EXPECT_GT(dry.locus->tau_c_se, 0);
  EXPECT_LT(std::abs(dry.locus->tau_c), 3.0 * dry.locus->tau_c_se);
}

// The peak rule on made-up traces: a rise to a peak that falls to a plateau is a peak; a
// monotone rise to the plateau is not (tau_y is then the plateau, said so); a later
// excursion of the steady flow is not the peak.
TEST(ShearTestPeakRule, PeakAndNoPeak) {
  FailurePoint f;
  for (int i = 1; i <= 200; ++i) {
    const double g = 0.01 * i;
    f.strain.push_back(g);
    f.tau.push_back(1.0 + 0.5 * std::exp(-std::pow((g - 0.2) / 0.05, 2)) +
                    0.01 * std::sin(37.0 * i));
  }
  f.steady_start_strain = 0.6;
  f.tau_steady = 1.0;
  f.tau_steady_se = 0.01;
  engine::find_peak(f, 0.05, 0.3);
  EXPECT_TRUE(f.peak);
  EXPECT_NEAR(f.strain_at_peak, 0.2, 0.03);
  EXPECT_GT(f.tau_y, 1.3);
  FailurePoint late = f;
  for (std::size_t i = 0; i < late.tau.size(); ++i)
    if (late.strain[i] > 1.2 && late.strain[i] < 1.3) late.tau[i] += 1.0;
  engine::find_peak(late, 0.05, 0.3);
  EXPECT_TRUE(late.peak);
  EXPECT_NEAR(late.strain_at_peak, 0.2, 0.03);
  FailurePoint g = f;
  for (std::size_t i = 0; i < g.tau.size(); ++i)
    g.tau[i] = 1.0 - std::exp(-g.strain[i] / 0.05) + 0.01 * std::sin(37.0 * double(i + 1));
  engine::find_peak(g, 0.05, 0.3);
  EXPECT_FALSE(g.peak);
  EXPECT_DOUBLE_EQ(g.tau_y, g.tau_steady);  // the plateau
}

namespace {

// A stage's trace: tau = 1 + bump (a peak of height `peak` at 0.1 strain) + white noise of
// sd `noise` per 0.01-strain sample, from its own generator (Box-Muller on mt19937's words:
// the same numbers under every standard library).
FailurePoint noisy_trace(double peak, double noise, unsigned seed) {
  std::mt19937 gen(seed);
  auto uniform = [&] { return (double(gen()) + 0.5) / 4294967296.0; };
  FailurePoint f;
  for (int i = 1; i <= 200; ++i) {
    const double g = 0.01 * i;
    const double z = std::sqrt(-2 * std::log(uniform())) * std::cos(2 * M_PI * uniform());
    f.strain.push_back(g);
    f.tau.push_back(1.0 + peak * std::exp(-std::pow((g - 0.1) / 0.04, 2)) + noise * z);
  }
  f.steady_start_strain = 0.4;
  f.tau_steady = 1.0;
  f.tau_steady_se = 0.02;
  return f;
}

}  // namespace

// A small cell of stiff beads: tau_xy fluctuates by 0.4 of its mean in 0.05-strain windows
// and has no peak (calibrate/measurements/yield_point_scatter/). The largest excursion of that
// noise is not a yield point: over 20 packings (seeds) none is called a peak and tau_y is the
// plateau within 0.03; a real peak of twice the plateau in the same noise is found at its strain.
TEST(ShearTestPeakRule, NoiseIsNotAPeak) {
  int noise_peaks = 0, noise_weighted = 0, found = 0;
  double noise_bias = 0;
  double sd_sum = 0, stage_max_sum = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    FailurePoint f = noisy_trace(0.0, 0.8, seed);
    engine::find_peak(f, 0.05, 0.3);
    noise_peaks += f.peak;
    noise_weighted += f.peak_weight > 0;
    noise_bias += (f.tau_y - 1.0) / 20;
    sd_sum += f.smoothed_sd;
    stage_max_sum += *std::max_element(f.tau_smoothed.begin(), f.tau_smoothed.end());
    EXPECT_DOUBLE_EQ(f.tau_y, 1.0 + f.peak_weight * (f.tau_peak_search_max - 1.0));
    FailurePoint p = noisy_trace(2.0, 0.8, seed);
    engine::find_peak(p, 0.05, 0.3);
    if (p.peak && std::abs(p.strain_at_peak - 0.1) < 0.05) ++found;
  }
  // smoothed over 7 samples the noise's sd is 0.8 / sqrt 7 = 0.30; its largest excursion over
  // the stage (the old rule's tau_y) lies far above the plateau
  EXPECT_NEAR(sd_sum / 20, 0.30, 0.04);
  EXPECT_GT(stage_max_sum / 20, 1.6);
  EXPECT_EQ(noise_peaks, 0);
  // the ramp below the old bar lets noise in rarely and by little: 2 of these 20 traces get
  // a weight above 0, and tau_y's mean lies 0.007 above the plateau (0.02 sd of the smoothed
  // noise; the stage's largest excursion lies 0.6 above it)
  EXPECT_LE(noise_weighted, 4);
  EXPECT_LT(noise_bias, 0.03);
  EXPECT_GE(found, 18);
}

// The yield point moves continuously from the plateau to the peak as the peak grows out of the
// noise: a bump raised from 0 to 3 plateaus in 0.01 steps in the same noise (one seed) moves
// tau_y monotonically, each step by at most 5 times the step's rise of the window's maximum
// (the smoothstep's steepest: 1/2 + 1 x 1.5 / 0.5 = 3.5), from tau_steady (weight 0 up to 0.75
// bars) to the maximum (weight 1 from 1.25 bars). The yes/no rule it replaced jumped by a whole bar
// at one bar while the maximum rose by 0.01.
TEST(ShearTestPeakRule, TheYieldPointIsContinuousInThePeaksHeight) {
  EXPECT_EQ(engine::peak_weight_of(0.5), 0.0);
  EXPECT_EQ(engine::peak_weight_of(0.75), 0.0);
  EXPECT_DOUBLE_EQ(engine::peak_weight_of(1.0), 0.5);
  EXPECT_EQ(engine::peak_weight_of(1.25), 1.0);
  EXPECT_EQ(engine::peak_weight_of(std::nan("")), 0.0);
  double last_tau_y = 0, last_max = 0, largest_step = 0, bar = 0;
  int plateaus = 0, peaks = 0, between = 0;
  for (int i = 0; i <= 300; ++i) {
    FailurePoint f = noisy_trace(0.01 * i, 0.8, 7);
    engine::find_peak(f, 0.05, 0.3);
    const double z = (f.tau_peak_search_max - f.tau_steady) / f.peak_threshold;
    bar = f.peak_threshold;
    if (z <= 0.75 || f.peak_weight == 0) {
      EXPECT_DOUBLE_EQ(f.tau_y, f.tau_steady);
      ++plateaus;
    } else if (z >= 1.25) {
      EXPECT_EQ(f.peak_weight, 1.0);
      EXPECT_DOUBLE_EQ(f.tau_y, f.tau_peak_search_max);
      EXPECT_TRUE(f.peak);
      ++peaks;
    } else {
      EXPECT_GT(f.tau_y, f.tau_steady);
      EXPECT_LT(f.tau_y, f.tau_peak_search_max);
      EXPECT_EQ(f.peak, f.peak_weight >= 0.5);
      ++between;
    }
    if (i > 0) {
      EXPECT_GE(f.tau_y, last_tau_y - 1e-12) << "height " << 0.01 * i;
      largest_step =
          std::max(largest_step,
                   (f.tau_y - last_tau_y) - 5.0 * std::max(0.0, f.tau_peak_search_max - last_max));
    }
    last_tau_y = f.tau_y;
    last_max = f.tau_peak_search_max;
  }
  EXPECT_GT(plateaus, 10);
  EXPECT_GT(peaks, 10);
  EXPECT_GT(between, 10);
  EXPECT_LE(largest_step, 0.0) << "bar " << bar;
  EXPECT_GT(last_tau_y - 1.0, 1.5 * bar);
}
