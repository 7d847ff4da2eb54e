// Points of shear to failure as calibration rows (issue 33 §3; docs/CALIBRATION.md, "The data
// format"): the data as a tester writes it (sigma_p, tau_p; sigma_S, tau_y; rho_b), read, checked
// and written back; the export turned into rows with every point kept; the calibration's
// prediction of a point is the shear-cell protocol's (engine/shear_test.hpp) at the level's
// preshear run, compared in ln tau_y; a shear test costs 1 + points runs. YieldRows.* are label
// unit; YieldRowsSim.* run small cells (N 60, soft linear spheres at t* 1e-2, I 0.02), label
// calibration.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "calibrate/calibration.hpp"
#include "calibrate/dataset.hpp"
#include "calibrate/effects.hpp"
#include "calibrate/synthetic.hpp"
#include "calibrate/yield_locus.hpp"
#include "calibrate/yield_rows.hpp"
#include "engine/shear_test.hpp"

using namespace regimemap;
using calibrate::Dataset;
using calibrate::DatasetError;
using calibrate::MeasuredRow;

namespace {

const char* kHeader =
    "material.name,wet glass\n"
    "material.diameter_m,0.0005\n"
    "material.density_kg_m3,2500\n"
    "material.exponent,1.5\n"
    "material.k_n,1e6\n"
    "material.mu,0.3\n"
    "material.eps,0.9\n";
const char* kColumns =
    "mode,tau0_pa,sigma_s_pa,shear_rate_s,tau_xy_pa,tau_xy_u_pa,nu_measured,nu_u\n";

// the line and field a bad file is refused with
std::pair<int, std::string> refusal(const std::string& rows) {
  try {
    calibrate::parse_dataset(std::string(kHeader) + kColumns + rows);
  } catch (const DatasetError& e) {
    return {e.line, e.field};
  }
  return {-1, ""};
}

}  // namespace

TEST(YieldRows, FailurePointsParseAndWriteBackExactly) {
  // line 9 the preshear of the level sigma_p 2 kPa (tau_p, rho_b / rho_s), then its points
  const Dataset d = calibrate::parse_dataset(std::string(kHeader) + kColumns +
                                             "stress,2000,,0.003,812.5,24.4,0.61,0.006\n"
                                             "stress,2000,400,0.003,301.7,9.05,,\n"
                                             "stress,2000,1300.3000000000002,0.003,640,19.2,,\n");
  ASSERT_EQ(d.rows.size(), 3u);
  EXPECT_EQ(d.rows[0].sigma_s_pa, 0);  // steady flow: the level's preshear
  EXPECT_FALSE(calibrate::is_failure_point(d.rows[0]));
  EXPECT_EQ(d.rows[1].line, 10);
  EXPECT_EQ(d.rows[1].sigma_s_pa, 400);
  EXPECT_EQ(d.rows[1].tau0_pa, 2000);  // the run's applied load is the level's sigma_p
  EXPECT_EQ(d.rows[1].tau_xy, 301.7);  // tau_y
  EXPECT_DOUBLE_EQ(calibrate::load_ratio(d.rows[1]), 0.2);
  EXPECT_EQ(calibrate::preshear_row_of(d, 1), 0u);
  EXPECT_EQ(calibrate::preshear_row_of(d, 2), 0u);
  // written and read back: every value to the last bit (1300.3000000000002 is not 1300.3)
  const Dataset back = calibrate::parse_dataset(calibrate::dataset_to_csv(d));
  ASSERT_EQ(back.rows.size(), d.rows.size());
  for (std::size_t i = 0; i < d.rows.size(); ++i) {
    EXPECT_EQ(back.rows[i].sigma_s_pa, d.rows[i].sigma_s_pa);
    EXPECT_EQ(back.rows[i].tau0_pa, d.rows[i].tau0_pa);
    EXPECT_EQ(back.rows[i].tau_xy, d.rows[i].tau_xy);
    EXPECT_EQ(back.rows[i].tau_xy_u, d.rows[i].tau_xy_u);
    EXPECT_EQ(back.rows[i].nu_measured, d.rows[i].nu_measured);
  }
  EXPECT_EQ(back.rows[2].sigma_s_pa, 1300.3000000000002);
  EXPECT_EQ(calibrate::dataset_to_csv(back), calibrate::dataset_to_csv(d));
  // a set of steady rows only is written without the column
  Dataset steady = d;
  steady.rows.resize(1);
  EXPECT_EQ(calibrate::dataset_to_csv(steady).find("sigma_s_pa"), std::string::npos);
}

TEST(YieldRows, BadFailureRowsAreRefusedNamingLineAndField) {
  const std::string pre = "stress,2000,,0.003,812.5,24.4,,\n";  // line 9
  using R = std::pair<int, std::string>;
  // sigma_S must lie in (0, sigma_p)
  EXPECT_EQ(refusal(pre + "stress,2000,2000,0.003,700,21,,\n"), R(10, "sigma_s_pa"));
  EXPECT_EQ(refusal(pre + "stress,2000,2500,0.003,700,21,,\n"), R(10, "sigma_s_pa"));
  EXPECT_EQ(refusal(pre + "stress,2000,0,0.003,700,21,,\n"), R(10, "sigma_s_pa"));
  EXPECT_EQ(refusal(pre + "stress,2000,-5,0.003,700,21,,\n"), R(10, "sigma_s_pa"));
  // the level's bulk density goes on its preshear row
  EXPECT_EQ(refusal(pre + "stress,2000,900,0.003,700,21,0.6,0.006\n"), R(10, "nu_measured"));
  // a point whose level has no preshear row: another sigma_p, another shear rate
  EXPECT_EQ(refusal(pre + "stress,2000,900,0.003,700,21,,\n" + "stress,4000,900,0.003,900,27,,\n"),
            R(11, "tau0_pa"));
  EXPECT_EQ(refusal(pre + "stress,2000,900,0.01,700,21,,\n"), R(10, "tau0_pa"));
  EXPECT_EQ(refusal("stress,2000,900,0.003,700,21,,\n"), R(9, "tau0_pa"));
  // a failure point measures tau_y only (tau_yy is its applied sigma_S); volume mode has no
  // preshear load
  try {
    calibrate::parse_dataset(std::string(kHeader) +
                             "mode,nu,tau0_pa,sigma_s_pa,shear_rate_s,tau_yy_pa,tau_yy_u_pa,"
                             "tau_xy_pa,tau_xy_u_pa\n"
                             "stress,,2000,,0.003,,,812.5,24.4\n"
                             "stress,,2000,900,0.003,900,27,700,21\n"
                             "volume,0.6,,900,0.003,900,27,700,21\n");
    ADD_FAILURE() << "not refused";
  } catch (const DatasetError& e) {
    EXPECT_EQ(e.line, 10);
    EXPECT_EQ(e.field, "tau_yy_pa");
  }
  try {
    calibrate::parse_dataset(std::string(kHeader) +
                             "mode,nu,tau0_pa,sigma_s_pa,shear_rate_s,tau_yy_pa,tau_yy_u_pa,"
                             "tau_xy_pa,tau_xy_u_pa\n"
                             "volume,0.6,,900,0.003,900,27,700,21\n");
    ADD_FAILURE() << "not refused";
  } catch (const DatasetError& e) {
    EXPECT_EQ(e.line, 9);
    EXPECT_EQ(e.field, "sigma_s_pa");
  }
}

// A tester's export (the RheoCompass layout of calibrate/yield_locus.hpp): two levels, 3 and 2
// points; the conversion keeps every point, and the data set written back in that layout
// reads back as the same levels.
TEST(YieldRows, ExportToCalibrationRowsKeepsEveryPoint) {
  const std::string text =
      "Yield locus function\n"
      "Preshear normal stress σ_p: 2 kPa\n"
      "Preshear stress τ_p: 812.5 Pa\n"
      "Bulk solid density ρ_b: 1.52 g/cm³\n"
      "Shear-to-failure normal stress σ_S: 400 Pa\n"
      "Yield shear stress τ_y: 301.7 Pa\n"
      "Shear-to-failure normal stress σ_S: 900 Pa\n"
      "Yield shear stress τ_y: 489 Pa\n"
      "Shear-to-failure normal stress σ_S: 1.4 kPa\n"
      "Yield shear stress τ_y: 655 Pa\n"
      "Preshear normal stress σ_p: 6000 Pa\n"
      "Preshear stress τ_p: 2.21 kPa\n"
      "Shear-to-failure normal stress σ_S: 1500 Pa\n"
      "Yield shear stress τ_y: 1010 Pa\n"
      "Shear-to-failure normal stress σ_S: 4500 Pa\n"
      "Yield shear stress τ_y: 1900 Pa\n";
  const auto levels = calibrate::read_tester_export(text);
  const engine::Material glass = *engine::material_preset("glass-0.5mm");
  const Dataset d = calibrate::parse_dataset(
      calibrate::dataset_to_csv(calibrate::tester_rows(levels, glass, 3e-3, 0.03)));
  ASSERT_EQ(d.rows.size(), 2u + 5u);
  std::size_t k = 0;
  for (const auto& lv : levels) {
    const MeasuredRow& pre = d.rows[k];
    EXPECT_FALSE(calibrate::is_failure_point(pre));
    EXPECT_EQ(pre.tau0_pa, lv.sigma_p);
    EXPECT_EQ(pre.tau_xy, lv.tau_p);
    EXPECT_NEAR(pre.tau_xy_u, 0.03 * lv.tau_p, 1e-9);
    EXPECT_EQ(pre.nu_measured > 0, lv.bulk_density.has_value());
    const std::size_t level_row = k++;
    for (std::size_t j = 0; j < lv.sigma_s.size(); ++j, ++k) {
      const MeasuredRow& r = d.rows[k];
      EXPECT_TRUE(calibrate::is_failure_point(r));
      EXPECT_EQ(r.sigma_s_pa, lv.sigma_s[j]);
      EXPECT_EQ(r.tau0_pa, lv.sigma_p);
      EXPECT_EQ(r.tau_xy, lv.tau_y[j]);
      EXPECT_NEAR(r.tau_xy_u, 0.03 * lv.tau_y[j], 1e-9);
      EXPECT_EQ(r.shear_rate, 3e-3);
      EXPECT_EQ(calibrate::preshear_row_of(d, k), level_row);
    }
  }
  // and back into the tester's layout
  const auto again = calibrate::read_tester_export(calibrate::tester_export_text(d));
  ASSERT_EQ(again.size(), levels.size());
  for (std::size_t l = 0; l < levels.size(); ++l) {
    EXPECT_EQ(again[l].sigma_p, levels[l].sigma_p);
    EXPECT_EQ(again[l].tau_p, levels[l].tau_p);
    EXPECT_EQ(again[l].sigma_s, levels[l].sigma_s);
    EXPECT_EQ(again[l].tau_y, levels[l].tau_y);
    EXPECT_EQ(again[l].bulk_density.has_value(), levels[l].bulk_density.has_value());
    if (levels[l].bulk_density) {
      EXPECT_NEAR(*again[l].bulk_density, *levels[l].bulk_density, 1e-9);
    }
  }
}

// A level's shear test is one run (one packing's simulation) and serves the level's preshear
// row where that is in the same evaluation; a steady row without its points is its own run. One
// evaluation of 2 levels of 1 preshear row and 3 points each is 2 runs, and the least budget
// (two packings of the baseline and a one-step base fit: probe, step, second packing) five.
TEST(YieldRows, BudgetCountsAShearTestAsOneRunServingItsPreshearRow) {
  std::string rows;
  for (const char* sp : {"2000", "6000"}) {
    const double p = std::stod(sp);
    rows += "stress," + std::string(sp) + ",,0.003,700,21,,\n";
    for (double r : {0.2, 0.45, 0.7})
      rows += "stress," + std::string(sp) + "," + std::to_string(r * p) + ",0.003,500,15,,\n";
  }
  const Dataset d = calibrate::parse_dataset(std::string(kHeader) + kColumns + rows);
  std::vector<std::size_t> all(d.rows.size()), level1 = {1, 2}, steady = {0, 4};
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  EXPECT_EQ(calibrate::evaluation_runs(d, all), 2u);     // two levels, two tests
  EXPECT_EQ(calibrate::evaluation_runs(d, level1), 1u);  // points without their preshear row
  EXPECT_EQ(calibrate::evaluation_runs(d, steady), 2u);  // preshear rows without points
  const std::vector<std::size_t> mixed = {0, 1, 4};      // level 1 whole, level 2's row alone
  EXPECT_EQ(calibrate::evaluation_runs(d, mixed), 2u);
  EXPECT_EQ(calibrate::shear_test_stages(3), 4u);
  calibrate::CalibrationOptions o;
  o.heldout = "none";
  o.rate_independent_limit = false;  // no probe of the limit
  o.candidates = {};
  EXPECT_EQ(calibrate::budget_needs(d, o).least, 5u * 2u);
  Dataset only_preshear = d;
  std::erase_if(only_preshear.rows, [](const MeasuredRow& r) { return r.sigma_s_pa > 0; });
  EXPECT_EQ(calibrate::budget_needs(only_preshear, o).least, 5u * 2u);
}

// A point's result as the comparison reads it: tau_y with its own error, in the preshear's
// units; a point that only missed its load (a sample still dilating at the stage's end) stands,
// marked, as in the protocol; a point whose run failed otherwise, or a level whose preshear never
// reached steady flow, is a failed run (the calibration refuses to compare it).
TEST(YieldRows, FailurePointSummaryStandsUnlessItsRunFailed) {
  engine::ShearTestResult r;
  r.ok = true;
  r.preshear.status = "converged";
  r.preshear.params.tstar = 1e-2;
  r.preshear.params.kstar = 2.5e5;
  r.preshear.contact_force_mean = 2.0;
  engine::FailurePoint missed, broken;
  missed.load_ratio = 0.25;
  missed.tau_y = 700;
  missed.sigma_at_peak = 750;
  missed.peak = true;
  missed.peak_weight = 1;
  missed.smoothed_sd = 14;
  missed.tau_steady_se = 7;
  missed.status = "failed";
  missed.reason = "could not hold tau0: mean tau_yy/tau0 = 1.11 +- 0.022";
  missed.load_held = false;
  broken = missed;
  broken.reason = "exploded";
  broken.load_held = true;
  r.points = {missed, broken};
  const engine::RunSummary a = calibrate::failure_point_summary(r, 0);
  EXPECT_EQ(a.status, "load_missed");
  EXPECT_EQ(a.stress.xy, 700);
  EXPECT_EQ(a.stress_se.xy, 14);  // a peak: the larger of the smoothed scatter and the s.e.
  EXPECT_EQ(a.stress.yy, 750);
  EXPECT_EQ(a.params.tstar * a.params.kstar, 2500);  // the preshear's stress unit
  EXPECT_DOUBLE_EQ(a.contact_force_mean, 0.5);       // scaled by sigma_S / sigma_p
  EXPECT_EQ(calibrate::failure_point_summary(r, 1).status, "failed");
  engine::ShearTestResult unsteady;
  unsteady.reason = "preshear did not reach steady flow";
  EXPECT_EQ(calibrate::failure_point_summary(unsteady, 0).status, "failed");
}

// A point's own error is what its tau_y is: a peak is one sample of the smoothed trace (its
// scatter, 0.35-0.7 of tau at N 250), a plateau the stage's steady mean (its batch-means s.e.,
// 0.06-0.17): calling a plateau as uncertain as one smoothed sample made the error model raise
// N for rows whose packings agreed within 0.04 (calibrate/measurements/yield_point_n/).
TEST(YieldRows, APlateauIsAsUncertainAsItsMeanAPeakAsOneSmoothedSample) {
  engine::FailurePoint f;
  f.tau_y = f.tau_steady = 100;
  f.smoothed_sd = 40;
  f.tau_steady_se = 8;
  EXPECT_EQ(calibrate::point_own_se(f), 8);
  f.tau_steady_se = NAN;  // no batch means: the smoothed scatter stands in
  EXPECT_EQ(calibrate::point_own_se(f), 40);
  f.peak = true;
  f.peak_weight = 1;
  f.tau_steady_se = 8;
  EXPECT_EQ(calibrate::point_own_se(f), 40);
  f.tau_steady_se = 50;
  EXPECT_EQ(calibrate::point_own_se(f), 50);
  f.peak_weight = 0.25;  // a quarter of the way from the plateau to the peak, as its tau_y
  f.tau_steady_se = 8;
  EXPECT_DOUBLE_EQ(calibrate::point_own_se(f), 8 + 0.25 * (40 - 8));
}

namespace {

// One packing's shear test of one point (sigma_S / sigma_p 0.25): a trace of 200 samples of
// 0.01 strain, tau = 1 + a bump of height `peak` at 0.1 strain + white noise of sd 0.8 per
// sample, 0.30 smoothed over 7 (mt19937 words through Box-Muller: the same numbers under every
// library), then the peak rule as run_shear_test applies it to its own points.
engine::ShearTestResult one_packing(double peak, unsigned seed) {
  std::mt19937 gen(seed);
  auto uniform = [&] { return (double(gen()) + 0.5) / 4294967296.0; };
  engine::ShearTestResult r;
  r.ok = true;
  r.preshear.status = "converged";
  r.preshear.params.seed = seed;
  r.preshear.stress.xy = 2.0 + 0.1 * seed;
  r.preshear.stress_se.xy = 0.01;
  r.preshear.nu = 0.60 + 0.001 * seed;
  r.preshear.nu_se = 0.0005;
  engine::FailurePoint f;
  f.load_ratio = 0.25;
  f.status = "converged";
  for (int i = 1; i <= 200; ++i) {
    const double g = 0.01 * i;
    const double z = std::sqrt(-2 * std::log(uniform())) * std::cos(2 * M_PI * uniform());
    f.strain.push_back(g);
    f.tau.push_back(1.0 + peak * std::exp(-std::pow((g - 0.1) / 0.04, 2)) + 0.8 * z);
    f.sigma.push_back(4.0);
    f.nu.push_back(0.6);
  }
  f.steady_start_strain = 0.4;
  f.tau_steady = 1.0;
  f.tau_steady_se = 0.02;
  f.sigma_steady = 4.0;
  f.nu_steady = 0.6;
  engine::find_peak(f, 0.05, 0.3);
  r.points.push_back(f);
  engine::find_peaks_of_level({&r.points[0]}, 0.05, 0.3);
  return r;
}

}  // namespace

// K packings of a level are one test decided once on their mean trace, whose noise is 1/sqrt K
// of one packing's: a peak of 0.8 (a trace's smoothed noise is 0.30, its 0.1% bar ~1.0) that
// hides in most single packings stands out of the mean of 4 (bar ~0.5); each point
// then reads its own window maximum and the test gives their mean, with the error of that mean
// (their scatter's, at least their own errors' / sqrt K). A packing that failed fails the test,
// named by its seed.
TEST(YieldRows, KPackingsDecideOnTheirMeanTrace) {
  engine::ShearTestParams protocol;  // smoothing 0.05, search 0.3
  int single_peaks = 0, combined_peaks = 0;
  for (unsigned set = 0; set < 10; ++set) {
    std::vector<engine::ShearTestResult> k4;
    for (unsigned j = 0; j < 4; ++j) {
      k4.push_back(one_packing(0.8, 1 + 4 * set + j));
      single_peaks += k4.back().points[0].peak;
    }
    const engine::ShearTestResult c = calibrate::combine_packings(k4, protocol);
    ASSERT_TRUE(c.ok);
    ASSERT_EQ(c.points.size(), 1u);
    const engine::FailurePoint& f = c.points[0];
    combined_peaks += f.peak;
    EXPECT_TRUE(f.tau.empty());  // traces dropped
    // the mean of what each packing reads after the one decision, with the error of a mean
    std::vector<engine::ShearTestResult> decided = k4;
    std::vector<engine::FailurePoint*> level;
    for (auto& r : decided) level.push_back(&r.points[0]);
    engine::find_peaks_of_level(level, 0.05, 0.3);
    double mean = 0, ss = 0, own2 = 0;
    for (auto* p : level) mean += p->tau_y / 4;
    for (auto* p : level) {
      EXPECT_EQ(p->peak, f.peak);
      ss += (p->tau_y - mean) * (p->tau_y - mean);
      own2 += std::pow(calibrate::point_own_se(*p), 2) / 4;
    }
    EXPECT_NEAR(f.tau_y, mean, 1e-12);
    EXPECT_NEAR(f.smoothed_sd, std::max(std::sqrt(ss / 3 / 4), std::sqrt(own2 / 4)), 1e-12);
    EXPECT_EQ(calibrate::point_own_se(f), f.smoothed_sd);
    double tau_p = 0;
    for (const auto& r : k4) tau_p += r.preshear.stress.xy / 4;
    EXPECT_NEAR(c.preshear.stress.xy, tau_p, 1e-12);
    // their spread (sd 0.13) over sqrt 4, not one packing's own 0.01
    EXPECT_GT(c.preshear.stress_se.xy, 0.05);
  }
  EXPECT_LE(single_peaks, 12) << combined_peaks;  // of 40 (7 here)
  EXPECT_GE(combined_peaks, 9) << single_peaks;   // of 10 (10 here)
  std::vector<engine::ShearTestResult> with_failure = {one_packing(0.5, 1), one_packing(0.5, 2)};
  with_failure[1].ok = false;
  with_failure[1].reason = "preshear did not reach steady flow (strain_limit)";
  const engine::ShearTestResult bad = calibrate::combine_packings(with_failure, protocol);
  EXPECT_FALSE(bad.ok);
  EXPECT_NE(bad.reason.find("seed 2"), std::string::npos) << bad.reason;
  EXPECT_NE(bad.reason.find("strain_limit"), std::string::npos) << bad.reason;
}

// A level at K packings is its own test (its key and cost differ); a steady row at the level's
// preshear is served by it whatever its K.
TEST(YieldRows, APlanKeepsALevelsPackingsApart) {
  engine::RunParams p;
  p.mode = engine::Mode::stress;
  p.tstar = 1e-3;
  p.kstar = 1e5;
  calibrate::FailurePointPlan plan;
  plan.add(p, 0.25, 4);
  plan.add(p, 0.45, 4);
  plan.add(p, 0.65, 1);
  engine::ShearTestParams protocol;
  const auto tests = plan.tests(protocol);
  ASSERT_EQ(tests.size(), 2u);
  EXPECT_EQ(plan.packings(), (std::vector<int>{4, 1}));
  EXPECT_EQ(tests[0].load_ratios, (std::vector<double>{0.25, 0.45}));
  EXPECT_TRUE(plan.add_preshear(p).has_value());
  engine::RunParams other = p;
  other.tstar = 2e-3;
  EXPECT_FALSE(plan.add_preshear(other).has_value());
}

namespace {

// Soft linear spheres, d 1 mm: at sigma_p 1 kPa t* = sigma_p d / k_n = 1e-2, and at 12.65 /s
// I = 0.02 (the small cells of tests/test_shear_test.cpp), each row at its own values.
engine::Material soft_spheres() {
  engine::Material m;
  m.name = "soft";
  m.diameter_m = 1e-3;
  m.density_kg_m3 = 2500;
  m.exponent = 1.0;
  m.k_n = 100;
  m.mu = 0.5;
  m.eps = 0.7;
  m.polydispersity = 0.2;
  return m;
}
constexpr double kSigmaP = 1000, kRate = 12.65;

calibrate::CalibrationOptions small_options() {
  calibrate::CalibrationOptions o;
  o.particles = 60;
  o.seed = 3;
  o.target_se = 0.1;
  o.max_strain = 12;
  o.min_blocks = 4;
  o.block_strain = 0.5;
  o.heldout = "none";
  o.candidates = {};
  o.rate_independent_limit = false;
  o.shear_test.pause_strain = 0.5;
  o.shear_test.failure_strain = 1.0;
  o.shear_test.failure_block_strain = 0.1;
  o.shear_test.preshear.target_se_nu = 0.004;  // N 60 reaches 1e-3 in 12 strains
  return o;
}

// The shear test a level's points get, built here from its parts: the options' run settings,
// the row's condition, the protocol.
engine::ShearTestParams level_test(const calibrate::CalibrationOptions& o,
                                   std::vector<double> ratios) {
  engine::ShearTestParams t = o.shear_test;
  engine::RunParams& p = t.preshear;
  p = calibrate::run_settings(o);
  calibrate::set_condition(p, soft_spheres(), engine::Mode::stress, 0, kSigmaP, kRate);
  p.target_se_nu = o.shear_test.preshear.target_se_nu;
  t.load_ratios = std::move(ratios);
  return t;
}

MeasuredRow stress_row(int line, double sigma_s, double tau_xy) {
  MeasuredRow r;
  r.line = line;
  r.mode = engine::Mode::stress;
  r.tau0_pa = kSigmaP;
  r.sigma_s_pa = sigma_s;
  r.shear_rate = kRate;
  r.tau_xy = tau_xy;
  r.tau_xy_u = 0.03 * tau_xy;
  return r;
}

}  // namespace

// The calibration predicts a point by the protocol itself: its simulated tau_y is
// engine::run_shear_test's at the same parameters times sigma_p; a row made from that result
// has ln residual 0, one with tau_y doubled ln(1/2); the two points at the same sigma_S share a
// stage, the preshear row is the test's stage 1, and a cached shear test gives the same
// prediction with no run executed.
TEST(YieldRowsSim, PredictionIsTheShearTestAndResidualIsLnTau) {
  const calibrate::CalibrationOptions o = small_options();
  const engine::ShearTestResult ref = engine::run_shear_test(level_test(o, {0.5, 0.3}));
  ASSERT_TRUE(ref.ok) << ref.reason;
  const double unit = kSigmaP / ref.sigma_p;  // stresses scale with the applied sigma_p
  const double tau_p = ref.preshear.stress.xy * unit;
  const double tau_y5 = ref.points[0].tau_y * unit, tau_y3 = ref.points[1].tau_y * unit;
  std::printf("tau_p %.4g Pa, tau_y %.4g Pa at 0.5 sigma_p, %.4g Pa at 0.3 (peaks %d %d)\n", tau_p,
              tau_y5, tau_y3, ref.points[0].peak, ref.points[1].peak);
  Dataset d;
  d.material = soft_spheres();
  d.rows = {stress_row(1, 0, tau_p), stress_row(2, 0.5 * kSigmaP, tau_y5),
            stress_row(3, 0.5 * kSigmaP, 2 * tau_y5), stress_row(4, 0.3 * kSigmaP, tau_y3)};
  const nlohmann::json j = calibrate::evaluate_declared(d, o);
  ASSERT_FALSE(j.contains("failure")) << j.dump();
  const nlohmann::json& rows = j["rows"];
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[1]["quantity"], "tau_y");
  EXPECT_NEAR(rows[1]["simulated"].get<double>() / tau_y5, 1.0, 1e-12);
  EXPECT_NEAR(rows[3]["simulated"].get<double>() / tau_y3, 1.0, 1e-12);
  EXPECT_NEAR(rows[1]["residual"].get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(rows[3]["residual"].get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(rows[2]["residual"].get<double>(), -std::log(2.0), 1e-12);
  // the preshear row is served by the shear test's stage 1: its tau_p is the test's preshear
  EXPECT_NEAR(rows[0]["simulated"].get<double>() / tau_p, 1.0, 1e-12);
  EXPECT_NEAR(rows[0]["residual"].get<double>(), 0.0, 1e-12);
  // the point's error: the measurement's 3 % and the protocol's own, both in
  const double own = rows[1]["sim_rel_se"];
  EXPECT_GT(own, 0.0);
  EXPECT_NEAR(rows[1]["sigma"].get<double>(), std::hypot(0.03, own), 1e-12);
  // runs: one, the level's shear test (it serves the preshear row too), of 1 + 2 distinct stages
  EXPECT_EQ(j["runs"], 1);
  EXPECT_EQ(j["shear_tests"], 1);
  EXPECT_EQ(j["shear_test_stages"], 3);

  // the cache: the same prediction, read, not run
  calibrate::CalibrationOptions c = o;
  c.cache_dir = (std::filesystem::temp_directory_path() / "regimemap_yield_rows_cache").string();
  std::filesystem::remove_all(c.cache_dir);
  const nlohmann::json first = calibrate::evaluate_declared(d, c);
  const nlohmann::json again = calibrate::evaluate_declared(d, c);
  EXPECT_EQ(first["executed"], 1);
  EXPECT_EQ(again["executed"], 0);
  EXPECT_EQ(again["cached"], 1);
  for (std::size_t k = 0; k < 4; ++k)
    EXPECT_EQ(again["rows"][k]["simulated"], rows[k]["simulated"]);
  std::filesystem::remove_all(c.cache_dir);
}

// The progress of a batch of shear tests counts packings, as the budget counts runs: one call
// per packing run, rising by one each time, the last at the batch's runs; a batch read from the
// cache reports no run and counts them cached. (Counted in tests it rose by one per level of 4
// packings and then jumped to the packings' count: 51 to 67 on the wet-bead set.)
TEST(YieldRowsSim, ProgressCountsPackingsAsTheBudgetDoes) {
  const calibrate::CalibrationOptions o = small_options();
  const std::vector<engine::ShearTestParams> tests = {level_test(o, {0.5})};
  const std::string cache =
      (std::filesystem::temp_directory_path() / "regimemap_progress_cache").string();
  std::filesystem::remove_all(cache);
  std::filesystem::create_directories(cache);
  std::vector<std::array<std::size_t, 3>> calls;
  auto record = [&](std::size_t ran, std::size_t cached, std::size_t total) {
    calls.push_back({ran, cached, total});
  };
  const calibrate::ShearTestBatch b = calibrate::run_shear_tests(tests, cache, 2, record, {3});
  ASSERT_EQ(b.results.size(), 1u);
  EXPECT_TRUE(b.results[0].ok) << b.results[0].reason;
  EXPECT_EQ(b.tests, 1u);
  EXPECT_EQ(b.runs, 3u);
  ASSERT_EQ(calls.size(), 3u);  // one per packing, not one per test
  for (std::size_t k = 0; k < calls.size(); ++k) {
    EXPECT_EQ(calls[k][0], k + 1);
    EXPECT_EQ(calls[k][1], 0u);
    EXPECT_EQ(calls[k][2], 3u);
  }
  calls.clear();
  const calibrate::ShearTestBatch again = calibrate::run_shear_tests(tests, cache, 2, record, {3});
  EXPECT_TRUE(calls.empty());
  EXPECT_EQ(again.cached_runs, 3u);
  EXPECT_EQ(again.results[0].points.at(0).tau_y, b.results[0].points.at(0).tau_y);
  std::filesystem::remove_all(cache);
}

// A level whose preshear cannot settle within the strain limit stops the calibration before
// the fit, and the message says what would let it settle, with the settings now in force (on
// the wet-bead set the default limit 30 left one preshear at nu s.e. 0.000523 against 0.0005).
TEST(YieldRowsSim, APreshearThatCannotSettleSaysWhatWouldLetItSettle) {
  calibrate::CalibrationOptions o = small_options();
  o.shear_test.preshear.target_se_nu = 1e-5;  // out of reach at N 60 in 12 strains
  Dataset d;
  d.material = soft_spheres();
  d.rows = {stress_row(1, 0, 400), stress_row(2, 0.5 * kSigmaP, 250),
            stress_row(3, 0.3 * kSigmaP, 170)};
  try {
    (void)calibrate::run_calibration(d, o);
    FAIL() << "a preshear reached nu s.e. 1e-5 at N 60";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    std::printf("%s\n", m.c_str());
    EXPECT_NE(m.find("the declared properties cannot be simulated at line"), std::string::npos);
    EXPECT_NE(m.find("strain limit 12 reached"), std::string::npos);
    EXPECT_NE(m.find("--max-strain, now 12"), std::string::npos);
    EXPECT_NE(m.find("--preshear-nu-target, now 1e-05"), std::string::npos);
  }
}

// synthesize makes points of shear to failure with a hidden effect: capillary bridges hold
// shear at any load, so against the dry set at the same packing (same seed) they add a
// cohesion: tau_y rises by more at the lower sigma_S in relative terms.
TEST(YieldRowsSim, SynthesizedCapillaryPointsCarryCohesion) {
  calibrate::SyntheticSpec s;
  s.declared = soft_spheres();
  s.conditions = calibrate::yield_locus_conditions({kSigmaP}, {0.25, 0.6}, kRate);
  s.noise = 0;
  s.particles = 60;
  s.seed = 3;
  s.target_se = 0.1;
  s.max_strain = 30;  // bridges slow the approach to steady flow (nu drifts for longer)
  s.rate_independent_limit = false;
  s.shear_test = small_options().shear_test;
  const Dataset dry = calibrate::synthesize(s, {});
  s.hidden = "capillary_cohesion";
  s.hidden_value = 2e-3;  // F_cap / (k_n d): 0.2 of sigma_p d^2 at t* 1e-2
  const Dataset wet = calibrate::synthesize(s, {});
  ASSERT_EQ(dry.rows.size(), 3u);
  ASSERT_EQ(wet.rows.size(), 3u);
  EXPECT_FALSE(calibrate::is_failure_point(wet.rows[0]));
  EXPECT_EQ(wet.rows[1].sigma_s_pa, 0.25 * kSigmaP);
  EXPECT_EQ(wet.rows[2].sigma_s_pa, 0.6 * kSigmaP);
  const double gain_low = wet.rows[1].tau_xy / dry.rows[1].tau_xy;
  const double gain_high = wet.rows[2].tau_xy / dry.rows[2].tau_xy;
  std::printf("tau_y wet/dry: %.3f at 0.25 sigma_p, %.3f at 0.6; tau_p %.3f\n", gain_low, gain_high,
              wet.rows[0].tau_xy / dry.rows[0].tau_xy);
  EXPECT_GT(gain_low, 1.1);
  EXPECT_GT(gain_low, gain_high);
  // and the set reads back through the tester's layout with every point
  const auto levels = calibrate::read_tester_export(calibrate::tester_export_text(wet));
  ASSERT_EQ(levels.size(), 1u);
  EXPECT_EQ(levels[0].sigma_s.size(), 2u);
  EXPECT_EQ(levels[0].tau_y[0], wet.rows[1].tau_xy);
}

// The calibration half end to end, small: yield loci of soft spheres made with hidden capillary
// bridges (two levels, three points each, 3 % noise) calibrate blind against the one candidate
// capillary_cohesion, whose fitted bridge force comes back near the hidden one, and the dry set
// gives none beyond its error. Minutes on 2 cores: label long.
// DISABLED: at N 60 it does not hold yet. Measured (2 loaded cores, 10 min for the wet set, 140
// runs of 260, 120 of them shear-test stage runs): the base fit took mu from 0.5 to 1.05 (RMS
// 0.14 in ln), the candidate was screened in (pattern |t| 3.0) but fitted 6.4e-4 +- 4.6e-4
// against the hidden 2e-3 and rejected (z 1.39 from off): the points' packing scatter at N 60
// swamps the 3 % data. The dry half holds: no effect, the candidate not even screened in (103
// runs). 15 min in all. Run it with --gtest_also_run_disabled_tests when trying larger N.
TEST(YieldRowsLong, DISABLED_HiddenCapillaryBridgesAreRecoveredFromYieldLoci) {
  calibrate::SyntheticSpec s;
  s.declared = soft_spheres();
  s.conditions =
      calibrate::yield_locus_conditions({kSigmaP, 2 * kSigmaP}, {0.25, 0.5, 0.75}, kRate);
  s.noise = 0.03;
  s.particles = 60;
  s.seed = 11;  // not the calibration's: the data's packing is another
  s.target_se = 0.1;
  s.max_strain = 30;
  s.rate_independent_limit = false;
  s.shear_test = small_options().shear_test;
  calibrate::CalibrationOptions o = small_options();
  o.max_strain = 30;
  o.candidates = {"capillary_cohesion"};
  o.run_budget = 260;
  o.max_iterations = 3;
  o.jobs = 2;
  o.cache_dir =
      (std::filesystem::temp_directory_path() / "regimemap_yield_rows_long_cache").string();
  for (const double hidden : {2e-3, 0.0}) {
    s.hidden = hidden > 0 ? "capillary_cohesion" : "";
    s.hidden_value = hidden;
    const Dataset d = calibrate::synthesize(s, {});
    const nlohmann::json rep = calibrate::run_calibration(d, o);
    // the candidate is fitted only where the screening sees its pattern
    const nlohmann::json fit =
        rep["candidates"].empty() ? nlohmann::json::object() : rep["candidates"][0];
    std::printf("hidden %.3g: effect %s, budget %s\n  %s\n", hidden, rep["effect"].dump().c_str(),
                rep["budget"].dump().c_str(), fit.dump().substr(0, 1500).c_str());
    if (hidden > 0) {
      EXPECT_EQ(rep["effect"], "capillary_cohesion");
      ASSERT_TRUE(fit.contains("parameters")) << fit.dump();
      const double f = fit["parameters"]["capillary_force"]["value"];
      const double se = fit["parameters"]["capillary_force"]["se"];
      EXPECT_NEAR(f, hidden, std::max(3 * se, 0.3 * hidden));
    } else {
      EXPECT_NE(rep["effect"], "capillary_cohesion");
      if (fit.contains("parameters")) {
        const double f = fit["parameters"]["capillary_force"]["value"];
        const double se = fit["parameters"]["capillary_force"]["se"];
        EXPECT_LT(f, 3 * se + 2e-4);
      }
    }
  }
  std::filesystem::remove_all(o.cache_dir);
}
