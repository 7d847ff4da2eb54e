// The calibration loop against data sets with a known answer (issue 7): each is made by the
// engine with an effect the calibration is not told about, at another particle number and seed,
// plus 4% multiplicative noise. Small N and few rows keep the suite within CI.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>

#include "calibrate/calibration.hpp"
#include "calibrate/calibrator.hpp"
#include "calibrate/candidates.hpp"
#include "calibrate/synthetic.hpp"
#include "test_support.hpp"

using namespace regimemap;
using nlohmann::json;

namespace {

engine::Material test_material() {
  return test::soft_test_material();
}

std::string cache_dir() {
  return std::string(REGIMEMAP_TEST_CACHE);
}

calibrate::Dataset make_data(const std::string& hidden, double value, double true_mu = -1) {
  calibrate::SyntheticSpec s;
  s.declared = test_material();
  s.hidden = hidden;
  s.hidden_value = value;
  s.true_mu = true_mu;
  s.friction_fref = 2e-3;  // mu 0.5 at 2e-3 k_n d, 0.25 at the dense rows
  for (double g : {10.0, 20.0})
    for (double nu : {0.50, 0.54, 0.62, 0.635})
      s.conditions.push_back({engine::Mode::volume, nu, 0, g});
  s.noise = 0.04;
  s.particles = 250;  // not the calibration's N or seed
  s.max_strain = 20;
  s.target_se = 0.04;
  s.seed = 77;
  batch::BatchOptions bo;
  bo.cache_dir = cache_dir();
  bo.jobs = 2;
  return calibrate::synthesize(s, bo);
}

// the calibration settings of these tests (N 200, strain 20, target 0.04, cached runs)
calibrate::CalibrationOptions test_options(std::vector<std::string> candidates) {
  calibrate::CalibrationOptions o;
  o.particles = 200;
  o.seed = 1;
  o.max_strain = 20;
  o.target_se = 0.04;
  o.jobs = 2;
  o.cache_dir = cache_dir();
  o.candidates = std::move(candidates);
  return o;
}

json calibrate_data(const calibrate::Dataset& d, std::vector<std::string> candidates,
                    const std::string& name) {
  const calibrate::CalibrationOptions o = test_options(std::move(candidates));
  const json rep = calibrate::run_calibration(d, o);
  const std::string dir = std::string(REGIMEMAP_TEST_ARTIFACTS) + "/" + name;
  calibrate::write_report(rep, dir);
  std::printf(
      "%s: effect %s, rms before %.3f after %.3f, held-out before %.3f after %.3f, "
      "chi2/dof %.2f, %d runs, %.0f s\n",
      name.c_str(), rep["effect"].is_null() ? "none" : rep["effect"].get<std::string>().c_str(),
      rep["rms_log_error_before"].get<double>(), rep["rms_log_error_after"].get<double>(),
      rep["heldout_rms_log_error_before"].get<double>(),
      rep["heldout_rms_log_error_after"].get<double>(), rep["chi2_per_dof_after"].get<double>(),
      rep["runs"].get<int>(), rep["wall_seconds"].get<double>());
  for (const json& c : rep["candidates"])
    std::printf(
        "  %-24s dAICc %7.1f  held-out %.3f  %s\n", c["name"].get<std::string>().c_str(),
        c["delta_aicc"].is_number() ? c["delta_aicc"].get<double>() : NAN,
        c["heldout_rms_log_error"].is_number() ? c["heldout_rms_log_error"].get<double>() : NAN,
        c["parameters"].dump().c_str());
  return rep;
}

}  // namespace

TEST(Calibration, HiddenLoadDependentFrictionIsNamedAndAlphaRecovered) {
  const calibrate::Dataset d = make_data("load_dependent_friction", 0.7);
  const json rep =
      calibrate_data(d, {"load_dependent_friction", "cohesion", "restitution"}, "hidden_friction");
  ASSERT_TRUE(rep["effect"].is_string());
  // Named, or -- where the criterion cannot tell it from the choice -- named as the alternative
  // the data cannot rule out. A near-tie: with fused multiply-adds (before ab2ced6) the digits,
  // and so this choice, moved with the CPU and with unrelated code (it flipped in CI once). In
  // the contraction-free build (2026-12-22, AMD EPYC) cohesion gains delta QAICc -119.1 and
  // friction -116.9 (alpha 0.692 +- 0.051; held-out RMS 0.038 against cohesion's 0.085);
  // earlier builds: -131.8 both (alpha 0.724 +- 0.034), and friction chosen (alpha 0.828).
  const json* friction = nullptr;
  for (const json& c : rep["candidates"])
    if (c["name"] == "load_dependent_friction") friction = &c;
  ASSERT_NE(friction, nullptr);
  if (rep["effect"] != "load_dependent_friction") {
    EXPECT_NE(std::find(rep["alternatives"].begin(), rep["alternatives"].end(),
                        json("load_dependent_friction")),
              rep["alternatives"].end())
        << "friction neither chosen nor an alternative: " << rep["alternatives"].dump();
    EXPECT_TRUE((*friction)["supported"].get<bool>());
  }
  // 0.1 + 2 s.e. of the fit (it was 0.1 flat): an N = 200 fit's s.e. does not hold the scatter
  // between packings (issue 21 replaces it)
  const json& alpha = (*friction)["parameters"]["alpha"];
  EXPECT_LE(std::abs(alpha["value"].get<double>() - 0.7), 0.1 + 2 * alpha["se"].get<double>());
  EXPECT_LE(rep["heldout_rms_log_error_after"].get<double>(),
            rep["heldout_rms_log_error_before"].get<double>() / 3.0);
  EXPECT_LE(rep["runs"].get<int>(), rep["run_budget"].get<int>());
  EXPECT_LE(rep["runs"].get<int>(), 200);
  // the fit arrived and said so; its evidence is the second packing, which it never saw
  EXPECT_TRUE((*friction)["converged"].is_boolean());
  EXPECT_GE((*friction)["z_second_packing"].get<double>(), 2.0) << friction->dump();
}

TEST(Calibration, HiddenCohesionIsNamedNotFriction) {
  const calibrate::Dataset d = make_data("cohesion", 4e-3);
  const json rep = calibrate_data(d, {"load_dependent_friction", "cohesion"}, "hidden_cohesion");
  ASSERT_TRUE(rep["effect"].is_string());
  EXPECT_EQ(rep["effect"], "cohesion");
}

TEST(Calibration, NoiseOnlyAdoptsNoEffect) {
  const calibrate::Dataset d = make_data("", 0);
  const json rep = calibrate_data(d, {"load_dependent_friction", "cohesion"}, "noise_only");
  EXPECT_TRUE(rep["effect"].is_null());
  EXPECT_FALSE(rep["unexplained_residual"]["flag"].get<bool>());
}

TEST(Calibration, WrongBaseFrictionIsRefittedWithoutAnEffect) {
  const calibrate::Dataset d = make_data("", 0, /*true_mu=*/0.25);
  const json rep = calibrate_data(d, {"load_dependent_friction", "cohesion"}, "wrong_mu");
  EXPECT_TRUE(rep["effect"].is_null());
  EXPECT_NEAR(rep["parameters"]["mu"]["value"].get<double>(), 0.25, 0.06);
  EXPECT_LT(rep["rms_log_error_after"].get<double>(),
            0.5 * rep["rms_log_error_before"].get<double>());
}

TEST(Calibration, EffectOutsideTheCandidatesIsReportedAsUnexplained) {
  // friction that grows with the test order (wear): no contact-law candidate can follow it
  const calibrate::Dataset d = make_data("wear_drift", 1.2);
  const json rep = calibrate_data(d, {"load_dependent_friction", "cohesion", "rolling_resistance"},
                                  "wear_drift");
  EXPECT_TRUE(rep["effect"].is_null());
  EXPECT_TRUE(rep["unexplained_residual"]["flag"].get<bool>());
  ASSERT_TRUE(rep["diagnosis_after"]["pattern"].is_object());
  EXPECT_EQ(rep["diagnosis_after"]["pattern"]["covariate"], "order");
}

// A sensitivity run that fails (on the wet-bead set the base fit's mu probe could not hold its
// load at N 250) is tried once on the other side of the start, within the fit's planned
// evaluations: the fit still moves and mu keeps an error. Here every run with mu below the
// declared 0.5 fails, so the base fit's probe towards the wrong-mu set's 0.25 fails and the
// fit must learn mu's sensitivity from the other side; without the retry it stopped at once,
// "the step did not move", with mu's s.e. null.
TEST(Calibration, AFailedSensitivityRunIsTriedOnTheOtherSide) {
  const calibrate::Dataset d = make_data("", 0, /*true_mu=*/0.25);
  calibrate::CalibrationOptions o = test_options({});
  o.cache_dir.clear();  // the runner's failures are not the engine's: keep them out of the cache
  o.rate_independent_limit = false;
  o.runner = [](const engine::RunParams& p, const engine::RunHooks& h) {
    if (p.mu < 0.5 - 1e-9) {
      engine::RunSummary s;
      s.params = p;
      s.status = "failed";
      s.reason = "made to fail by the test";
      return s;
    }
    return engine::run_point(p, h).summary;
  };
  const json rep = calibrate::run_calibration(d, o);
  const json& fb = rep["base_fit"];
  std::printf("base fit: %s; note: %s\n", fb["parameters"].dump().c_str(),
              fb.value("note", "").c_str());
  ASSERT_TRUE(fb.contains("note"));
  EXPECT_NE(fb["note"].get<std::string>().find("tried on the other side"), std::string::npos);
  ASSERT_TRUE(fb["parameters"]["mu"]["se"].is_number()) << fb.dump();
  EXPECT_GT(fb["parameters"]["mu"]["se"].get<double>(), 0);
  EXPECT_NE(fb["stop"], "the step did not move (gradient zero or held by a bound)");
  EXPECT_LE(rep["runs"].get<int>(), static_cast<int>(o.run_budget));
}

// synthesize with several packings: each steady row is the geometric mean of the packings'
// runs (seeds seed, seed + 7919), and it states their scatter: the noise (0 here) combined with
// the larger of the row's own sd of ln and the set's pooled one, and the runs' mean s.e., over
// sqrt(packings). Checked against the two packings made one at a time.
TEST(CalibrationData, SynthesizedRowsOfSeveralPackingsStateTheirScatter) {
  calibrate::SyntheticSpec s;
  s.declared = test_material();
  for (double nu : {0.54, 0.60}) s.conditions.push_back({engine::Mode::volume, nu, 0, 10.0});
  s.noise = 0;
  s.particles = 60;
  s.max_strain = 8;
  s.target_se = 0.1;
  s.seed = 5;
  batch::BatchOptions bo;
  bo.jobs = 2;
  const calibrate::Dataset one = calibrate::synthesize(s, bo);
  s.seed = 5 + 7919;
  const calibrate::Dataset other = calibrate::synthesize(s, bo);
  s.seed = 5;
  s.packings = 2;
  const calibrate::Dataset two = calibrate::synthesize(s, bo);
  ASSERT_EQ(two.rows.size(), 2u);
  double pooled = 0;
  std::vector<double> sd;
  for (std::size_t i = 0; i < 2; ++i) {
    const double d = std::log(one.rows[i].tau_xy / other.rows[i].tau_xy);
    sd.push_back(std::abs(d) / std::sqrt(2.0));  // the sd of two values
    pooled += sd.back() * sd.back() / 2;
  }
  pooled = std::sqrt(pooled);
  for (std::size_t i = 0; i < 2; ++i) {
    const auto& a = one.rows[i];
    const auto& b = other.rows[i];
    EXPECT_NEAR(two.rows[i].tau_xy, std::sqrt(a.tau_xy * b.tau_xy), 1e-9 * a.tau_xy);
    const double se_rel = 0.5 * (a.tau_xy_u / a.tau_xy + b.tau_xy_u / b.tau_xy);
    const double want = std::hypot(se_rel, std::max(sd[i], pooled)) / std::sqrt(2.0);
    EXPECT_NEAR(two.rows[i].tau_xy_u / two.rows[i].tau_xy, want, 1e-9) << i;
  }
}

// Stress-mode rows through the CSV (issue 21): tau0 over 1.5 decades at two shear rates, the
// measured nu beside tau_xy, written and parsed back; run at controlled stress and compared on
// tau_xy and nu (not tau_yy, which the control sets). Declared = true properties, noise only.
TEST(Calibration, StressModeRowsFromTheCsvAreRunAtControlledStress) {
  calibrate::SyntheticSpec s;
  s.declared = test_material();
  for (double g : {10.0, 20.0})
    // t* = 3e-4 ... 1e-2: nu 0.4-0.6. (In the dilute rows, tau0 0.03-0.1 Pa at nu 0.15-0.3,
    // the data's packing sat 8-11% below the calibration's 4 packings, whose spread was 4%:
    // slow clustering of a gas under stress control that 10 strain units do not average.)
    for (double tau0 : {0.3, 1.0, 3.0, 10.0})
      s.conditions.push_back({engine::Mode::stress, 0, tau0, g});
  s.noise = 0.04;
  // the calibration's N, another seed: at N = 250 the data's nu came out below the N = 200
  // simulations at 7 of 8 rows (by 0.2-9.6%, most in the dilute rows): a finite-size effect of
  // controlled-stress flow, not scatter between packings, and not what this test is about
  s.particles = 200;
  s.max_strain = 20;
  s.target_se = 0.04;
  s.seed = 77;
  batch::BatchOptions bo;
  bo.cache_dir = cache_dir();
  bo.jobs = 2;
  const std::string csv = calibrate::dataset_to_csv(calibrate::synthesize(s, bo));
  const calibrate::Dataset d = calibrate::parse_dataset(csv);
  ASSERT_EQ(d.rows.size(), 8u);
  for (const calibrate::MeasuredRow& r : d.rows) {
    EXPECT_EQ(r.mode, engine::Mode::stress) << "line " << r.line;
    EXPECT_GT(r.nu_measured, 0.3) << "line " << r.line;
    EXPECT_LT(r.nu_measured, 0.66) << "line " << r.line;
    EXPECT_GT(r.nu_u, 0.0) << "line " << r.line;
  }
  const json rep = calibrate_data(d, {"cohesion"}, "stress_noise_only");
  EXPECT_TRUE(rep["effect"].is_null());
  EXPECT_FALSE(rep["unexplained_residual"]["flag"].get<bool>());
  int nu_rows = 0, xy_rows = 0;
  for (const json& r : rep["rows"]) {
    EXPECT_EQ(r["mode"], "stress");
    EXPECT_NE(r["quantity"], "tau_yy") << "tau_yy is the control's, not a measurement to fit";
    if (r["quantity"] == "nu") {
      ++nu_rows;
      // the declared properties are the true ones: the simulated nu is the measured one within
      // 3 of its stated errors (the 1% noise of nu and the row's scatter between packings, which
      // in the dilute rows is several %)
      double sim_sd = NAN;
      for (const json& x : rep["replicate"]["rows"])
        if (x["line"] == r["line"]) sim_sd = x["nu"]["sim_rel_sd"].get<double>();
      const double u = r["measured_u"].get<double>() / r["measured"].get<double>();
      EXPECT_LT(std::abs(r["residual_before"].get<double>()), 3 * std::hypot(u, sim_sd))
          << "line " << r["line"];
    }
    if (r["quantity"] == "tau_xy") ++xy_rows;
  }
  EXPECT_EQ(nu_rows, 8);
  EXPECT_EQ(xy_rows, 8);
}

// The settings of a --plan pilot in these tests: small and quick (N 150, 15 strains).
static calibrate::CalibrationOptions plan_pilot(std::vector<std::string> candidates) {
  calibrate::CalibrationOptions o;
  o.particles = 150;
  o.max_strain = 15;
  o.target_se = 0.04;
  o.jobs = 2;
  o.cache_dir = cache_dir();
  o.candidates = std::move(candidates);
  return o;
}

// calibrate --plan (issue 21): from the material alone (no measured rows), rows that tell
// load-dependent friction and cohesion apart from no effect and from each other.
TEST(CalibrationPlan, ProposesRowsThatSeparateTheCandidates) {
  calibrate::Dataset d;
  d.material = test_material();
  calibrate::MeasuredRow r;  // the data's rates give the plan its range: 10 ... 40 /s
  r.shear_rate = 10;
  d.rows.push_back(r);
  r.shear_rate = 40;
  d.rows.push_back(r);
  const calibrate::CalibrationOptions o = plan_pilot({"load_dependent_friction", "cohesion"});
  calibrate::PlanOptions po;
  po.rows = 8;
  const json p = calibrate::plan_rows(d, o, po);
  std::printf("plan: %zu rows, separation %.1f noise units, %d runs\n", p["rows"].size(),
              p["separation_noise_units"].get<double>(), p["runs"].get<int>());
  for (const json& e : p["separation"])
    std::printf("  %s against %s: %.1f\n", e["candidate"].get<std::string>().c_str(),
                e["against"].get<std::string>().c_str(), e["noise_units"].get<double>());
  ASSERT_EQ(p["rows"].size(), 8u);
  // each candidate stands out from no effect and from the other after mu is refit, by more
  // than the 2 noise units a fit needs
  EXPECT_EQ(p["separation"].size(), 4u);
  for (const json& e : p["separation"]) EXPECT_GT(e["noise_units"].get<double>(), 2.0);
  // the grid spans the data's rates and 1.5 decades of controlled stress about the baseline's
  EXPECT_EQ(p["shear_rates_s"].size(), 3u);
  EXPECT_GT(p["tau_ref_pa"].get<double>(), 0.0);
  std::set<double> rates;
  for (const json& e : p["rows"]) rates.insert(e["shear_rate_s"].get<double>());
  EXPECT_GE(rates.size(), 2u) << "a design at one rate cannot see what changes with the load";
}

// calibrate --plan for a shear tester (issue 33): points of shear to failure at every stress
// level of the lowest rate, each proposed only with its level's preshear row. Cohesion adds a
// roughly constant shear strength, so it raises the yield stress of a point most where the
// normal stress is lowest: at the lowest level, more at sigma_S/sigma_p 0.3 than at 0.7.
TEST(CalibrationPlan, ProposesYieldLocusPointsWithTheirPreshearRows) {
  calibrate::Dataset d;
  d.material = test_material();
  calibrate::MeasuredRow r;
  r.shear_rate = 10;  // one rate: the grid has 5 volume rows, 4 levels, 8 points
  d.rows.push_back(r);
  calibrate::CalibrationOptions o = plan_pilot({"cohesion"});
  o.shear_test.preshear.target_se_nu = 0.003;  // N 150 reaches ~1e-3 in 15 strains
  calibrate::PlanOptions po;
  po.rows = 6;
  po.load_ratios = {0.7, 0.3};
  const json p = calibrate::plan_rows(d, o, po);
  std::printf("plan: %zu rows, separation %.1f noise units, %d runs\n", p["rows"].size(),
              p["separation_noise_units"].get<double>(), p["runs"].get<int>());
  auto change = [](const json& e, const char* model) {
    const json& c = e["tau_xy_ln_change_per_probe"];
    return c.contains(model) && c[model].is_number() ? c[model].get<double>() : NAN;
  };
  for (const json& e : p["grid"])
    std::printf("  %s tau0 %g sigma_s %g: cohesion %+.3f mu %+.3f%s\n",
                e["mode"].get<std::string>().c_str(), e.value("tau0_pa", 0.0),
                e.value("sigma_s_pa", 0.0), change(e, "cohesion"), change(e, "mu"),
                e["proposed"].get<bool>() ? "  proposed" : "");
  for (const json& e : p["rows_dropped"]) std::printf("  dropped: %s\n", e.dump().c_str());
  EXPECT_EQ(p["load_ratios"], json::array({0.3, 0.7}));
  std::size_t points = 0;
  for (const json& e : p["grid"]) points += e.contains("sigma_s_pa");
  EXPECT_EQ(points, 8u) << "4 stress levels x 2 load ratios";
  ASSERT_LE(p["rows"].size(), 6u);
  for (const json& e : p["rows"]) {
    if (!e.contains("sigma_s_pa")) continue;
    bool preshear = false;  // the level's steady row at the same tau0 and rate
    for (const json& o2 : p["rows"])
      preshear = preshear ||
                 (!o2.contains("sigma_s_pa") && o2.contains("tau0_pa") &&
                  std::abs(o2["tau0_pa"].get<double>() / e["tau0_pa"].get<double>() - 1) < 1e-12 &&
                  o2["shear_rate_s"] == e["shear_rate_s"]);
    EXPECT_TRUE(preshear) << "a point without its preshear row: " << e.dump();
  }
  // the lowest level whose two points ran (at N 150 the lowest levels' preshears do not all
  // settle within 15 strains; rows_dropped says so)
  std::map<double, std::map<double, double>> by_level;  // tau0 -> load ratio -> change
  for (const json& e : p["grid"])
    if (e.contains("sigma_s_pa") && std::isfinite(change(e, "cohesion")))
      by_level[e["tau0_pa"].get<double>()][e["load_ratio"].get<double>()] = change(e, "cohesion");
  double at_03 = NAN, at_07 = NAN;
  for (const auto& [tau0, points] : by_level)
    if (points.size() == 2) {
      at_03 = points.begin()->second, at_07 = points.rbegin()->second;
      break;
    }
  EXPECT_GT(at_03, 0.0) << "cohesion raises the yield stress";
  EXPECT_GT(at_03, at_07) << "cohesion shows most at the lowest normal stress";
}

// Bad rows are refused with their line number and the field.
TEST(CalibrationData, BadRowsNameTheLineAndField) {
  const std::string head =
      "material.diameter_m,0.001\nmaterial.density_kg_m3,1000\nmaterial.exponent,1\n"
      "material.k_n,1\nmaterial.mu,0.5\nmaterial.eps,0.7\n"
      "mode,nu,shear_rate_s,tau_yy_pa,tau_yy_u_pa,tau_xy_pa,tau_xy_u_pa\n";
  auto error_of = [&](const std::string& rows) -> std::pair<int, std::string> {
    try {
      calibrate::parse_dataset(head + rows);
    } catch (const calibrate::DatasetError& e) {
      return {e.line, e.field};
    }
    return {-1, ""};
  };
  EXPECT_EQ(error_of("volume,0.6,10,5,0.2,2,0.1\nvolume,0.8,10,5,0.2,2,0.1\n"),
            (std::pair<int, std::string>{9, "nu"}));
  EXPECT_EQ(error_of("volume,0.6,-1,5,0.2,2,0.1\n"),
            (std::pair<int, std::string>{8, "shear_rate_s"}));
  EXPECT_EQ(error_of("volume,0.6,10,5,0.2,x,0.1\n"), (std::pair<int, std::string>{8, "tau_xy_pa"}));
  EXPECT_EQ(error_of("volume,0.6,10,5,0.2,2\n"), (std::pair<int, std::string>{8, ""}));
  EXPECT_EQ(error_of("sideways,0.6,10,5,0.2,2,0.1\n"), (std::pair<int, std::string>{8, "mode"}));
  const calibrate::Dataset ok = calibrate::parse_dataset(head + "volume,0.6,10,5,0.2,2,0.1\n");
  EXPECT_EQ(ok.rows.size(), 1u);
  EXPECT_DOUBLE_EQ(ok.rows[0].tau_xy, 2.0);
  // a size spread outside [0, 0.5) is named
  try {
    calibrate::parse_dataset("material.polydispersity,0.7\n" + head +
                             "volume,0.6,10,5,0.2,2,0.1\n");
    FAIL();
  } catch (const calibrate::DatasetError& e) {
    EXPECT_EQ(e.field, "material.polydispersity");
  }
  // a missing material property is named
  try {
    calibrate::parse_dataset(
        "material.diameter_m,0.001\nmode,nu,shear_rate_s,tau_xy_pa,tau_xy_u_pa\n");
    FAIL();
  } catch (const calibrate::DatasetError& e) {
    EXPECT_EQ(e.field, "material.density_kg_m3");
  }
}

// material.liquid_content: read, written back, refused out of [0, 0.3] naming its key.
TEST(CalibrationData, LiquidContentIsDeclaredReadBackAndRangeChecked) {
  const std::string head =
      "material.diameter_m,0.001\nmaterial.density_kg_m3,1000\nmaterial.exponent,1\n"
      "material.k_n,1\nmaterial.mu,0.5\nmaterial.eps,0.7\n";
  const std::string rows =
      "mode,nu,shear_rate_s,tau_yy_pa,tau_yy_u_pa,tau_xy_pa,tau_xy_u_pa\nvolume,0.6,10,5,0.2,2,"
      "0.1\n";
  EXPECT_TRUE(std::isnan(calibrate::parse_dataset(head + rows).liquid_content));  // undeclared
  const calibrate::Dataset wet =
      calibrate::parse_dataset(head + "material.liquid_content,0.006\n" + rows);
  EXPECT_DOUBLE_EQ(wet.liquid_content, 0.006);
  EXPECT_DOUBLE_EQ(calibrate::parse_dataset(calibrate::dataset_to_csv(wet)).liquid_content, 0.006);
  EXPECT_EQ(calibrate::parse_dataset(head + "material.liquid_content,0\n" + rows).liquid_content,
            0.0);
  for (const char* bad : {"-0.01", "0.5", "wet"}) {
    try {
      calibrate::parse_dataset(head + "material.liquid_content," + bad + "\n" + rows);
      FAIL() << bad;
    } catch (const calibrate::DatasetError& e) {
      EXPECT_EQ(e.field, "material.liquid_content");
      EXPECT_EQ(e.line, 7);
    }
  }
}

// The choice by QAICc among the supported candidates: the lowest, those within the gain (10)
// named beside it, and none where a rival lies within the separation (2): the data support
// both about equally. An unsupported candidate's QAICc counts for nothing, however low.
TEST(CalibrationChoice, ARivalWithinTwoQaiccLeavesNoneAdoptedAndBothNamed) {
  using calibrate::internal::choose_by_ic;
  using V = std::vector<std::size_t>;
  const double gain = 10.0, sep = 2.0;
  auto c = choose_by_ic({-30.0, -50.0, -22.0}, {0, 2}, gain, sep);
  EXPECT_EQ(c.chosen, 0);  // -50 is not supported
  EXPECT_EQ(c.alternatives, V{2});
  EXPECT_TRUE(c.tied.empty());
  c = choose_by_ic({-29.0, -30.0}, {0, 1}, gain, sep);
  EXPECT_EQ(c.chosen, -1);
  EXPECT_EQ(c.tied, (V{1, 0}));                         // the lowest first
  c = choose_by_ic({-30.0, -28.0}, {0, 1}, gain, sep);  // 2 apart: told apart, barely
  EXPECT_EQ(c.chosen, 0);
  EXPECT_EQ(c.alternatives, V{1});
  EXPECT_TRUE(c.tied.empty());
  c = choose_by_ic({-30.0, -17.0, -29.5}, {0, 1, 2}, gain, sep);
  EXPECT_EQ(c.chosen, -1);
  EXPECT_EQ(c.tied, (V{0, 2}));  // -17 is neither tied nor an alternative
  c = choose_by_ic({-30.0, -17.0}, {0, 1}, gain, sep);
  EXPECT_EQ(c.chosen, 0);
  EXPECT_TRUE(c.alternatives.empty());
  EXPECT_EQ(choose_by_ic({-30.0}, {}, gain, sep).chosen, -1);
}

// The screening's order on a made-up diagnosis of a yield-locus set at one shear rate, where
// the residual's relations to ln I and ln sigma are one (ln I = -ln(sigma)/2 + const) and
// equal: the table's order fits restitution and the contact exponent first (as the wet set's
// blind run did, 18 of its 36 minutes). With every row inside the rate-independent limit they
// go last, with the reason; a wet material puts capillary cohesion before the constant
// pull-off (one signature, one |t|); a material declared dry leaves it out, with its cost.
TEST(CalibrationScreening, RateEffectsGoLastInTheLimitAndLiquidBridgesFollowTheLiquid) {
  const json diagnosis = {
      {"relations",
       {{{"residual", "tau_xy"}, {"covariate", "ln_inertial_number"}, {"t", 9.0}},
        {{"residual", "tau_xy"}, {"covariate", "ln_stress"}, {"t", -9.0}},
        {{"residual", "tau_xy"}, {"covariate", "failure_point"}, {"t", 5.7}}}},
      {"offsets", json::array()}};
  const std::vector<std::string> cands = {"restitution", "contact_exponent", "cohesion",
                                          "capillary_cohesion"};
  auto order = [&](bool in_limit, double liquid) {
    std::vector<calibrate::internal::Screen> s;
    for (const std::string& c : cands)
      s.push_back(calibrate::internal::screen_candidate(c, diagnosis, 2.0, in_limit, liquid));
    calibrate::internal::order_screens(s);
    return s;
  };
  auto names = [](const std::vector<calibrate::internal::Screen>& s) {
    std::vector<std::string> n;
    for (const auto& x : s) n.push_back(x.name);
    return n;
  };
  EXPECT_EQ(names(order(false, NAN)), cands);  // rows at their own rates: the table's order
  const auto limit = order(true, NAN);
  EXPECT_EQ(names(limit), (std::vector<std::string>{"cohesion", "capillary_cohesion", "restitution",
                                                    "contact_exponent"}));
  EXPECT_EQ(limit[2].pattern_t, 0.0);
  EXPECT_NE(limit[2].placed.find("rate-independent limit"), std::string::npos);
  EXPECT_NE(limit[2].placed.find("ln_inertial_number"), std::string::npos);  // what it had
  EXPECT_DOUBLE_EQ(limit[0].pattern_t, 9.0);
  EXPECT_FALSE(limit[0].excluded);
  const auto wet = order(true, 0.006);
  EXPECT_EQ(names(wet), (std::vector<std::string>{"capillary_cohesion", "cohesion", "restitution",
                                                  "contact_exponent"}));
  EXPECT_TRUE(wet[0].preferred);
  const auto dry = order(true, 0.0);
  EXPECT_TRUE(dry[1].excluded);  // capillary, after cohesion
  EXPECT_EQ(dry[1].name, "capillary_cohesion");
  EXPECT_NE(dry[1].placed.find("declared dry"), std::string::npos);
  EXPECT_FALSE(dry[0].excluded);
}

// A pull-off force's scan (fitting.cpp): each level's cohesion intercept from its points of
// shear to failure, and the secant that puts the force where the measured intercepts are. The
// wet-bead set's probe stood at 3.6x the truth's force: on intercepts linear in the force the
// secant reads 1/3.6 of the probe, a level whose run failed (NAN) is left out, and a probe that
// moved no intercept gives no secant (the fit then scans at twice the probe, as before).
TEST(CalibrationScreening, APullOffsScanGoesWhereTheMeasuredCohesionInterceptsSay) {
  using calibrate::internal::cohesion_intercept;
  using calibrate::internal::intercept_secant;
  EXPECT_NEAR(cohesion_intercept({{500, 550}, {900, 670}, {1300, 790}, {1700, 910}}), 400, 1e-9);
  EXPECT_TRUE(std::isnan(cohesion_intercept({{500, 550}})));
  EXPECT_TRUE(std::isnan(cohesion_intercept({{500, 550}, {500, 560}})));  // one sigma_S
  const std::vector<double> off = {30, 45, 60, 80};
  std::vector<double> measured, probe;
  for (std::size_t k = 0; k < off.size(); ++k) {
    measured.push_back(off[k] + 350 + 100 * k);
    probe.push_back(off[k] + 3.6 * (350 + 100 * k));
  }
  EXPECT_NEAR(intercept_secant(measured, off, probe), 1 / 3.6, 1e-12);
  probe[2] = NAN;
  EXPECT_NEAR(intercept_secant(measured, off, probe), 1 / 3.6, 1e-12);
  EXPECT_TRUE(std::isnan(intercept_secant(measured, off, off)));
  // data below the model switched off: a negative secant, which the fit does not scan towards
  EXPECT_LT(intercept_secant(off, measured, probe), 0);
}

// The bridge volume from a declared liquid content (each particle's liquid over its Z/2 = 3
// bridges): the wet-bead set's 0.0057 is the engine's default bridge of 1e-3 d^3 to 0.6%, 1%
// is 1.7e-3 (engine/contact/cohesion_capillary.hpp); only a liquid-bridge candidate takes it,
// and a dry or undeclared material keeps the engine's default.
TEST(CalibrationData, TheBridgeVolumeFollowsTheDeclaredLiquidContent) {
  EXPECT_NEAR(calibrate::bridge_volume_of_liquid(0.0057), 0.0057 * M_PI / 18, 1e-15);
  EXPECT_NEAR(calibrate::bridge_volume_of_liquid(0.0057), 1e-3, 0.006e-3);
  EXPECT_NEAR(calibrate::bridge_volume_of_liquid(0.01), 1.745e-3, 0.001e-3);
  EXPECT_DOUBLE_EQ(calibrate::bridge_volume_of_liquid(0.3), 0.05);  // the pendular range's end
  const calibrate::Candidate& cap = *calibrate::find_candidate("capillary_cohesion");
  const calibrate::Candidate& coh = *calibrate::find_candidate("cohesion");
  auto volume = [](const calibrate::Candidate& c, double liquid) {
    engine::RunParams p;
    p.cohesion = "capillary";
    calibrate::apply_liquid(c, liquid, p);
    return p.coefficient("bridge_volume");
  };
  const double engine_default = volume(cap, NAN);
  EXPECT_DOUBLE_EQ(engine_default, 1e-3);
  EXPECT_DOUBLE_EQ(volume(cap, 0.0), engine_default);
  EXPECT_DOUBLE_EQ(volume(coh, 0.01), engine_default);
  EXPECT_NEAR(volume(cap, 0.01), 1.745e-3, 0.001e-3);
}

// The unit conversion of DESIGN §2 against hand-computed numbers.
TEST(Units, PhysicalToDimensionless) {
  const engine::Material m = *engine::material_preset("plastic-6mm-0.12g");
  // k* = k_n / (rho d^(4-n) gamma^2) = 2.63e8 / (1033 * 0.006^2.5 * 20^2)
  EXPECT_NEAR(engine::kstar_of(m, 20.0), 2.63e8 / (1033 * std::pow(0.006, 2.5) * 400),
              1e-6 * 2.3e8);
  EXPECT_NEAR(engine::shear_rate_of(m, engine::kstar_of(m, 20.0)), 20.0, 1e-9);
  EXPECT_NEAR(engine::stress_unit_pa(m, 20.0), 1033 * 36e-6 * 400, 1e-9);
  EXPECT_NEAR(engine::tstar_of(m, 1000.0), 1000.0 * std::pow(0.006, 0.5) / 2.63e8, 1e-18);
  EXPECT_EQ(engine::law_of(*engine::material_preset("plastic-6mm-0.3g")), "power");
}

TEST(CalibrationBudget, RowsWhosePackingsScatterGetMoreParticlesOnlyWithinTheBudget) {
  // every row "scatters" at a threshold of 1e-6 in ln: the mechanism for bistable rows near
  // jamming (one packing jams, the other flows), exercised on cheap rows
  calibrate::SyntheticSpec sp;
  sp.declared = test_material();
  for (double nu : {0.50, 0.56, 0.60}) sp.conditions.push_back({engine::Mode::volume, nu, 0, 10});
  sp.noise = 0.04;
  sp.particles = 100;
  sp.max_strain = 6;
  sp.target_se = 0.05;
  sp.seed = 5;
  batch::BatchOptions bo;
  bo.cache_dir = cache_dir();
  bo.jobs = 2;
  const calibrate::Dataset d = calibrate::synthesize(sp, bo);
  calibrate::CalibrationOptions o;
  o.particles = 60;
  o.max_particles = 240;
  o.max_packing_sd = 1e-6;
  o.max_strain = 6;
  o.target_se = 0.05;
  o.jobs = 2;
  o.cache_dir = cache_dir();
  o.candidates = {"cohesion"};
  o.run_budget = 1000;
  const json rich = calibrate::run_calibration(d, o);
  EXPECT_EQ(rich["replicate"]["rows_with_more_particles"], 3) << rich["replicate"].dump();
  for (const json& r : rich["replicate"]["rows"]) EXPECT_EQ(r["particles"], 240) << r.dump();
  EXPECT_LE(rich["runs"].get<int>(), 1000);
  // a budget the loop's least already uses up: N stays at 60, where these rows' packings
  // scatter by 0.27-0.33 in ln, above the 0.1 a kept row may carry; with every row set aside
  // the calibration is refused, naming the budget that would settle them
  o.run_budget = 20;
  try {
    calibrate::run_calibration(d, o);
    ADD_FAILURE() << "calibrated against rows whose errors it knew were unsettled";
  } catch (const engine::ParamError& e) {
    EXPECT_EQ(e.field, "run_budget");
    EXPECT_NE(std::string(e.what()).find("--run-budget 2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("at N = 60"), std::string::npos) << e.what();
  }
  // at N = 240 every row is kept, the one whose measurement alone is less certain than the
  // bound too: its error is the data's, not the loop's to settle
  EXPECT_EQ(rich["replicate"]["rows_set_aside"].size(), 0u) << rich["replicate"].dump();
  int above_bound = 0;
  for (const json& r : rich["replicate"]["rows"]) above_bound += r["stated_noise"] > 0.1;
  EXPECT_GE(above_bound, 1) << "these data have a row measured to worse than 0.1";
  std::printf("budget 1000: %d runs\n", rich["runs"].get<int>());
  // the budget binds, and the report says where every run went
  for (const json* rep : {&rich}) {
    EXPECT_LE((*rep)["runs"].get<int>(), (*rep)["run_budget"].get<int>());
    int used = 0;
    for (auto& [phase, runs] : (*rep)["budget"]["used"].items()) used += runs.get<int>();
    EXPECT_EQ(used, (*rep)["runs"].get<int>()) << (*rep)["budget"].dump();
    for (const json& sc : (*rep)["screening"])
      EXPECT_FALSE(sc["reason"].get<std::string>().empty());
  }
  // a budget below the loop's least is refused before any run, naming the field and the least
  o.run_budget = 5;
  try {
    calibrate::run_calibration(d, o);
    ADD_FAILURE() << "a budget of 5 runs for 3 rows was accepted";
  } catch (const engine::ParamError& e) {
    EXPECT_EQ(e.field, "run_budget");
    const calibrate::BudgetNeeds needs = calibrate::budget_needs(d, o);
    EXPECT_NE(std::string(e.what()).find("at least " + std::to_string(needs.least)),
              std::string::npos)
        << e.what();
    EXPECT_EQ(needs.least,
              2u * 3 + 3 * 2 + 3);  // baseline at 2 packings, mu's probe and step, 2nd packing
  }
}

// The base fit's mu carries an error where its local sensitivity drowned in the runs' noise
// (the dry wet-bead set, calibrate/measurements/wet_beads/: mu 0.301 was printed with s.e.
// null): the chi2 of its evaluations along mu is itself the profile. Here chi2(mu) =
// sum_i ((r0_i + s_i (mu - mu_hat)) / sigma_i)^2 has curvature c2 = sum s_i^2 / sigma_i^2, so
// the s.e. is sqrt(scale / c2); profiling mu out of its own profile (the effect fits' rule)
// left a flat line and no error.
TEST(CalibrationFit, TheBaseFitsMuGetsItsErrorFromItsChi2Profile) {
  using calibrate::internal::Calibrator;
  calibrate::internal::Fit f;
  const double mu_hat = 0.3;
  const Eigen::VectorXd s = (Eigen::VectorXd(4) << 2.0, -1.0, 0.5, 3.0).finished();
  const Eigen::VectorXd r0 = (Eigen::VectorXd(4) << 0.01, -0.02, 0.03, 0.0).finished();
  const Eigen::VectorXd sigma = Eigen::VectorXd::Constant(4, 0.05);
  f.theta = {mu_hat};
  f.J = s;
  for (double mu : {0.25, 0.28, 0.3, 0.33, 0.36}) {
    calibrate::internal::Evaluation e;
    e.ok = true;
    e.r = r0 + s * (mu - mu_hat);
    e.sigma = sigma;
    e.chi2 = (e.r.array() / sigma.array()).square().sum();
    f.seen.push_back({{mu}, e});
  }
  const double c2 = (s.array() / sigma.array()).square().sum();
  for (double scale : {1.0, 2.5}) {
    const double se = Calibrator::profile_se(f, scale);
    ASSERT_TRUE(std::isfinite(se));
    EXPECT_NEAR(se, std::sqrt(scale / c2), 1e-9 * std::sqrt(scale / c2));
  }
  // with an effect (two parameters) mu is profiled out along its column: the effect's
  // curvature is that of the part of its column mu cannot take up
  const Eigen::VectorXd t = (Eigen::VectorXd(4) << 1.0, 1.0, -1.0, 0.5).finished();
  f.theta = {mu_hat, 0.0};
  f.J = Eigen::MatrixXd(4, 2);
  f.J.col(0) = s;
  f.J.col(1) = t;
  for (auto& [th, e] : f.seen) {
    const double x = th[0] - mu_hat;
    th = {mu_hat, x};
    e.r = r0 + t * x;
  }
  const Eigen::VectorXd w = sigma.array().inverse().square();
  const Eigen::VectorXd t_perp = t - s * (s.dot(w.asDiagonal() * t) / s.dot(w.asDiagonal() * s));
  const double c2_effect = t_perp.dot(w.asDiagonal() * t_perp);
  EXPECT_NEAR(Calibrator::profile_se(f, 1.0), std::sqrt(1.0 / c2_effect),
              1e-9 * std::sqrt(1.0 / c2_effect));
}

// A row near jamming flows in one run and jams in the next at nearly equal parameters (on the
// worked example at N 250: one row's two quantities at z 14-38 from the linear model, every
// other within z 4 to 9). The rows of such a trial go to a larger N; a trial whose departures
// spread over three rows or more moved the data itself and is left to the fit.
TEST(CalibrationFit, OneOrTwoRowsThatJumpFromTheLinearModelAreRaised) {
  using calibrate::internal::flipped_rows;
  using calibrate::internal::Quantity;
  std::vector<Quantity> q;
  for (std::size_t row : {0, 1, 2, 3, 4, 5})
    for (const char* what : {"tau_yy", "tau_xy"}) q.push_back({row, what, 1.0, 0.05});
  auto z_with = [&](std::vector<std::pair<std::size_t, double>> big) {
    Eigen::ArrayXd z = Eigen::ArrayXd::Constant(q.size(), 1.5);
    for (auto [k, v] : big) z[k] = v;
    return z;
  };
  // row 3's two quantities jump
  EXPECT_EQ(flipped_rows(z_with({{6, 35.8}, {7, 34.5}}), q, 10), std::vector<std::size_t>{3});
  // one of its quantities jumps, the other only follows loosely: still row 3
  EXPECT_EQ(flipped_rows(z_with({{6, 27.0}, {7, 4.0}}), q, 10), std::vector<std::size_t>{3});
  // two rows at once (setting 5 of the worked example: lines 20 and 14 at z 38 and 14), with a
  // third row at z 8.8
  EXPECT_EQ(flipped_rows(z_with({{2, 38.0}, {9, 14.0}, {0, 8.8}}), q, 10),
            (std::vector<std::size_t>{1, 4}));
  // three rows: the step moved the data
  EXPECT_TRUE(flipped_rows(z_with({{0, 12.0}, {4, 15.0}, {10, 11.0}}), q, 10).empty());
  // nothing beyond z 10
  EXPECT_TRUE(flipped_rows(z_with({{6, 9.9}}), q, 10).empty());
}

// The worked example's README states what its committed report says (issue 32: it stated an
// adopted effect the current code no longer found). The README's result line names the effect
// and its parameter in a fixed form, read here and compared with report/report.json.
TEST(CalibrationReport, TheWorkedExampleReadmeStatesWhatItsReportSays) {
  const std::string dir = std::string(REGIMEMAP_SOURCE_DIR) + "/examples/calibration";
  std::ifstream in(dir + "/report/report.json");
  ASSERT_TRUE(in.good());
  const json rep = json::parse(in);
  std::ifstream md(dir + "/README.md");
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  std::smatch m;
  ASSERT_TRUE(std::regex_search(text, m, std::regex("Effect adopted:\\s+`([a-z_]+|none)`")))
      << "the README's result line (Effect adopted: `name`) is missing";
  EXPECT_EQ(m[1].str(), rep["effect"].is_null() ? "none" : rep["effect"].get<std::string>());
  if (rep["effect"] == "load_dependent_friction") {
    ASSERT_TRUE(std::regex_search(text, m, std::regex("α = ([0-9.]+) ± ([0-9.]+)")));
    EXPECT_NEAR(std::stod(m[1].str()), rep["parameters"]["alpha"]["value"].get<double>(), 5e-4);
    EXPECT_NEAR(std::stod(m[2].str()), rep["parameters"]["alpha"]["se"].get<double>(), 5e-4);
  }
  ASSERT_TRUE(std::regex_search(text, m, std::regex("Cost: ([0-9]+) runs")));
  EXPECT_EQ(std::stoi(m[1].str()), rep["runs"].get<int>());
  ASSERT_TRUE(std::regex_search(text, m, std::regex("engine (0\\.1\\.0\\+[0-9a-f]+)")));
  EXPECT_EQ(rep["settings"]["engine_version"].get<std::string>().rfind(m[1].str(), 0), 0u)
      << "README engine " << m[1].str() << ", report " << rep["settings"]["engine_version"];
}

TEST(CalibrationReport, PlotsHaveRoundLogTicksInsideTheFrame) {
  // the committed example report (examples/calibration): its plots used to label log axes
  // 3.16, 28, 248, 2.2e+03 (five evenly spaced ticks) and clip the last label at the edge
  std::ifstream in(std::string(REGIMEMAP_SOURCE_DIR) + "/examples/calibration/report/report.json");
  ASSERT_TRUE(in.good());
  const nlohmann::json rep = nlohmann::json::parse(in);
  const std::string dir = std::string(REGIMEMAP_TEST_ARTIFACTS) + "/report-ticks";
  calibrate::write_report(rep, dir);
  for (const char* file : {"measured_vs_simulated.svg", "residual_vs_covariate.svg"}) {
    SCOPED_TRACE(file);
    std::ifstream svg(dir + "/" + file);
    const std::string text((std::istreambuf_iterator<char>(svg)), std::istreambuf_iterator<char>());
    // tick labels: x axis (centred under the frame), y axis (right-aligned left of it)
    const std::regex tick(
        "<line x1='([-0-9.e]+)' y1='[-0-9.e]+' x2='[-0-9.e]+' y2='[-0-9.e]+' "
        "stroke='#444'/><text x='[-0-9.e]+' y='[-0-9.e]+' text-anchor='(middle|end)'>"
        "(.*?)</text>");
    int x_ticks = 0, y_ticks = 0;
    // powers of ten, 2 and 5 x 10^n, or linear steps (the residual axis): never 1e+03 or 3.16
    const std::regex round_label(
        "^(1|10|(10|[25]×10)<tspan dy='-6' font-size='9'>-?[0-9]+</tspan>|-?[0-9]*\\.?[0-9]*)$");
    const std::regex uneven("^-?[0-9]*\\.?0*[1-9]*[346789][0-9]*$");
    for (auto it = std::sregex_iterator(text.begin(), text.end(), tick);
         it != std::sregex_iterator(); ++it) {
      const std::string label = (*it)[3];
      EXPECT_TRUE(std::regex_match(label, round_label)) << "tick label " << label;
      EXPECT_FALSE(std::regex_search(label, std::regex("[0-9]e[-+]"))) << label;  // no 1e+03
      if (std::string(file) == "measured_vs_simulated.svg") {  // log-log: 1, 2, 5 only
        EXPECT_FALSE(std::regex_match(label, uneven)) << label;
      }
      if ((*it)[2] == "middle") {
        ++x_ticks;
        const double x = std::stod((*it)[1]);
        EXPECT_GE(x, 70 - 1e-9) << label;
        EXPECT_LE(x, 640 - 34 + 1e-9) << label;  // inside the frame, room for the label
      } else {
        ++y_ticks;
      }
    }
    EXPECT_GE(x_ticks, 2);
    EXPECT_GE(y_ticks, 2);
  }
}

// A powder tester's rows (issue 33 §1): 0.5 mm glass at 3e-3 /s and 1-10 kPa, t* ~ 1e-7 and I ~
// 1e-6, about 1e9 steps per unit strain at their own values. Data and calibration both run
// inside the rate-independent limit; every mapped row says what was simulated, and the probe
// at t*_sim/10, I_sim/3 agrees with its row (declared = true properties).
TEST(Calibration, TesterRowsAreSimulatedInsideTheRateIndependentLimitAndProbed) {
  calibrate::SyntheticSpec s;
  s.declared = *engine::material_preset("glass-0.5mm");
  for (double tau0 : {1000.0, 2500.0, 5000.0, 10000.0})
    s.conditions.push_back({engine::Mode::stress, 0, tau0, 3e-3});
  s.noise = 0.03;
  s.particles = 200;
  s.max_strain = 10;
  s.target_se = 0.04;
  s.seed = 77;
  batch::BatchOptions bo;
  bo.cache_dir = cache_dir();
  bo.jobs = 2;
  const calibrate::Dataset d = calibrate::synthesize(s, bo);
  ASSERT_NE(d.geometry.at("source").find("4 rows simulated inside the rate-independent limit"),
            std::string::npos);
  calibrate::CalibrationOptions o;
  o.particles = 200;
  o.seed = 1;
  o.max_strain = 10;
  o.target_se = 0.04;
  o.jobs = 2;
  o.cache_dir = cache_dir();
  o.candidates = {};
  const json rep = calibrate::run_calibration(d, o);
  calibrate::write_report(rep, std::string(REGIMEMAP_TEST_ARTIFACTS) + "/tester_limit");
  const json& lim = rep["rate_independent_limit"];
  ASSERT_TRUE(lim.is_object()) << rep.dump(1).substr(0, 2000);
  std::printf("%s\n", lim["summary"].get<std::string>().c_str());
  ASSERT_EQ(lim["rows"].size(), 4u);
  for (const json& r : lim["rows"]) {
    EXPECT_LT(r["given"]["tstar"].get<double>(), 1e-6);
    EXPECT_NEAR(r["simulated"]["tstar"].get<double>(), std::pow(1e-3, 1.5), 1e-15);  // Hertz
    EXPECT_NEAR(r["simulated"]["inertial_number"].get<double>(), 1e-2, 1e-9);
  }
  for (const json& r : rep["rows"]) {
    ASSERT_TRUE(r.contains("simulated_at")) << r.dump();
    EXPECT_NEAR(r["simulated_at"]["tstar"].get<double>(), std::pow(1e-3, 1.5), 1e-15);
  }
  const json& probe = lim["probe"];
  ASSERT_TRUE(probe.is_object());
  EXPECT_NEAR(probe["at"]["tstar"].get<double>(), std::pow(1e-3, 1.5) / 10, 1e-15);
  EXPECT_NEAR(probe["at"]["inertial_number"].get<double>(), 1e-2 / 3, 1e-9);
  EXPECT_EQ(probe["line"], 1) << "the probe is the row at the lowest applied stress";
  EXPECT_TRUE(probe["agrees"].get<bool>()) << probe.dump(1);
  EXPECT_LE(rep["runs"].get<int>(), rep["run_budget"].get<int>());
  EXPECT_EQ(rep["budget"]["used"]["limit probe"], 1);
  // the declared friction is the truth: the fit finds it within 2 s.e.
  const double mu = rep["parameters"]["mu"]["value"].get<double>();
  const double mu_se = rep["parameters"]["mu"]["se"].get<double>();
  EXPECT_LT(std::abs(mu - 0.3), 2 * mu_se + 1e-3) << mu << " +- " << mu_se;
}
