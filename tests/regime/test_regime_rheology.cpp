// mu(I) and phi(I) fits on constructed summaries with a known law and known noise: the fit
// must recover the law within its own errors, its chi2/dof must be near 1, and the replica
// scatter must widen the errors when it exceeds the batch-means errors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <random>

#include "regime/regime_json.hpp"
#include "regime/rheology.hpp"

using namespace regimemap;
using regime::RheologySpec;

namespace {

struct Law {
  double mu_s = 0.38, mu_2 = 0.64, i0 = 0.28;  // mu = tau_xy/tau_yy
  double phi_c = 0.585, b = 0.3, beta = 1.0;
  double mu(double i) const { return mu_s + (mu_2 - mu_s) / (1 + i0 / i); }
  double phi(double i) const { return phi_c - b * std::pow(i, beta); }
};

// Summaries for a plan: the law plus Gaussian noise of `scatter` times the stated s.e.
std::vector<engine::RunSummary> constructed(const regime::MapPlan& plan, const Law& law,
                                            double se_mu, double se_nu, double scatter,
                                            unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<engine::RunSummary> out;
  for (const engine::RunParams& p : plan.runs) {
    engine::RunSummary s;
    s.params = p;
    s.status = "converged";
    const double tau_yy = p.tstar * p.kstar;  // the applied stress, simulation units
    const double inum = 1.0 / std::sqrt(tau_yy);
    const double mu = law.mu(inum) + scatter * se_mu * g(rng);
    s.stress.yy = tau_yy;
    s.stress.xx = s.stress.zz = tau_yy;  // p = tau_yy: mu_p = mu
    s.stress.xy = mu * tau_yy;
    s.stress_se.yy = 1e-4 * tau_yy;
    s.stress_se.xx = s.stress_se.zz = 1e-4 * tau_yy;
    s.stress_se.xy = se_mu * tau_yy;
    s.stress_ratio = mu;
    s.stress_ratio_se = se_mu;
    s.nu = law.phi(inum) + scatter * se_nu * g(rng);
    s.nu_se = se_nu;
    s.inertial_number = inum;
    s.coordination = 4;
    out.push_back(s);
  }
  return out;
}

RheologySpec sweep(int count, int replicas) {
  RheologySpec s;
  s.tstar = 1e-4;
  s.by_inertial_number = true;
  s.lo = 0.003;
  s.hi = 0.3;
  s.count = count;
  s.replicas = replicas;
  s.base.mode = engine::Mode::stress;
  return s;
}

}  // namespace

TEST(Rheology, SweepInInertialNumberPlansKstarOneOverTstarISquared) {
  const RheologySpec s = sweep(5, 2);
  const regime::MapPlan plan = regime::plan_rheology(s);
  ASSERT_EQ(plan.kstars.size(), 5u);
  ASSERT_EQ(plan.runs.size(), 10u);
  EXPECT_NEAR(plan.kstars.front(), 1.0 / (1e-4 * 0.09), 1e-6 * plan.kstars.front());
  EXPECT_NEAR(plan.kstars.back(), 1.0 / (1e-4 * 9e-6), 1e-6 * plan.kstars.back());
  for (const engine::RunParams& p : plan.runs) {
    EXPECT_EQ(p.mode, engine::Mode::stress);
    EXPECT_DOUBLE_EQ(p.tstar, 1e-4);
  }
  // the same sweep given in k* plans the same runs (and so the same keys)
  RheologySpec k = s;
  k.by_inertial_number = false;
  k.lo = plan.kstars.front();
  k.hi = plan.kstars.back();
  const regime::MapPlan kp = regime::plan_rheology(k);
  ASSERT_EQ(kp.kstars.size(), plan.kstars.size());
  for (std::size_t i = 0; i < kp.kstars.size(); ++i) EXPECT_EQ(kp.kstars[i], plan.kstars[i]);
}

TEST(Rheology, OneLevelRunsOnlyItsReplicas) {
  // a single level (the collapse and finite-size checks) runs R runs, not a map column's
  // k* neighbours too
  RheologySpec s = sweep(1, 2);
  s.lo = s.hi = 0.03;
  const regime::MapPlan plan = regime::plan_rheology(s);
  ASSERT_EQ(plan.runs.size(), 2u);
  EXPECT_FALSE(plan.extended);
  EXPECT_NEAR(plan.runs[0].kstar, 1.0 / (1e-4 * 9e-4), 1e-3);
  EXPECT_EQ(plan.runs[0].kstar, plan.runs[1].kstar);
  EXPECT_NE(plan.runs[0].seed, plan.runs[1].seed);
  const regime::RheologyReport r =
      regime::fit_rheology(s, plan, std::vector<engine::RunSummary>(2));
  EXPECT_EQ(r.levels.size(), 1u);
}

TEST(Rheology, BadSweepsNameTheirField) {
  auto field = [](RheologySpec s) {
    try {
      regime::plan_rheology(s);
    } catch (const engine::ParamError& e) {
      return e.field;
    }
    return std::string("none");
  };
  RheologySpec s = sweep(5, 2);
  s.tstar = 0.2;
  EXPECT_EQ(field(s), "tstar");
  s = sweep(5, 2);
  s.lo = -1;
  EXPECT_EQ(field(s), "inertial");
  s = sweep(5, 2);
  s.hi = 50;
  EXPECT_EQ(field(s), "inertial");
  s = sweep(5, 2);
  s.by_inertial_number = false;
  s.lo = 1e6;
  s.hi = 1e5;
  EXPECT_EQ(field(s), "kstar");
  s = sweep(5, 9);
  EXPECT_EQ(field(s), "replicas");
}

TEST(Rheology, FitsRecoverAKnownLawWithinTheirErrors) {
  // 8 levels, 3 replicas, noise as stated: every parameter within 3 s.e., chi2/dof sane
  const RheologySpec s = sweep(8, 3);
  const regime::MapPlan plan = regime::plan_rheology(s);
  Law law;
  law.beta = 0.8;
  int inside = 0, total = 0, small_p = 0, band_inside = 0, band_total = 0;
  double chi2 = 0, p_sum = 0;
  int dof = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const auto sums = constructed(plan, law, 0.004, 4e-4, 1.0, seed);
    const regime::RheologyReport r = regime::fit_rheology(s, plan, sums);
    ASSERT_TRUE(r.mu_fit.ok) << r.mu_fit.why_not;
    ASSERT_TRUE(r.phi_fit.ok) << r.phi_fit.why_not;
    ASSERT_EQ(r.levels.size(), 8u);
    EXPECT_LT(r.levels.front().inertial_number, r.levels.back().inertial_number);
    const std::pair<const regime::RheologyFit*, std::vector<std::pair<const char*, double>>>
        checks[] = {{&r.mu_fit, {{"mu_s", law.mu_s}, {"mu_2", law.mu_2}, {"I_0", law.i0}}},
                    {&r.phi_fit, {{"phi_c", law.phi_c}, {"b", law.b}, {"beta", law.beta}}}};
    for (const auto& [fit, truth] : checks)
      for (const auto& [name, value] : truth) {
        const regime::FitParameter* p = fit->find(name);
        ASSERT_NE(p, nullptr) << name;
        ASSERT_GT(p->se, 0) << name;
        ++total;
        inside += std::abs(p->value - value) < 2 * p->se;
      }
    chi2 += r.phi_fit.chi2 + r.mu_fit.chi2;
    dof += r.phi_fit.dof + r.mu_fit.dof;
    // the law's band: the truth within 2 s.e. of the fitted law along the whole range
    for (const auto& [fit, truth] :
         {std::pair<const regime::RheologyFit*, std::function<double(double)>>{
              &r.mu_fit, [&](double i) { return law.mu(i); }},
          {&r.phi_fit, [&](double i) { return law.phi(i); }}}) {
      ASSERT_EQ(fit->band.size(), 33u);
      EXPECT_NEAR(fit->band.front().inertial_number, r.levels.front().inertial_number, 1e-12);
      EXPECT_NEAR(fit->band.back().inertial_number, r.levels.back().inertial_number, 1e-12);
      for (const auto& b : fit->band) {
        ASSERT_GT(b.se, 0);
        ++band_total;
        band_inside += std::abs(b.value - truth(b.inertial_number)) < 2 * b.se;
      }
    }
    for (const regime::RheologyFit* f : {&r.phi_fit, &r.mu_fit}) {
      ASSERT_GT(f->chi2_p_value, 0);
      ASSERT_LT(f->chi2_p_value, 1);
      p_sum += f->chi2_p_value;
      small_p += f->chi2_p_value < 0.05;
    }
  }
  // with the right law and right errors the p-values are about uniform: mean 0.5 (s.d. of the
  // mean of 40: 0.046), about 2 of 40 below 0.05
  EXPECT_NEAR(p_sum / 40, 0.5, 0.15);
  // a band that ignored the parameters' correlations would be far too wide or too narrow
  EXPECT_GE(band_inside, 0.8 * band_total) << band_inside << " of " << band_total;
  EXPECT_LE(band_inside, 0.995 * band_total) << band_inside << " of " << band_total;
  EXPECT_LE(small_p, 8);
  // 2 s.e. covers ~95% of a Gaussian (a little less at these dof, since s.e. are not rescaled
  // below chi2/dof = 1): over 120 parameters at least 85%
  EXPECT_GE(inside, 0.85 * total) << inside << " of " << total;
  EXPECT_NEAR(chi2 / dof, 1.0, 0.35);
}

TEST(Rheology, LawErrorMeasuresTheScatterTheLawLeaves) {
  // each level shifted by its own Gaussian offset of s.d. sigma (shared by its replicas: what a
  // law that misses the data looks like): law_error recovers sigma; without offsets it is ~0
  const RheologySpec s = sweep(8, 2);
  const regime::MapPlan plan = regime::plan_rheology(s);
  Law law;
  law.beta = 0.8;
  const double se_nu = 3e-4, level_se = se_nu / std::sqrt(2.0), sigma = 4 * level_se;
  std::vector<double> with, without;
  for (unsigned seed = 1; seed <= 25; ++seed) {
    auto sums = constructed(plan, law, 0.004, se_nu, 1.0, seed);
    const regime::RheologyReport clean = regime::fit_rheology(s, plan, sums);
    ASSERT_TRUE(clean.phi_fit.ok);
    without.push_back(clean.phi_fit.law_error);
    std::mt19937_64 rng(1000 + seed);
    std::normal_distribution<double> g(0, sigma);
    std::map<double, double> offset;
    for (auto& run : sums) {
      if (!offset.count(run.params.kstar)) offset[run.params.kstar] = g(rng);
      run.nu += offset[run.params.kstar];
    }
    const regime::RheologyReport shifted = regime::fit_rheology(s, plan, sums);
    ASSERT_TRUE(shifted.phi_fit.ok);
    with.push_back(shifted.phi_fit.law_error);
  }
  std::sort(with.begin(), with.end());
  std::sort(without.begin(), without.end());
  // medians: 5 dof per fit, so one fit's estimate scatters by ~30 %; the median of 25 by less
  EXPECT_GT(with[12], 0.7 * sigma) << with[12];
  EXPECT_LT(with[12], 1.3 * sigma) << with[12];
  EXPECT_LT(without[12], 0.5 * level_se) << without[12];
  EXPECT_EQ(without.front(), 0.0);  // chi2/dof <= 1: no law error
}

TEST(Rheology, ReplicaScatterWidensTheErrors) {
  // runs that scatter 3x their batch-means errors: the level errors follow the scatter, so the
  // fit stays adequate and its s.e. grow about 3x
  const RheologySpec s = sweep(6, 4);
  const regime::MapPlan plan = regime::plan_rheology(s);
  const Law law;
  const auto honest = constructed(plan, law, 0.004, 4e-4, 1.0, 7);
  const auto scattered = constructed(plan, law, 0.004, 4e-4, 3.0, 7);
  const regime::RheologyReport a = regime::fit_rheology(s, plan, honest);
  const regime::RheologyReport b = regime::fit_rheology(s, plan, scattered);
  EXPECT_GT(b.scatter.nu, 2.0);
  EXPECT_LT(a.scatter.nu, 1.6);
  ASSERT_TRUE(a.phi_linear_fit.ok && b.phi_linear_fit.ok);
  EXPECT_LT(b.phi_linear_fit.chi2_per_dof, 3.0);
  const double ratio = b.phi_linear_fit.find("phi_c")->se / a.phi_linear_fit.find("phi_c")->se;
  EXPECT_GT(ratio, 2.0);
  EXPECT_LT(ratio, 5.0);
}

TEST(Rheology, AWrongLawFailsItsChiSquare) {
  // phi linear fitted to data with beta = 0.5: chi2/dof far above 1, while beta free is adequate
  const RheologySpec s = sweep(8, 2);
  const regime::MapPlan plan = regime::plan_rheology(s);
  Law law;
  law.beta = 0.5;
  const auto sums = constructed(plan, law, 0.004, 3e-4, 1.0, 3);
  const regime::RheologyReport r = regime::fit_rheology(s, plan, sums);
  ASSERT_TRUE(r.phi_fit.ok && r.phi_linear_fit.ok);
  EXPECT_GT(r.phi_linear_fit.chi2_per_dof, 10.0);
  EXPECT_LT(r.phi_linear_fit.chi2_p_value, 1e-6);
  // the wrong law's misfit as a scatter in phi: several times the level errors (3e-4 / sqrt 2)
  EXPECT_GT(r.phi_linear_fit.law_error, 5 * 3e-4 / std::sqrt(2.0));
  EXPECT_LT(r.phi_fit.chi2_per_dof, 3.0);
  EXPECT_NEAR(r.phi_fit.find("beta")->value, 0.5, 3 * r.phi_fit.find("beta")->se);
}

TEST(Rheology, FailedRunsAreCountedAndLeftOutAndTooFewLevelsSaySo) {
  const RheologySpec s = sweep(3, 1);
  const regime::MapPlan plan = regime::plan_rheology(s);
  auto sums = constructed(plan, Law{}, 0.004, 4e-4, 1.0, 1);
  sums[0].status = "failed";
  const regime::RheologyReport r = regime::fit_rheology(s, plan, sums);
  int failed = 0;
  for (const auto& l : r.levels) failed += l.failed;
  EXPECT_EQ(failed, 1);
  EXPECT_FALSE(r.mu_fit.ok);
  EXPECT_NE(r.mu_fit.why_not.find("4 or more levels"), std::string::npos) << r.mu_fit.why_not;
  EXPECT_FALSE(r.phi_linear_fit.ok);  // two usable levels
  const nlohmann::json j = regime::rheology_to_json(r);
  EXPECT_EQ(j["fits"]["mu"]["ok"], false);
  EXPECT_EQ(j["levels"].size(), 3u);
  EXPECT_FALSE(j["notes"].empty());
  // published values carry their citation and say whether they were checked
  ASSERT_FALSE(j["published"].empty());
  for (const auto& p : j["published"]) {
    EXPECT_FALSE(p["citation"].get<std::string>().empty());
    EXPECT_TRUE(p.contains("checked_against_source_text"));
  }
}
