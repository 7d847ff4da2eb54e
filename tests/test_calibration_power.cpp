// The calibration's power (issue 21), label "long": 12 rows (nu 0.50-0.62 x 3 shear rates,
// dense rows near jamming), data made at N = 500 and another seed with 4% noise, calibrated at
// N = 250 with every candidate and the run budget of 300. Small effects must be seen (a hidden
// load-dependent friction of alpha = 0.85, cohesion at a quarter of the default suite's), and
// nothing must be seen where there is nothing, or something else (a size distribution declared
// monodisperse must name polydispersity or flag an unexplained residual, never another effect,
// where it moves the stresses more than the design resolves; see below).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "calibrate/calibration.hpp"
#include "calibrate/synthetic.hpp"
#include "test_support.hpp"

using namespace regimemap;
using nlohmann::json;

namespace {

engine::Material material(double polydispersity) {
  return test::soft_test_material(polydispersity);
}

calibrate::Dataset make_data(const std::string& hidden, double value, double declared_poly = 0.1,
                             double true_mu = -1, int packings = 1) {
  calibrate::SyntheticSpec s;
  s.declared = material(declared_poly);
  s.hidden = hidden;
  s.hidden_value = value;
  s.true_mu = true_mu;
  s.friction_fref = 2e-3;
  for (double g : {10.0, 20.0, 40.0})
    for (double nu : {0.50, 0.56, 0.60, 0.63})
      s.conditions.push_back({engine::Mode::volume, nu, 0, g});
  s.noise = 0.04;
  s.particles = 500;  // larger than the calibration's N, another seed
  s.max_strain = 20;
  s.target_se = 0.03;
  s.seed = 91;
  s.packings = packings;
  batch::BatchOptions bo;
  bo.cache_dir = REGIMEMAP_TEST_CACHE;
  bo.jobs = 2;
  return calibrate::synthesize(s, bo);
}

json calibrate_all(const calibrate::Dataset& d, const std::string& name) {
  calibrate::CalibrationOptions o;
  o.particles = 250;
  o.seed = 1;
  o.max_strain = 20;
  o.target_se = 0.04;
  o.jobs = 2;
  o.cache_dir = REGIMEMAP_TEST_CACHE;
  o.candidates = {"load_dependent_friction", "cohesion", "rolling_resistance", "polydispersity"};
  const json rep = calibrate::run_calibration(d, o);
  calibrate::write_report(rep, std::string(REGIMEMAP_TEST_ARTIFACTS) + "/" + name);
  std::printf(
      "%s: effect %s, %d runs (budget %d), chi2/dof after %.2f, power %.1f%%\n", name.c_str(),
      rep["effect"].is_null() ? "none" : rep["effect"].get<std::string>().c_str(),
      rep["runs"].get<int>(), rep["run_budget"].get<int>(), rep["chi2_per_dof_after"].get<double>(),
      rep["power"]["uniform_tau_xy_change_pct"].get<double>());
  for (const json& r : rep["replicate"]["rows"])
    std::printf("  line %d N %d packings %d kappa tau_xy %.2f (sim error %.3f)\n",
                r["line"].get<int>(), r["particles"].get<int>(), r.value("packings", 0),
                r["tau_xy"]["kappa"].get<double>(), r["tau_xy"]["sim_rel_sd"].get<double>());
  for (const json& c : rep["candidates"])
    std::printf("  %-24s dQAICc %7.1f  %s\n", c["name"].get<std::string>().c_str(),
                c["delta_aicc"].is_number() ? c["delta_aicc"].get<double>() : NAN,
                c["decided_by"].get<std::string>().c_str());
  EXPECT_LE(rep["runs"].get<int>(), 200) << "12 rows, 4 candidates (issue 32: <= 200)";
  // every kept row's stated noise below the bound
  for (const json& r : rep["replicate"]["rows"])
    if (!r.value("set_aside", false)) {
      EXPECT_LT(r["stated_noise"].get<double>(), 0.1) << r.dump();
    }
  return rep;
}

}  // namespace

TEST(CalibrationPower, WeakLoadDependentFrictionIsAdoptedAndAlphaRecovered) {
  const json rep = calibrate_all(make_data("load_dependent_friction", 0.85), "power_friction");
  ASSERT_TRUE(rep["effect"].is_string());
  EXPECT_EQ(rep["effect"], "load_dependent_friction");
  const json& a = rep["parameters"]["alpha"];
  EXPECT_LE(std::abs(a["value"].get<double>() - 0.85), 2 * a["se"].get<double>());
}

TEST(CalibrationPower, QuarterStrengthCohesionIsAdopted) {
  const json rep = calibrate_all(make_data("cohesion", 1e-3), "power_cohesion");
  ASSERT_TRUE(rep["effect"].is_string());
  EXPECT_EQ(rep["effect"], "cohesion");
}

TEST(CalibrationPower, NoiseOnlyAndWrongMuAdoptNothing) {
  const json a = calibrate_all(make_data("", 0), "power_noise_only");
  EXPECT_TRUE(a["effect"].is_null());
  const json b = calibrate_all(make_data("", 0, 0.1, 0.35), "power_wrong_mu");
  EXPECT_TRUE(b["effect"].is_null());
  EXPECT_NEAR(b["parameters"]["mu"]["value"].get<double>(), 0.35, 0.05);
}

// The issue's +-15% set is below this design's resolution, measured (2026-12-18, N 500, 4
// seeds per row and width, calibrate/measurements/size_spread_effect.py): at these 12 rows
// w = 0.15 moves tau_xy by RMS 2.2% (mean -0.3%, every row within 0.07), against the 3.8% the
// fitted rows resolve and 2-6% scatter between packings; w = 0.30 moves it by RMS 7.1%, tau_yy
// by up to -19% at the dense rows. So the acceptance is split: a spread the runs can see must be
// named (or flagged), and one they cannot must be neither absorbed by another effect nor ruled out.
TEST(CalibrationPower, SizeDistributionDeclaredMonodisperseIsNamedOrFlagged) {
  const json rep = calibrate_all(make_data("polydispersity", 0.30, 0.0), "power_polydisperse_30");
  if (rep["effect"].is_string())
    EXPECT_EQ(rep["effect"], "polydispersity");
  else
    EXPECT_TRUE(rep["unexplained_residual"]["flag"].get<bool>());
}

TEST(CalibrationPower, SizeSpreadBelowResolutionIsNeitherAbsorbedNorRuledOut) {
  const json rep = calibrate_all(make_data("polydispersity", 0.15, 0.0), "power_polydisperse");
  if (rep["effect"].is_string()) {
    EXPECT_EQ(rep["effect"], "polydispersity");
  }
  for (const json& c : rep["power"]["candidates"]) {
    if (c["name"] != "polydispersity" || !c.contains("ruled_out_beyond")) continue;
    const json& r = c["ruled_out_beyond"];
    // before the sensitivities' noise was taken out, the report "ruled out" w > 0.11
    if (!r.is_null()) {
      EXPECT_GE(r[1].get<double>(), 0.15) << c.dump();
    }
  }
}

// The worked example (examples/calibration: plastic spheres, hidden load-dependent friction
// alpha = 0.25) gives the same answer at other settings (issue 32): N 200, 250 and 500, seeds
// 1 and 2, max strain 20 and 30, every candidate, the default budget. Load-dependent friction
// each time, alpha within 2 s.e. of 0.25, within the budget.
struct ExampleSetting {
  int particles;
  std::uint64_t seed;
  double max_strain;
};
class WorkedExample : public ::testing::TestWithParam<ExampleSetting> {};

TEST_P(WorkedExample, FindsTheLoadDependentFrictionItHides) {
  const ExampleSetting s = GetParam();
  const calibrate::Dataset d =
      calibrate::read_dataset(std::string(REGIMEMAP_SOURCE_DIR) + "/examples/calibration/data.csv");
  calibrate::CalibrationOptions o;
  o.particles = s.particles;
  o.seed = s.seed;
  o.max_strain = s.max_strain;
  o.target_se = 0.04;
  o.jobs = 2;
  o.cache_dir = REGIMEMAP_TEST_CACHE;
  const json rep = calibrate::run_calibration(d, o);
  const std::string name = "example_N" + std::to_string(s.particles) + "_seed" +
                           std::to_string(s.seed) + "_strain" +
                           std::to_string(static_cast<int>(s.max_strain));
  calibrate::write_report(rep, std::string(REGIMEMAP_TEST_ARTIFACTS) + "/" + name);
  std::printf("%s: effect %s, %d runs, %.0f s\n", name.c_str(),
              rep["effect"].is_null() ? "none" : rep["effect"].get<std::string>().c_str(),
              rep["runs"].get<int>(), rep["wall_seconds"].get<double>());
  for (const json& c : rep["candidates"])
    std::printf("  %-24s dQAICc %7.1f  %s\n", c["name"].get<std::string>().c_str(),
                c["delta_aicc"].is_number() ? c["delta_aicc"].get<double>() : NAN,
                c["decided_by"].get<std::string>().c_str());
  EXPECT_LE(rep["runs"].get<int>(), 200);
  // a row raised after the error model (it flipped within a fit, or its packings disagreed at a
  // model's result) ran at 4x N from then on: the report's row says so, its runs are counted
  int used = 0;
  for (auto& [phase, runs] : rep["budget"]["used"].items()) used += runs.get<int>();
  EXPECT_EQ(used, rep["runs"].get<int>()) << rep["budget"].dump();
  for (const json& r : rep["replicate"].value("rows_raised_after_it", json::array())) {
    std::printf("  raised %s\n", r.dump().c_str());
    if (r.contains("failure")) continue;
    for (std::size_t k = 0; k < r["lines"].size(); ++k) {
      EXPECT_EQ(r["particles"][k],
                std::min(o.max_particles, 4 * r["particles_before"][k].get<int>()));
      for (const json& row : rep["replicate"]["rows"])
        if (row["line"] == r["lines"][k]) {
          EXPECT_EQ(row["particles"], r["particles"][k]) << row.dump();
        }
    }
  }
  ASSERT_TRUE(rep["effect"].is_string()) << name;
  EXPECT_EQ(rep["effect"], "load_dependent_friction") << name;
  if (rep["effect"] == "load_dependent_friction") {
    const json& a = rep["parameters"]["alpha"];
    EXPECT_LE(std::abs(a["value"].get<double>() - 0.25), 2 * a["se"].get<double>()) << a.dump();
  }
}

INSTANTIATE_TEST_SUITE_P(Settings, WorkedExample,
                         ::testing::Values(ExampleSetting{200, 1, 20}, ExampleSetting{200, 2, 20},
                                           ExampleSetting{200, 1, 30}, ExampleSetting{200, 2, 30},
                                           ExampleSetting{250, 1, 20}, ExampleSetting{250, 2, 20},
                                           ExampleSetting{250, 1, 30}, ExampleSetting{250, 2, 30},
                                           ExampleSetting{500, 1, 20}, ExampleSetting{500, 2, 20},
                                           ExampleSetting{500, 1, 30}, ExampleSetting{500, 2, 30}));

// A weak rolling resistance (issue 32: one that moves tau_xy by 10-35% must be named). Measured
// at these 12 rows (calibrate/measurements/rolling_effect.py, N 500, 2 seeds): mu_r 0.03 moves
// tau_xy by +1.7% to +27.3% (RMS 13%), 0.05 by +4.2% to +42.0% (RMS 23%); so mu_r = 0.04.
TEST(CalibrationPower, WeakRollingResistanceIsNamed) {
  const json rep = calibrate_all(make_data("rolling_resistance", 0.04), "power_rolling");
  ASSERT_TRUE(rep["effect"].is_string());
  EXPECT_EQ(rep["effect"], "rolling_resistance");
}

// The same set with each row the mean of 2 packings at N 500 and their scatter stated (issue
// 32's proposed correction: at one packing the dilute rows' stated 4 % omitted the generating
// run's own 0.04-0.05 in ln between seeds, and the overdispersion 2.89 those rows set held
// rolling's Delta QAICc at -6.1). The acceptance's own data are untouched; this says whether
// the miss is the data's statement or the calibration's.
TEST(CalibrationPower, WeakRollingResistanceIsNamedWhenTheDataStateTheirPackingScatter) {
  const json rep = calibrate_all(make_data("rolling_resistance", 0.04, 0.1, -1, 2),
                                 "power_rolling_two_packings");
  ASSERT_TRUE(rep["effect"].is_string());
  EXPECT_EQ(rep["effect"], "rolling_resistance");
}
