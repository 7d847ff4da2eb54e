// The regime classifier on constructed run summaries (DESIGN section 4): slopes of the elastic
// stress scaling near 0, -1/2 and -1 (Campbell 2002), the uncertain band, one-sided ends, failed
// neighbours, the controlled-stress rule, replicas (the s.e. from the scatter between
// independent packings) and Student-t confidences reported to 3 significant figures.
#include <gtest/gtest.h>

#include <cmath>

#include "regime/classifier.hpp"
#include "regime/regime_json.hpp"

using namespace regimemap;
using namespace regimemap::regime;
using engine::RunSummary;

namespace {

const double kR = std::sqrt(10.0);

// A converged volume-mode run whose elastic-scaled stress follows tau^ = 0.01 K^^slope, with
// relative s.e. rel on tau_yy; n is the contact-law exponent.
RunSummary run(double kstar, double slope, double rel = 0.01, double tcr = 1.1, double n = 1.0,
               double nu = 0.55) {
  RunSummary s;
  s.params.nu = nu;
  s.params.kstar = kstar;
  if (n != 1.0) {
    s.params.law = "power";
    s.params.exponent = n;
  }
  s.exponent = n;
  s.status = "converged";
  s.engine_version = "test";
  const double khat = std::pow(kstar, 1.0 / n);
  s.stress_elastic_scaled_yy = 0.01 * std::pow(khat, slope);
  s.stress.yy = kstar * std::pow(s.stress_elastic_scaled_yy, n);  // tau = k tau^^n (d = 1)
  s.stress_se.yy = rel * s.stress.yy;
  s.contact_time_ratio = tcr;
  s.coordination = tcr < 1.5 ? 0.3 : 4.5;
  s.contact_events = 1000;
  return s;
}

struct Three {
  RunSummary lo, c, hi;
  Neighbourhood n() const { return {&lo, &c, &hi}; }
};

Three around(double kstar, double slope, double rel = 0.01, double tcr = 1.1, double n = 1.0) {
  return {run(kstar / kR, slope, rel, tcr, n), run(kstar, slope, rel, tcr, n),
          run(kstar * kR, slope, rel, tcr, n)};
}

// The same three runs at another seed (another replica: another run key), each run's batch-means
// errors resting on `blocks` blocks.
Three replica(Three t, std::uint64_t seed, int blocks = 0) {
  for (RunSummary* s : {&t.lo, &t.c, &t.hi}) {
    s->params.seed = seed;
    s->steady_blocks = blocks;
  }
  return t;
}

// Replica sets a (replica 0) and b... (replicas 1..)
Neighbourhood with_replicas(const Three& a, const std::vector<const Three*>& more) {
  Neighbourhood n = a.n();
  for (const Three* b : more) {
    n.more.lower.push_back(&b->lo);
    n.more.center.push_back(&b->c);
    n.more.upper.push_back(&b->hi);
  }
  return n;
}

}  // namespace

TEST(RegimeClassifier, WeightedSlopeOfALineAndItsError) {
  const Slope s = weighted_slope({0, 1, 2}, {1, 0, -1}, {0.1, 0.1, 0.1});
  EXPECT_NEAR(s.value, -1.0, 1e-12);
  // equal sigmas: se = sigma / sqrt(sum (x - xbar)^2) = 0.1 / sqrt(2)
  EXPECT_NEAR(s.se, 0.1 / std::sqrt(2.0), 1e-12);
  const Slope two = weighted_slope({0, 2}, {0, 1}, {0.3, 0.4});
  EXPECT_NEAR(two.value, 0.5, 1e-12);
  EXPECT_NEAR(two.se, 0.5 / 2.0, 1e-12);  // hypot(0.3, 0.4) / dx
  EXPECT_THROW(weighted_slope({1}, {1}, {1}), std::invalid_argument);
  EXPECT_THROW(weighted_slope({1, 1}, {1, 2}, {1, 1}), std::invalid_argument);
}

TEST(RegimeClassifier, ConfidenceIsTheNormalMassOnTheEstimatesSide) {
  EXPECT_NEAR(confidence_from_z(0), 0.0, 1e-12);
  EXPECT_NEAR(confidence_from_z(1), 0.6827, 1e-4);
  EXPECT_NEAR(confidence_from_z(2), 0.9545, 1e-4);
  EXPECT_NEAR(confidence_from_z(INFINITY), 1.0, 1e-12);
}

TEST(RegimeClassifier, StudentTWithFewDegreesOfFreedomIsLessConfidentThanTheNormal) {
  // 2 F_t(z; nu) - 1: t_3 at z = 2 is 0.8607 (tables), the normal 0.9545
  EXPECT_NEAR(confidence_from_z(2, 3), 0.8607, 1e-4);
  EXPECT_NEAR(confidence_from_z(1, 1), 0.5, 1e-12);  // Cauchy: 2 atan(1) / pi
  for (double z : {0.5, 1.0, 2.0, 4.0}) {
    EXPECT_LT(confidence_from_z(z, 2), confidence_from_z(z, 10)) << z;
    EXPECT_LT(confidence_from_z(z, 10), confidence_from_z(z)) << z;
    EXPECT_NEAR(confidence_from_z(z, 1e7), confidence_from_z(z), 1e-6) << z;
  }
  EXPECT_NEAR(student_t_quantile(0.95, 3), 2.3534, 1e-4);
  EXPECT_NEAR(student_t_quantile(0.95, INFINITY), 1.6449, 1e-4);
  // a slope 3 s.e. from the threshold: 0.997 with the normal, 0.942 with t_3
  Three a = replica(around(1e6, -1.0, 0.01, 1.1), 1, 0);
  Three b = replica(around(1e6, -1.0, 0.01, 1.1), 2, 0);
  b.lo.stress_elastic_scaled_yy *= 1.05;  // the replicas disagree: s.e. from their scatter
  b.hi.stress_elastic_scaled_yy /= 1.05;
  const Classification c = classify_volume(with_replicas(a, {&b}));
  ASSERT_DOUBLE_EQ(c.evidence.slope_dof, 3);  // 6 runs - 3 levels
  const double z = (c.evidence.slope - (-0.75)) / c.evidence.slope_se;
  EXPECT_EQ(c.confidence, reported_confidence(confidence_from_z(std::abs(z), 3)));
  EXPECT_LT(c.confidence, confidence_from_z(std::abs(z)));
}

TEST(RegimeClassifier, ConfidenceIsReportedToThreeFiguresAndNeverAsOne) {
  EXPECT_EQ(reported_confidence(0.99999999994), 0.999);
  EXPECT_EQ(reported_confidence(1.0), 0.999);
  EXPECT_EQ(reported_confidence(0.99951), 0.999);
  EXPECT_EQ(reported_confidence(0.68268949), 0.683);
  EXPECT_EQ(reported_confidence(0.0123456), 0.0123);
  EXPECT_EQ(reported_confidence(0.0), 0.0);
  EXPECT_EQ(reported_confidence(NAN), 0.0);
  // a slope 100 s.e. from any threshold (normal confidence 1 to double precision)
  const Three t = around(1e6, -1.0, 0.002, 1.0);
  const Classification c = classify_volume(t.n());
  EXPECT_EQ(c.regime, Regime::inertial_collisional);
  EXPECT_EQ(c.confidence, 0.999);
  const std::string j = classification_to_json(c).dump();
  EXPECT_NE(j.find("\"confidence\":0.999,"), std::string::npos) << j;
  // every confidence the classifier gives has at most 3 significant figures and is below 1
  for (double slope : {-1.2, -0.9, -0.76, -0.5, -0.16, 0.0})
    for (double rel : {0.002, 0.01, 0.05}) {
      const Classification k = classify_volume(around(1e5, slope, rel, 1.3).n());
      char b[32];
      std::snprintf(b, sizeof b, "%.3g", k.confidence);
      EXPECT_EQ(std::strtod(b, nullptr), k.confidence) << slope << " " << rel;
      EXPECT_LT(k.confidence, 1.0);
    }
}

TEST(RegimeClassifier, ReplicaScatterWidensTheSlopeError) {
  // two replica sets (independent packings) measuring slopes -0.9 and -1.1 through the same
  // centre value, each with batch-means s.e. 0.006: they disagree by 30 of their own s.e.
  Three a = replica(around(1e6, -1.0, 0.01, 1.1), 1, 6);
  Three b = replica(around(1e6, -1.0, 0.01, 1.1), 2, 6);
  const double d = std::exp(0.1 * std::log(kR));
  a.lo.stress_elastic_scaled_yy /= d;
  a.hi.stress_elastic_scaled_yy *= d;
  b.lo.stress_elastic_scaled_yy *= d;
  b.hi.stress_elastic_scaled_yy /= d;
  const Classification ca = classify_volume(a.n()), cb = classify_volume(b.n());
  ASSERT_NEAR(ca.evidence.slope, -0.9, 1e-9);
  ASSERT_NEAR(cb.evidence.slope, -1.1, 1e-9);
  const Classification c = classify_volume(with_replicas(a, {&b}));
  EXPECT_NEAR(c.evidence.slope, -1.0, 1e-9);  // the level means
  EXPECT_EQ(c.evidence.replicas, 2);
  EXPECT_EQ(c.evidence.runs.size(), 6u);
  EXPECT_GT(c.evidence.slope_se, 5 * ca.evidence.slope_se);
  EXPECT_GT(c.evidence.slope_se, 5 * cb.evidence.slope_se);
  // the Birge ratio: chi2 = 4 (0.1 ln sqrt10 / 0.01)^2 over 3 dof
  const double phi = 4 * std::pow(0.1 * std::log(kR) / 0.01, 2) / 3;
  EXPECT_NEAR(c.evidence.slope_scatter_ratio, std::sqrt(phi), 1e-6);
  EXPECT_NEAR(c.evidence.slope_se, std::sqrt(phi) * ca.evidence.slope_se / std::sqrt(2.0), 1e-9);
  EXPECT_DOUBLE_EQ(c.evidence.slope_dof, 3);
  // each set alone (R = 1): the batch-means s.e. with the blocks' dof, Welch-Satterthwaite over
  // the runs (5 each; the centre has no weight in a symmetric three-point slope): 10
  EXPECT_DOUBLE_EQ(ca.evidence.slope_dof, 10);
  EXPECT_EQ(ca.evidence.steady_blocks, 6);
  EXPECT_TRUE(std::isnan(ca.evidence.slope_scatter_ratio));
  EXPECT_LT(c.confidence, ca.confidence);
  // replicas that agree within their errors keep the (now halved) batch-means variance
  const Three a2 = replica(around(1e6, -1.0, 0.01, 1.1), 1, 6);
  const Three b2 = replica(around(1e6, -1.0, 0.01, 1.1), 2, 6);
  const Classification same = classify_volume(with_replicas(a2, {&b2}));
  EXPECT_NEAR(same.evidence.slope_se, classify_volume(a2.n()).evidence.slope_se / std::sqrt(2.0),
              1e-12);
  EXPECT_NEAR(same.evidence.slope_scatter_ratio, 0.0, 1e-12);
  EXPECT_DOUBLE_EQ(same.evidence.slope_dof, 20);  // 6 runs, 5 dof each, the centre weightless
  // and R = 1 without block counts is the normal, as before
  EXPECT_TRUE(std::isinf(classify_volume(around(1e6, -1.0).n()).evidence.slope_dof));
}

TEST(RegimeClassifier, ReplicasScatteringInContactTimeWidenTheBand) {
  // t_c/T_bc 1.3 and 1.8 in two replicas: the s.e. of the mean of ln (0.16) exceeds the 10 %
  // band, so the split is judged in it with 1 dof; its geometric mean 1.53 is within it
  const Three a = replica(around(1e6, -1.0, 0.01, 1.3), 1);
  const Three b = replica(around(1e6, -1.0, 0.01, 1.8), 2);
  const Classification c = classify_volume(with_replicas(a, {&b}));
  EXPECT_NEAR(c.evidence.contact_time_ratio, std::sqrt(1.3 * 1.8), 1e-12);
  EXPECT_EQ(c.regime, Regime::uncertain) << c.reason;
  ASSERT_EQ(c.candidates.size(), 2u);
  EXPECT_EQ(c.candidates[0], Regime::inertial_noncollisional);
  // alone, 1.3 is 1.5 bands below the threshold: collisional
  EXPECT_EQ(classify_volume(a.n()).regime, Regime::inertial_collisional);
  // replicas that agree (1.10, 1.12) keep the band: the same decision and confidence as one run
  const Three a2 = replica(around(1e6, -1.0, 0.002, 1.10), 1);
  const Three b2 = replica(around(1e6, -1.0, 0.002, 1.12), 2);
  const Classification d = classify_volume(with_replicas(a2, {&b2}));
  EXPECT_EQ(d.regime, Regime::inertial_collisional);
  const double z = std::log(1.5 / std::sqrt(1.10 * 1.12)) / std::log(1.1);
  EXPECT_EQ(d.confidence, reported_confidence(confidence_from_z(z)));
}

TEST(RegimeClassifier, SlopeNearMinusOneIsInertial) {
  for (double s : {-1.05, -1.0, -0.95}) {
    const Three t = around(1e6, s, 0.01, 1.1);
    const Classification c = classify_volume(t.n());
    EXPECT_EQ(c.regime, Regime::inertial_collisional) << s << ": " << c.reason;
    EXPECT_NEAR(c.evidence.slope, s, 1e-9);
    EXPECT_EQ(c.evidence.method, "three_point");
    EXPECT_GT(c.confidence, 0.99);
    EXPECT_TRUE(c.candidates.empty());
  }
  // slope -1 with s.e. 0.05 (rel. s.e. 0.08 per run: se = 0.08 / (ln sqrt10 * sqrt 2))
  const Three t = around(1e6, -1.0, 0.0814);
  const Classification c = classify_volume(t.n());
  EXPECT_NEAR(c.evidence.slope_se, 0.05, 0.001);
  EXPECT_EQ(c.regime, Regime::inertial_collisional);
  // the same slope with enduring contacts is non-collisional
  const Three nc = around(1e6, -1.0, 0.01, 3.0);
  EXPECT_EQ(classify_volume(nc.n()).regime, Regime::inertial_noncollisional);
}

TEST(RegimeClassifier, SlopeZeroIsQuasistaticAndMinusHalfElasticInertial) {
  const Three q = around(1e6, 0.0, 0.01, 100);
  const Classification cq = classify_volume(q.n());
  EXPECT_EQ(cq.regime, Regime::elastic_quasistatic) << cq.reason;
  EXPECT_GT(cq.confidence, 0.99);
  const Three e = around(1e4, -0.5, 0.01, 8);
  const Classification ce = classify_volume(e.n());
  EXPECT_EQ(ce.regime, Regime::elastic_inertial) << ce.reason;
  EXPECT_NEAR(ce.evidence.slope, -0.5, 1e-9);
}

TEST(RegimeClassifier, HertzContactsClassifyOnTheirOwnScaling) {
  // n = 3/2: tau^ = (tau/k)^(2/3) against K^ = k*^(2/3). Both logarithms carry the 1/n, so
  // the slope is d ln tau / d ln k* - 1 for any n: rate-independent (Bagnold) stress gives -1,
  // stress proportional to k gives 0, and the s.e. (se_yy / (n tau_yy) over ln k*/n) too.
  const Three t = around(1e6, -1.0, 0.01, 1.1, 1.5);
  const Classification c = classify_volume(t.n());
  EXPECT_EQ(c.regime, Regime::inertial_collisional) << c.reason;
  EXPECT_NEAR(c.evidence.slope, -1.0, 1e-9);
  const Three q = around(1e6, 0.0, 0.01, 50, 1.5);
  EXPECT_EQ(classify_volume(q.n()).regime, Regime::elastic_quasistatic);
}

TEST(RegimeClassifier, InsideTheErrorBandIsUncertainWithBothCandidates) {
  Thresholds th;  // quasistatic above -0.15
  // slope -0.17 +- 0.05: the threshold is 0.4 s.e. away
  Three t = around(1e5, -0.17, 0.0814, 10);
  Classification c = classify_volume(t.n(), th);
  EXPECT_EQ(c.regime, Regime::uncertain) << c.reason;
  ASSERT_EQ(c.candidates.size(), 2u);
  EXPECT_EQ(c.candidates[0], Regime::elastic_inertial);  // the side the estimate is on
  EXPECT_EQ(c.candidates[1], Regime::elastic_quasistatic);
  EXPECT_EQ(c.best, Regime::elastic_inertial);
  EXPECT_LT(c.confidence, 0.69);
  // the same slope measured precisely is decided
  t = around(1e5, -0.17, 0.002, 10);
  EXPECT_EQ(classify_volume(t.n(), th).regime, Regime::elastic_inertial);
  // near the inertial threshold the inertial candidate is already split by t_c/T_bc
  t = around(1e5, -0.73, 0.0814, 1.1);
  c = classify_volume(t.n(), th);
  EXPECT_EQ(c.regime, Regime::uncertain);
  ASSERT_EQ(c.candidates.size(), 2u);
  EXPECT_EQ(c.candidates[0], Regime::elastic_inertial);
  EXPECT_EQ(c.candidates[1], Regime::inertial_collisional);
  // t_c/T_bc at the split threshold: inertial for sure, split uncertain
  t = around(1e6, -1.0, 0.01, 1.52);
  c = classify_volume(t.n(), th);
  EXPECT_EQ(c.regime, Regime::uncertain) << c.reason;
  ASSERT_EQ(c.candidates.size(), 2u);
  EXPECT_EQ(c.candidates[0], Regime::inertial_noncollisional);
  EXPECT_EQ(c.candidates[1], Regime::inertial_collisional);
}

// Runs that stopped at their strain limit short of their s.e. target: the same evidence
// (slope -0.30 +- 0.05, 3 s.e. from the quasistatic threshold -0.15) is less confident than
// from converged runs, and evidence 1.4 s.e. from a threshold becomes uncertain.
TEST(RegimeClassifier, StrainLimitedRunsAreLessConfidentThanTheSameEvidenceConverged) {
  auto strain_limited = [](Three t) {
    for (RunSummary* s : {&t.lo, &t.c, &t.hi}) {
      s->status = "strain_limit";
      s->strain = 30;
      s->params.max_strain = 30;
      s->params.target_se = 0.03;
    }
    return t;
  };
  const Three converged = around(1e4, -0.30, 0.0814, 8);
  const Classification cc = classify_volume(converged.n());
  const Classification cs = classify_volume(strain_limited(converged).n());
  EXPECT_EQ(cc.regime, Regime::elastic_inertial) << cc.reason;
  EXPECT_EQ(cs.regime, Regime::elastic_inertial) << cs.reason;
  EXPECT_NEAR(cs.evidence.slope, cc.evidence.slope, 1e-12);            // the same slope...
  EXPECT_NEAR(cs.evidence.slope_se, 2 * cc.evidence.slope_se, 1e-12);  // ...twice the s.e.
  EXPECT_GT(cc.confidence, 0.99);
  EXPECT_LT(cs.confidence, 0.9);
  EXPECT_NEAR(cs.confidence, reported_confidence(confidence_from_z(1.5)), 0.002);
  // the evidence says so: a count, a note, and each run's strain, limit, s.e. and target
  const nlohmann::json j = classification_to_json(cs);
  EXPECT_EQ(j["evidence"]["strain_limited_runs"], 3);
  EXPECT_EQ(classification_to_json(cc)["evidence"]["strain_limited_runs"], 0);
  bool noted = false;
  for (const std::string& n : cs.evidence.notes)
    noted |= n.find("strain limit") != std::string::npos;
  EXPECT_TRUE(noted);
  const nlohmann::json& centre = j["evidence"]["runs"][1];
  EXPECT_EQ(centre["status"], "strain_limit");
  EXPECT_DOUBLE_EQ(centre["strain"].get<double>(), 30.0);
  EXPECT_DOUBLE_EQ(centre["max_strain"].get<double>(), 30.0);
  EXPECT_NEAR(centre["relative_se_yy"].get<double>(), 0.0814, 1e-9);
  EXPECT_DOUBLE_EQ(centre["target_se"].get<double>(), 0.03);
  // 1.4 s.e. from the threshold converged, 0.7 s.e. strain-limited: uncertain
  const Three near = around(1e4, -0.22, 0.0814, 8);
  EXPECT_EQ(classify_volume(near.n()).regime, Regime::elastic_inertial);
  const Classification cn = classify_volume(strain_limited(near).n());
  EXPECT_EQ(cn.regime, Regime::uncertain) << cn.reason;
  // a factor of 1 restores the converged confidence (the factor is a threshold like the others)
  Thresholds one;
  one.strain_limit_se_factor = 1;
  EXPECT_DOUBLE_EQ(classify_volume(strain_limited(converged).n(), one).confidence, cc.confidence);
}

TEST(RegimeClassifier, MapEndsUseOneSidedSlopes) {
  const Three t = around(1e5, -0.5);
  Classification lo_end = classify_volume({nullptr, &t.c, &t.hi});
  EXPECT_EQ(lo_end.evidence.method, "two_point_upper");
  EXPECT_NEAR(lo_end.evidence.slope, -0.5, 1e-9);
  // two runs of rel. s.e. 0.01: se = hypot(0.01, 0.01) / ln sqrt10
  EXPECT_NEAR(lo_end.evidence.slope_se, std::hypot(0.01, 0.01) / std::log(kR), 1e-9);
  EXPECT_EQ(lo_end.regime, Regime::elastic_inertial);
  EXPECT_EQ(lo_end.evidence.runs.size(), 2u);
  Classification hi_end = classify_volume({&t.lo, &t.c, nullptr});
  EXPECT_EQ(hi_end.evidence.method, "two_point_lower");
  EXPECT_EQ(hi_end.regime, Regime::elastic_inertial);
  // a lone run cannot be classified
  Classification alone = classify_volume({nullptr, &t.c, nullptr});
  EXPECT_EQ(alone.regime, Regime::failed);
  EXPECT_NE(alone.reason.find("no usable neighbour"), std::string::npos) << alone.reason;
}

TEST(RegimeClassifier, AFailedNeighbourLeavesAOneSidedSlope) {
  Three t = around(1e3, 0.0, 0.01, 50);
  t.lo.status = "failed";
  t.lo.reason = "k* too small for nu=0.62: mean overlap 7.1% of d";
  const Classification c = classify_volume(t.n());
  EXPECT_EQ(c.regime, Regime::elastic_quasistatic) << c.reason;
  EXPECT_EQ(c.evidence.method, "two_point_upper");
  ASSERT_EQ(c.evidence.runs.size(), 3u);
  const RunUse& lower = c.evidence.runs[0];
  EXPECT_EQ(lower.role, "lower");
  EXPECT_FALSE(lower.used);
  EXPECT_EQ(lower.status, "failed");
  EXPECT_NE(lower.reason.find("mean overlap"), std::string::npos);
  ASSERT_FALSE(c.evidence.notes.empty());
  EXPECT_NE(c.evidence.notes[0].find("not used"), std::string::npos);
  // both neighbours failed: the point fails, naming them
  t.hi.status = "failed";
  t.hi.reason = "energy runaway";
  const Classification f = classify_volume(t.n());
  EXPECT_EQ(f.regime, Regime::failed);
  EXPECT_NE(f.reason.find("mean overlap"), std::string::npos) << f.reason;
  EXPECT_NE(f.reason.find("energy runaway"), std::string::npos) << f.reason;
}

TEST(RegimeClassifier, AFailedCentreRunFailsThePointWithItsReason) {
  Three t = around(1e3, -0.5);
  t.c.status = "failed";
  t.c.reason = "k* too small for nu=0.6: raise k* or lower nu";
  const Classification c = classify_volume(t.n());
  EXPECT_EQ(c.regime, Regime::failed);
  EXPECT_EQ(c.best, Regime::failed);
  EXPECT_EQ(c.confidence, 0.0);
  EXPECT_NE(c.reason.find("raise k*"), std::string::npos) << c.reason;
}

TEST(RegimeClassifier, EvidenceNamesTheRunsAndCentreStatistics) {
  const Three t = around(1e6, -1.0, 0.01, 1.1);
  const Classification c = classify_volume(t.n());
  ASSERT_EQ(c.evidence.runs.size(), 3u);
  EXPECT_EQ(c.evidence.runs[1].role, "center");
  EXPECT_DOUBLE_EQ(c.evidence.runs[1].kstar, 1e6);
  EXPECT_EQ(c.evidence.runs[1].key.size(), 64u);
  EXPECT_NE(c.evidence.runs[0].key, c.evidence.runs[1].key);
  EXPECT_TRUE(c.evidence.runs[2].used);
  EXPECT_DOUBLE_EQ(c.evidence.contact_time_ratio, 1.1);
  EXPECT_DOUBLE_EQ(c.evidence.coordination, 0.3);
  EXPECT_DOUBLE_EQ(c.kstar, 1e6);
  EXPECT_DOUBLE_EQ(c.nu, 0.55);
}

TEST(RegimeClassifier, ThresholdsAreParameters) {
  const Three t = around(1e4, -0.3, 0.002, 8);
  EXPECT_EQ(classify_volume(t.n()).regime, Regime::elastic_inertial);
  Thresholds loose;
  loose.quasistatic_slope = -0.4;
  EXPECT_EQ(classify_volume(t.n(), loose).regime, Regime::elastic_quasistatic);
  Thresholds split;
  split.collisional_contact_time_ratio = 10;
  const Three in = around(1e6, -1.0, 0.01, 3.0);
  EXPECT_EQ(classify_volume(in.n(), split).regime, Regime::inertial_collisional);
}

namespace {

// A stress-mode run: nu = nu0 + a ln k* + b ln t*, stress ratio = mu0 + m ln k*.
RunSummary stress_run(double tstar, double kstar, double a, double b, double m, double inum = 0.1,
                      double tcr = 5.0) {
  RunSummary s;
  s.params.mode = engine::Mode::stress;
  s.params.tstar = tstar;
  s.params.kstar = kstar;
  s.status = "converged";
  s.engine_version = "test";
  s.nu = 0.58 + a * std::log(kstar / 1e5) + b * std::log(tstar / 1e-3);
  s.nu_se = 0.001;
  s.stress_ratio = 0.35 + m * std::log(kstar / 1e5);
  s.stress_ratio_se = 0.003;
  s.inertial_number = inum;
  s.contact_time_ratio = tcr;
  s.coordination = 4;
  s.stress.yy = tstar * kstar;
  s.stress_se.yy = 0.01 * s.stress.yy;
  return s;
}

struct StressFive {
  RunSummary lo, c, hi, tlo, thi;
  Neighbourhood n(bool with_t = true) const {
    Neighbourhood x{&lo, &c, &hi};
    if (with_t) {
      x.tstar_lower = &tlo;
      x.tstar_upper = &thi;
    }
    return x;
  }
};

StressFive stress_around(double a, double b, double m, double inum = 0.1, double tcr = 5.0,
                         double t = 1e-3) {
  const double k = 1e5;
  return {stress_run(t, k / kR, a, b, m, inum, tcr), stress_run(t, k, a, b, m, inum, tcr),
          stress_run(t, k * kR, a, b, m, inum, tcr), stress_run(t / kR, k, a, b, m, inum, tcr),
          stress_run(t * kR, k, a, b, m, inum, tcr)};
}

}  // namespace

TEST(RegimeClassifierStress, FlatNuAndStressRatioIsQuasistatic) {
  const StressFive f = stress_around(0.0, 0.02, 0.0);
  const Classification c = classify_stress(f.n());
  EXPECT_EQ(c.regime, Regime::elastic_quasistatic) << c.reason;
  EXPECT_NEAR(c.evidence.nu_sensitivity, 0.0, 1e-9);
  EXPECT_EQ(c.evidence.method, "three_point");
  EXPECT_EQ(c.evidence.runs.size(), 5u);
  EXPECT_DOUBLE_EQ(c.tstar, 1e-3);
}

TEST(RegimeClassifierStress, ImpliedSlopeSplitsRateDependentFlows) {
  // along constant nu: s = -(d nu/d ln k*)/(d nu/d ln t*)
  const StressFive in = stress_around(0.02, 0.02, -0.02, 0.1, 1.1);
  Classification c = classify_stress(in.n());
  EXPECT_EQ(c.regime, Regime::inertial_collisional) << c.reason;
  EXPECT_TRUE(c.evidence.has_slope);
  EXPECT_NEAR(c.evidence.slope, -1.0, 1e-9);
  const StressFive ei = stress_around(0.01, 0.02, -0.02, 0.5, 5.0);  // I would say inertial
  c = classify_stress(ei.n());
  EXPECT_EQ(c.regime, Regime::elastic_inertial) << c.reason;
  EXPECT_NEAR(c.evidence.slope, -0.5, 1e-9);
}

TEST(RegimeClassifierStress, WithoutTstarNeighboursSoftnessDecidesNotTheInertialNumber) {
  // rigid (t* = 1e-5): inertial at any I, even where nu looks flat along k* (small I: d nu /
  // d ln k* = b I / 2 is below the flatness threshold) -- the old rule called it quasistatic
  // (flat) or elastic-inertial (I < 0.25)
  for (double inum : {0.003, 0.05, 0.6}) {
    const StressFive rigid_flat = stress_around(0.0005, 0.02, 0.0, inum, 1.2, 1e-5);
    Classification c = classify_stress(rigid_flat.n(false));
    EXPECT_EQ(c.regime, Regime::inertial_collisional) << inum << ": " << c.reason;
    EXPECT_FALSE(c.evidence.has_slope);
    EXPECT_NE(c.reason.find("rigid limit"), std::string::npos) << c.reason;
    const StressFive rigid_dense = stress_around(0.02, 0.02, 0.0, inum, 3.0, 1e-5);
    c = classify_stress(rigid_dense.n(false));
    EXPECT_EQ(c.regime, Regime::inertial_noncollisional) << inum << ": " << c.reason;
    EXPECT_GT(c.confidence, 0.9);
    EXPECT_LT(c.confidence, 1.0);
  }
  // soft (t* = 1e-3), rate dependent, enduring contacts: the two candidates, not a verdict
  const StressFive soft = stress_around(0.02, 0.02, 0.0, 0.6, 3.0);
  Classification c = classify_stress(soft.n(false));
  EXPECT_EQ(c.regime, Regime::uncertain) << c.reason;
  ASSERT_EQ(c.candidates.size(), 2u);
  EXPECT_EQ(c.candidates[0], Regime::elastic_inertial);
  EXPECT_EQ(c.candidates[1], Regime::inertial_noncollisional);
  // soft and binary collisions: inertial collisional
  const StressFive coll = stress_around(0.02, 0.02, 0.0, 0.6, 1.1);
  EXPECT_EQ(classify_stress(coll.n(false)).regime, Regime::inertial_collisional);
  // soft and flat: elastic-quasistatic, as before
  const StressFive flat = stress_around(0.0, 0.02, 0.0, 0.05, 3.0);
  EXPECT_EQ(classify_stress(flat.n(false)).regime, Regime::elastic_quasistatic);
  // with t* neighbours the implied slope decides, whatever t* is
  const StressFive ei = stress_around(0.01, 0.02, -0.02, 0.5, 5.0, 1e-5);
  EXPECT_EQ(classify_stress(ei.n()).regime, Regime::elastic_inertial);
}

TEST(RegimeClassifierStress, SensitivityInsideTheBandIsUncertain) {
  Thresholds th;  // flat below |d nu/d ln k*| = 0.005; s.e. of the sensitivity ~ 0.0006
  const StressFive f = stress_around(0.0053, 0.02, 0.0, 0.05, 5.0);
  const Classification c = classify_stress(f.n(), th);
  EXPECT_EQ(c.regime, Regime::uncertain) << c.reason;
  ASSERT_EQ(c.candidates.size(), 2u);
  EXPECT_EQ(c.candidates[1], Regime::elastic_quasistatic);
}

TEST(RegimeClassifierStress, FailedRunsAreReported) {
  StressFive f = stress_around(0.0, 0.02, 0.0);
  f.c.status = "failed";
  f.c.reason = "cell height diverged";
  const Classification c = classify_stress(f.n());
  EXPECT_EQ(c.regime, Regime::failed);
  EXPECT_NE(c.reason.find("cell height diverged"), std::string::npos);
  f = stress_around(0.0, 0.02, 0.0);
  f.tlo.status = f.thi.status = "failed";
  const Classification d = classify_stress(f.n());
  EXPECT_EQ(d.regime, Regime::elastic_quasistatic) << d.reason;  // t* only splits rate-dependent
}

TEST(RegimeClassifierStress, ReplicaScatterWidensTheSensitivityErrors) {
  const StressFive a = stress_around(0.0, 0.02, 0.0);
  StressFive b = stress_around(0.0, 0.02, 0.0);
  for (RunSummary* s : {&b.lo, &b.c, &b.hi, &b.tlo, &b.thi}) s->params.seed = 7;
  b.lo.nu += 0.006;  // another packing: d nu/d ln k* differs by 10 s.e.
  b.hi.nu -= 0.006;
  Neighbourhood n = a.n();
  n.more = {{&b.lo}, {&b.c}, {&b.hi}, {&b.tlo}, {&b.thi}};
  const Classification one = classify_stress(a.n()), two = classify_stress(n);
  EXPECT_EQ(two.evidence.replicas, 2);
  // chi2 = 4 (0.003 / 0.00116)^2 over 3 dof (nu_se floored at 0.2 % of nu): the s.e. grows
  // by sqrt(chi2 / 3) / sqrt 2 = 2.1
  EXPECT_GT(two.evidence.nu_sensitivity_se, 2 * one.evidence.nu_sensitivity_se);
  EXPECT_DOUBLE_EQ(two.evidence.nu_sensitivity_dof, 3);
  EXPECT_LT(two.confidence, one.confidence);
  EXPECT_EQ(two.evidence.runs.size(), 10u);
}

TEST(RegimeNames, RoundTripAndFamily) {
  for (Regime r :
       {Regime::elastic_quasistatic, Regime::elastic_inertial, Regime::inertial_collisional,
        Regime::inertial_noncollisional, Regime::uncertain, Regime::failed})
    EXPECT_EQ(regime_from_name(regime_name(r)), r);
  EXPECT_FALSE(regime_from_name("gas").has_value());
  EXPECT_STREQ(regime_family(Regime::inertial_noncollisional), "inertial");
  EXPECT_STREQ(regime_family(Regime::elastic_inertial), "elastic_inertial");
}
