// Flow maps on constructed summaries: the runs a map needs, assembly, boundary placement,
// JSON/CSV shapes, the summary read back from JSON, and the run cache (with a fake engine).
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include "batch/run_batch.hpp"
#include "io/summary_json.hpp"
#include "regime/flow_map.hpp"
#include "regime/regime_json.hpp"
#include "schema/canonical.hpp"

using namespace regimemap;
using namespace regimemap::regime;
using namespace regimemap::batch;
using engine::RunParams;
using engine::RunSummary;

namespace {

MapSpec spec(std::vector<double> nus, double kmin, double kmax, int count) {
  MapSpec s;
  s.values = std::move(nus);
  s.kstar_min = kmin;
  s.kstar_max = kmax;
  s.kstar_count = count;
  s.base.mu = 0.5;
  s.base.eps = 0.7;
  s.base.particles = 200;
  s.replicas = 1;  // the unreplicated layout; FlowMapPlan.ReplicasRepeatTheRunsAtDerivedSeeds
  return s;
}

// A synthetic material: local slope 0 for nu >= 0.6 and k* >= 1e4, -1/2 below 1e4; -1 for
// nu < 0.6 (piecewise power laws, continuous at k* = 1e4).
RunSummary synthetic(const RunParams& p) {
  RunSummary s;
  s.params = p;
  s.engine_version = engine::engine_version();
  s.status = "converged";
  s.exponent = 1;
  const double k = p.kstar;
  double tau_hat;
  if (p.nu >= 0.6)
    tau_hat = k >= 1e4 ? 0.02 : 0.02 * std::pow(k / 1e4, -0.5);
  else
    tau_hat = 0.01 * std::pow(k / 1e4, -1.0);
  s.stress_elastic_scaled_yy = tau_hat;
  s.stress.yy = tau_hat * k;
  s.stress_se.yy = 0.01 * s.stress.yy;
  s.stress_elastic_scaled_xy = 0.4 * tau_hat;
  s.stress_inertial_scaled_yy = s.stress.yy;
  s.contact_time_ratio = p.nu >= 0.6 ? 20.0 : 1.1;
  s.coordination = p.nu >= 0.6 ? 5.0 : 0.3;
  s.nu = p.nu;
  s.contact_events = 100;
  return s;
}

std::vector<RunSummary> run_all(const MapPlan& plan) {
  std::vector<RunSummary> out;
  for (const RunParams& p : plan.runs) out.push_back(synthetic(p));
  return out;
}

Classification with(Regime r, double slope, double tcr = 5.0) {
  Classification c;
  c.regime = c.best = r;
  c.evidence.has_slope = true;
  c.evidence.slope = slope;
  c.evidence.slope_se = 0.01;
  c.evidence.contact_time_ratio = tcr;
  return c;
}

// A map with hand-set classifications (rows nu, columns k*).
FlowMap hand_map(const std::vector<double>& nus, const std::vector<double>& ks,
                 const std::vector<std::vector<Classification>>& cls) {
  FlowMap m;
  m.spec.values = nus;
  m.values = nus;
  m.kstars = ks;
  for (std::size_t i = 0; i < nus.size(); ++i)
    for (std::size_t j = 0; j < ks.size(); ++j) {
      MapPoint p;
      p.row = i;
      p.column = j;
      p.value = nus[i];
      p.kstar = ks[j];
      p.classification = cls[i][j];
      m.points.push_back(p);
    }
  return m;
}

std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> f;
  std::string cur;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char ch = line[i];
    if (quoted) {
      if (ch == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cur += '"';
        ++i;
      } else if (ch == '"') {
        quoted = false;
      } else {
        cur += ch;
      }
    } else if (ch == '"') {
      quoted = true;
    } else if (ch == ',') {
      f.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  f.push_back(cur);
  return f;
}

}  // namespace

TEST(FlowMapPlan, ARowOfMPointsCostsMRuns) {
  const MapSpec s = spec({0.6, 0.5}, 1e3, 1e5, 3);
  const MapPlan plan = plan_map(s);
  ASSERT_EQ(plan.values, (std::vector<double>{0.5, 0.6}));  // rows sorted
  ASSERT_EQ(plan.kstars.size(), 3u);
  EXPECT_DOUBLE_EQ(plan.kstars[0], 1e3);
  EXPECT_EQ(plan.kstars[1], 1e4);  // snapped: the same key as a run asked for at 1e4
  // a column and a classify neighbour reached by different arithmetic coincide
  EXPECT_EQ(plan_map(spec({0.5}, 1e3, 1e4, 3)).kstars[1], snap(1e3 * std::sqrt(10.0)));
  EXPECT_EQ(plan_map(spec({0.5}, 1e3, 1e7, 9)).kstars[1], snap(1e4 / std::sqrt(10.0)));
  EXPECT_DOUBLE_EQ(plan.kstars[2], 1e5);
  ASSERT_EQ(plan.runs.size(), 6u);
  EXPECT_DOUBLE_EQ(plan.runs[plan.run_index(1, 2)].nu, 0.6);
  EXPECT_DOUBLE_EQ(plan.runs[plan.run_index(1, 2)].kstar, 1e5);
  EXPECT_DOUBLE_EQ(plan.runs[plan.run_index(0, 0)].mu, 0.5);
  // a single column adds k*/r and k* r
  MapSpec one = spec({0.55}, 1e4, 1e4, 1);
  const MapPlan p1 = plan_map(one);
  ASSERT_EQ(p1.runs.size(), 3u);
  EXPECT_TRUE(p1.extended);
  EXPECT_NEAR(p1.runs[0].kstar, 1e4 / std::sqrt(10.0), 1e-6);
  EXPECT_NEAR(p1.runs[2].kstar, 1e4 * std::sqrt(10.0), 1e-6);
}

TEST(FlowMapPlan, ReplicasRepeatTheRunsAtDerivedSeeds) {
  // R = 2 (the default): replica 0 is the unreplicated plan, run for run (same seeds, same
  // keys: existing caches keep working); replica 1 is the same grid at replica_seed(seed, 1)
  MapSpec s = spec({0.6, 0.5}, 1e3, 1e5, 3);
  s.replicas = kDefaultReplicas;
  EXPECT_EQ(MapSpec{}.replicas, 2);
  const MapPlan one = plan_map(spec({0.6, 0.5}, 1e3, 1e5, 3));
  const MapPlan two = plan_map(s);
  ASSERT_EQ(two.runs.size(), 2 * one.runs.size());
  for (std::size_t i = 0; i < one.runs.size(); ++i) {
    EXPECT_EQ(schema::run_key(two.runs[i], "v"), schema::run_key(one.runs[i], "v")) << i;
    const RunParams& r1 = two.runs[i + one.runs.size()];
    EXPECT_EQ(r1.seed, replica_seed(one.runs[i].seed, 1));
    EXPECT_NE(r1.seed, one.runs[i].seed);
    EXPECT_DOUBLE_EQ(r1.kstar, one.runs[i].kstar);
  }
  EXPECT_EQ(two.run_index(1, 2, 1), two.run_index(1, 2) + one.runs.size());
  EXPECT_THROW((void)two.run_index(0, 0, 2), std::out_of_range);
  // the seed convention: seed + r * 0x9E3779B97F4A7C15 modulo 2^63 (a valid seed)
  EXPECT_EQ(replica_seed(1, 0), 1u);
  EXPECT_EQ(replica_seed(1, 1), 0x1E3779B97F4A7C16ull);
  for (int r = 0; r < kMaxReplicas; ++r) EXPECT_LT(replica_seed(~0ull >> 1, r), 1ull << 63);
  // every point uses both replicas of each of its runs
  const FlowMap m = assemble_map(s, two, run_all(two));
  const Evidence& e = m.at(0, 1).classification.evidence;
  EXPECT_EQ(e.replicas, 2);
  EXPECT_EQ(e.runs.size(), 6u);
  EXPECT_EQ(e.method, "three_point");
  // the synthetic runs do not depend on the seed: no scatter, the batch-means s.e. stands
  EXPECT_NEAR(e.slope_scatter_ratio, 0.0, 1e-12);
  EXPECT_NEAR(e.slope, -1.0, 1e-9);
  // a failed neighbour replica is left out with a note; a failed centre replica fails the point
  std::vector<RunSummary> sums = run_all(two);
  sums[two.run_index(1, 0, 1)].status = "failed";
  sums[two.run_index(1, 0, 1)].reason = "mean overlap 6% of d";
  const FlowMap f = assemble_map(s, two, sums);
  EXPECT_EQ(f.at(1, 0).classification.regime, Regime::failed);
  EXPECT_NE(f.at(1, 0).classification.reason.find("mean overlap"), std::string::npos);
  const Classification& next = f.at(1, 1).classification;
  EXPECT_NE(next.regime, Regime::failed);
  EXPECT_EQ(next.evidence.method, "three_point");
  bool noted = false;
  for (const std::string& n : next.evidence.notes)
    noted = noted || n.find("lower replica 1") != std::string::npos;
  EXPECT_TRUE(noted);
}

TEST(FlowMapPlan, InvalidSpecsNameTheField) {
  auto field = [](const MapSpec& s) {
    try {
      plan_map(s);
    } catch (const engine::ParamError& e) {
      return e.field;
    }
    return std::string("none");
  };
  EXPECT_EQ(field(spec({0.5, 0.8}, 1e3, 1e5, 3)), "nu");
  EXPECT_EQ(field(spec({}, 1e3, 1e5, 3)), "nu");
  EXPECT_EQ(field(spec({0.5}, 1e5, 1e3, 3)), "kstar");
  EXPECT_EQ(field(spec({0.5}, -1, 1e3, 3)), "kstar");
  EXPECT_EQ(field(spec({0.5}, 1e3, 1e5, 0)), "kstar");
  EXPECT_EQ(field(spec({0.5}, 1e3, 1e5, 1)), "kstar");
  MapSpec bad = spec({0.5}, 1e3, 1e5, 3);
  bad.base.mu = -1;
  EXPECT_EQ(field(bad), "mu");
  MapSpec st = spec({0.1}, 1e3, 1e5, 3);
  st.mode = engine::Mode::stress;
  EXPECT_EQ(field(st), "tstar");
  for (int r : {0, kMaxReplicas + 1}) {
    MapSpec rep = spec({0.5}, 1e3, 1e5, 3);
    rep.replicas = r;
    EXPECT_EQ(field(rep), "replicas") << r;
  }
  EXPECT_EQ(field(spec({0.5}, 1e3, 1e5, 3)), "none");
}

TEST(FlowMap, AssemblesClassesAndUsesOneSidedEnds) {
  const MapSpec s = spec({0.5, 0.62}, 1e3, 1e6, 4);
  const MapPlan plan = plan_map(s);
  const FlowMap m = assemble_map(s, plan, run_all(plan));
  ASSERT_EQ(m.points.size(), 8u);
  for (std::size_t j = 0; j < 4; ++j)
    EXPECT_EQ(m.at(0, j).classification.regime, Regime::inertial_collisional) << j;
  EXPECT_EQ(m.at(1, 0).classification.regime, Regime::elastic_inertial);
  EXPECT_EQ(m.at(1, 2).classification.regime, Regime::elastic_quasistatic);
  EXPECT_EQ(m.at(1, 3).classification.regime, Regime::elastic_quasistatic);
  EXPECT_EQ(m.at(0, 0).classification.evidence.method, "two_point_upper");
  EXPECT_EQ(m.at(0, 1).classification.evidence.method, "three_point");
  EXPECT_EQ(m.at(0, 3).classification.evidence.method, "two_point_lower");
  EXPECT_NEAR(m.at(0, 0).classification.evidence.slope, -1.0, 1e-9);
  EXPECT_NEAR(m.at(1, 3).classification.evidence.slope, 0.0, 1e-9);
  EXPECT_THROW(assemble_map(s, plan, {}), std::invalid_argument);
}

TEST(FlowMap, AFailedRunFailsItsPointAndTheMapCompletes) {
  const MapSpec s = spec({0.5, 0.62}, 1e3, 1e6, 4);
  const MapPlan plan = plan_map(s);
  std::vector<RunSummary> sums = run_all(plan);
  RunSummary& bad = sums[plan.run_index(1, 0)];
  bad.status = "failed";
  bad.reason = "k* too small for nu=0.62: mean overlap 9% of d";
  const FlowMap m = assemble_map(s, plan, sums);
  EXPECT_EQ(m.at(1, 0).classification.regime, Regime::failed);
  EXPECT_NE(m.at(1, 0).classification.reason.find("mean overlap"), std::string::npos);
  EXPECT_EQ(m.at(1, 1).classification.evidence.method, "two_point_upper");  // one-sided
  EXPECT_NE(m.at(1, 1).classification.regime, Regime::failed);
  // no boundary touches the failed point: the (0,0)-(1,0) edge has no crossing
  for (const Boundary& b : m.boundaries)
    for (const auto& line : b.polylines)
      for (const MapCoordinate& c : line)
        EXPECT_FALSE(std::abs(c[0] - 0.56) < 1e-9 && std::abs(c[1] - 1e3) < 1e-6);
}

TEST(FlowMapBoundaries, InterpolateTheSlopeToTheThresholdAlongKstar) {
  const Thresholds t;  // quasistatic -0.15, inertial -0.75
  // quasistatic (s = -0.05) next to elastic-inertial (s = -0.45): -0.15 is 1/4 of the way
  EXPECT_NEAR(boundary_fraction(with(Regime::elastic_quasistatic, -0.05),
                                with(Regime::elastic_inertial, -0.45), t),
              0.25, 1e-12);
  // elastic-inertial (-0.55) to inertial (-0.95): -0.75 half way
  EXPECT_NEAR(boundary_fraction(with(Regime::elastic_inertial, -0.55),
                                with(Regime::inertial_collisional, -0.95), t),
              0.5, 1e-12);
  // quasistatic straight to inertial: the midpoint of the thresholds, -0.45
  EXPECT_NEAR(boundary_fraction(with(Regime::elastic_quasistatic, 0.0),
                                with(Regime::inertial_collisional, -0.9), t),
              0.5, 1e-12);
  // inertial split: ln t_c/T_bc interpolated to ln 1.5
  EXPECT_NEAR(boundary_fraction(with(Regime::inertial_collisional, -1, 1.0),
                                with(Regime::inertial_noncollisional, -1, 2.25), t),
              0.5, 1e-12);
  // values that do not bracket the threshold: the midpoint
  EXPECT_NEAR(boundary_fraction(with(Regime::elastic_quasistatic, -0.3),
                                with(Regime::elastic_inertial, -0.4), t),
              0.5, 1e-12);
}

TEST(FlowMapBoundaries, PolylinesJoinCrossingsCellByCell) {
  // rows nu 0.5, 0.6; columns k* 1e3, 1e4:
  //   0.6: elastic_inertial (-0.45) | quasistatic (-0.05)
  //   0.5: elastic_inertial (-0.5)  | elastic_inertial (-0.4)
  FlowMap m =
      hand_map({0.5, 0.6}, {1e3, 1e4},
               {{with(Regime::elastic_inertial, -0.5), with(Regime::elastic_inertial, -0.4)},
                {with(Regime::elastic_inertial, -0.45), with(Regime::elastic_quasistatic, -0.05)}});
  std::vector<Boundary> b = find_boundaries(m);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].a, Regime::elastic_quasistatic);
  EXPECT_EQ(b[0].b, Regime::elastic_inertial);
  ASSERT_EQ(b[0].polylines.size(), 1u);
  const auto& line = b[0].polylines[0];
  ASSERT_EQ(line.size(), 2u);
  // along k* at nu = 0.6: s goes -0.45 -> -0.05, reaching -0.15 3/4 of the way: k* = 10^3.75
  // along nu at k* = 1e4: the midpoint nu = 0.55
  std::map<double, double> pts;
  for (const MapCoordinate& c : line) pts[c[0]] = c[1];
  ASSERT_EQ(pts.count(0.6), 1u);
  EXPECT_NEAR(std::log10(pts[0.6]), 3.75, 1e-9);
  ASSERT_EQ(pts.count(0.55), 1u);
  EXPECT_NEAR(pts[0.55], 1e4, 1e-6);

  // three regimes in one cell meet at the cell centre
  m = hand_map({0.5, 0.6}, {1e3, 1e4},
               {{with(Regime::inertial_collisional, -1.0), with(Regime::inertial_collisional, -1)},
                {with(Regime::elastic_inertial, -0.45), with(Regime::elastic_quasistatic, -0.05)}});
  b = find_boundaries(m);
  ASSERT_EQ(b.size(), 3u);
  for (const Boundary& x : b) {
    ASSERT_EQ(x.polylines.size(), 1u);
    ASSERT_EQ(x.polylines[0].size(), 2u);
    bool centre = false;
    for (const MapCoordinate& c : x.polylines[0])
      centre = centre || (std::abs(c[0] - 0.55) < 1e-12 && std::abs(c[1] - std::sqrt(1e7)) < 1e-6);
    EXPECT_TRUE(centre) << regime_name(x.a) << "/" << regime_name(x.b);
  }

  // a failed corner: crossings next to it vanish, the rest stay as single points
  Classification failed;
  m = hand_map({0.5, 0.6}, {1e3, 1e4},
               {{failed, with(Regime::elastic_inertial, -0.4)},
                {with(Regime::elastic_inertial, -0.45), with(Regime::elastic_quasistatic, -0.05)}});
  b = find_boundaries(m);
  ASSERT_EQ(b.size(), 1u);
  EXPECT_EQ(b[0].polylines.size(), 2u);
  for (const auto& l : b[0].polylines) EXPECT_EQ(l.size(), 1u);
}

TEST(FlowMapBoundaries, SyntheticMapHasAQuasistaticBoundaryAtTheRightPlace) {
  const MapSpec s = spec({0.5, 0.62}, 1e2, 1e6, 5);
  const MapPlan plan = plan_map(s);
  const FlowMap m = assemble_map(s, plan, run_all(plan));
  bool found = false;
  for (const Boundary& b : m.boundaries)
    if (b.a == Regime::elastic_quasistatic && b.b == Regime::elastic_inertial)
      for (const auto& l : b.polylines)
        for (const MapCoordinate& c : l)
          if (c[0] == 0.62) {
            // slopes: 1e3 three-point -0.5, 1e4 three-point -0.25, 1e5 0: -0.15 at 10^4.4
            EXPECT_NEAR(std::log10(c[1]), 4.4, 1e-9);
            found = true;
          }
  EXPECT_TRUE(found);
}

TEST(RegimeJson, ClassificationAndMapShapes) {
  const MapSpec s = spec({0.5, 0.62}, 1e3, 1e6, 4);
  const MapPlan plan = plan_map(s);
  const FlowMap m = assemble_map(s, plan, run_all(plan));
  const nlohmann::json j = map_to_json(m);
  for (const char* k : {"spec", "values", "kstars", "points", "boundaries"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["spec"]["mode"], "volume");
  EXPECT_EQ(j["spec"]["kstar"]["count"], 4);
  EXPECT_EQ(j["spec"]["params"]["mu"], 0.5);
  EXPECT_FALSE(j["spec"]["params"].contains("nu"));
  EXPECT_EQ(j["spec"]["thresholds"]["quasistatic_slope"], -0.15);
  ASSERT_EQ(j["points"].size(), 8u);
  const nlohmann::json& p = j["points"][1];
  for (const char* k : {"mode", "nu", "kstar", "regime", "family", "candidates", "confidence",
                        "reason", "evidence", "row", "column"})
    EXPECT_TRUE(p.contains(k)) << k;
  const nlohmann::json& e = p["evidence"];
  for (const char* k : {"method", "slope", "slope_se", "contact_time_ratio", "coordination",
                        "stress_elastic_scaled", "stress_inertial_scaled", "runs", "notes"})
    EXPECT_TRUE(e.contains(k)) << k;
  ASSERT_EQ(e["runs"].size(), 3u);
  EXPECT_EQ(e["runs"][1]["role"], "center");
  EXPECT_EQ(e["runs"][1]["key"].get<std::string>().size(), 64u);
  EXPECT_EQ(p["regime"], "inertial_collisional");
  EXPECT_EQ(p["family"], "inertial");
  ASSERT_FALSE(j["boundaries"].empty());
  const nlohmann::json& b = j["boundaries"][0];
  EXPECT_EQ(b["regimes"].size(), 2u);
  ASSERT_FALSE(b["polylines"].empty());
  EXPECT_EQ(b["polylines"][0][0].size(), 2u);  // [nu, kstar]
  // not-finite numbers become null
  Classification c = with(Regime::elastic_inertial, NAN);
  EXPECT_TRUE(classification_to_json(c)["evidence"]["slope"].is_null());
  c.evidence.has_slope = false;
  c.evidence.slope = -0.5;
  EXPECT_TRUE(classification_to_json(c)["evidence"]["slope"].is_null());
}

TEST(RegimeJson, CsvHasOneRowPerPointAndTheDocumentedColumns) {
  const MapSpec s = spec({0.5, 0.62}, 1e3, 1e6, 4);
  const MapPlan plan = plan_map(s);
  std::vector<RunSummary> sums = run_all(plan);
  sums[plan.run_index(1, 0)].status = "failed";
  sums[plan.run_index(1, 0)].reason = "overlap, \"too large\"";
  const FlowMap m = assemble_map(s, plan, sums);
  std::istringstream in(map_to_csv(m));
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> head = csv_fields(line);
  const std::vector<std::string> want = {"nu",
                                         "kstar",
                                         "regime",
                                         "candidates",
                                         "confidence",
                                         "slope",
                                         "slope_se",
                                         "stress_elastic_scaled_yy",
                                         "stress_elastic_scaled_xy",
                                         "stress_inertial_scaled_yy",
                                         "stress_inertial_scaled_xy",
                                         "contact_time_ratio",
                                         "coordination",
                                         "key_lower",
                                         "key",
                                         "key_upper",
                                         "reason"};
  EXPECT_EQ(head, want);
  int rows = 0;
  while (std::getline(in, line)) {
    const std::vector<std::string> f = csv_fields(line);
    ASSERT_EQ(f.size(), head.size()) << line;
    EXPECT_EQ(f[13].size() + f[15].size() > 0, true) << line;  // a neighbour key
    EXPECT_EQ(f[14].size(), 64u);
    if (rows == 4) {  // row 1, column 0: the failed one
      EXPECT_EQ(f[2], "failed");
      EXPECT_NE(f[16].find("\"too large\""), std::string::npos) << f[16];
    }
    ++rows;
  }
  EXPECT_EQ(rows, 8);
}

TEST(RegimeJson, SummaryRoundTripsThroughItsJson) {
  RunParams p;
  p.nu = 0.58;
  p.kstar = 3.16227766e5;
  p.law = "hertz";
  p.particles = 300;
  RunSummary s = synthetic(p);
  s.exponent = 1.5;
  s.stress_ratio = NAN;  // written as null
  s.reason = "strain limit";
  s.status = "strain_limit";
  s.threads = 1;
  const std::string key = schema::run_key(p, s.engine_version);
  const nlohmann::json j = io::summary_to_json(s, key);
  const RunSummary r = io::summary_from_json(nlohmann::json::parse(j.dump()));
  EXPECT_EQ(schema::run_key(r.params, r.engine_version), key);
  EXPECT_EQ(r.status, "strain_limit");
  EXPECT_DOUBLE_EQ(r.stress.yy, s.stress.yy);
  EXPECT_DOUBLE_EQ(r.stress_se.yy, s.stress_se.yy);
  EXPECT_DOUBLE_EQ(r.stress_elastic_scaled_yy, s.stress_elastic_scaled_yy);
  EXPECT_DOUBLE_EQ(r.contact_time_ratio, s.contact_time_ratio);
  EXPECT_DOUBLE_EQ(r.exponent, 1.5);
  EXPECT_TRUE(std::isnan(r.stress_ratio));
  EXPECT_EQ(io::summary_to_json(r, key).dump(), j.dump());
  EXPECT_THROW(io::summary_from_json(nlohmann::json::object()), std::runtime_error);
}

namespace {

struct TempDir {
  std::filesystem::path path;
  TempDir() {
    path = std::filesystem::temp_directory_path() /
           ("regime_cache_test_" + std::to_string(::getpid()) + "_" +
            std::to_string(reinterpret_cast<std::uintptr_t>(this)));
    std::filesystem::remove_all(path);
  }
  ~TempDir() { std::filesystem::remove_all(path); }
};

}  // namespace

TEST(RunBatch, CachesRunsByKeyAndReusesThem) {
  TempDir dir;
  const MapPlan plan = plan_map(spec({0.5, 0.62}, 1e3, 1e6, 4));
  std::vector<RunParams> runs = plan.runs;
  runs.push_back(runs[0]);  // a duplicate runs once
  RunParams failing = runs[1];
  failing.kstar = 10;
  runs.push_back(failing);
  std::atomic<int> calls{0};
  BatchOptions o;
  o.cache_dir = dir.path.string();
  o.jobs = 3;
  o.runner = [&](const RunParams& p, const engine::RunHooks& h) {
    ++calls;
    if (h.progress) h.progress({"shear", 1.0, p.max_strain, 0.1, 0.1, 10});
    RunSummary s = synthetic(p);
    if (p.kstar == 10) {
      s.status = "failed";
      s.reason = "k* too small";
    }
    return s;
  };
  std::vector<BatchProgress> seen;
  o.progress = [&](const BatchProgress& p) { seen.push_back(p); };
  const BatchResult a = run_batch(runs, o);
  EXPECT_EQ(calls.load(), 9);
  EXPECT_EQ(a.distinct, 9u);
  EXPECT_EQ(a.executed, 9u);
  EXPECT_EQ(a.cached, 0u);
  EXPECT_EQ(a.failed, 1u);
  ASSERT_EQ(a.summaries.size(), runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    EXPECT_DOUBLE_EQ(a.summaries[i].params.kstar, runs[i].kstar) << i;
    EXPECT_EQ(a.keys[i], schema::run_key(runs[i], engine::engine_version()));
    EXPECT_TRUE(std::filesystem::exists(cache_path(o.cache_dir, a.keys[i])));
  }
  ASSERT_FALSE(seen.empty());
  EXPECT_EQ(seen.back().done, 9u);
  EXPECT_EQ(seen.back().total, 9u);

  const BatchResult b = run_batch(runs, o);  // everything from the cache
  EXPECT_EQ(calls.load(), 9);
  EXPECT_EQ(b.executed, 0u);
  EXPECT_EQ(b.cached, 9u);
  EXPECT_EQ(b.failed, 1u);
  EXPECT_EQ(b.summaries.back().status, "failed");
  EXPECT_EQ(b.summaries.back().reason, "k* too small");
  for (std::size_t i = 0; i < runs.size(); ++i)
    EXPECT_DOUBLE_EQ(b.summaries[i].stress.yy, a.summaries[i].stress.yy);

  // cancelled runs and engine exceptions are not cached
  BatchOptions c = o;
  c.runner = [&](const RunParams& p, const engine::RunHooks&) -> RunSummary {
    ++calls;
    if (p.kstar == 20) throw std::runtime_error("boom");
    RunSummary s = synthetic(p);
    s.status = "failed";
    s.reason = "cancelled";
    return s;
  };
  RunParams q = runs[0], r = runs[0];
  q.kstar = 20;
  r.kstar = 30;
  const BatchResult d = run_batch({q, r}, c);
  EXPECT_EQ(d.failed, 2u);
  EXPECT_NE(d.summaries[0].reason.find("boom"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(cache_path(o.cache_dir, d.keys[0])));
  EXPECT_FALSE(std::filesystem::exists(cache_path(o.cache_dir, d.keys[1])));
}

TEST(RunBatch, RunsElsewhereAreReportedOnceAndOnlyTheirResultsAreCached) {
  TempDir dir;
  const MapPlan plan = plan_map(spec({0.5, 0.62}, 1e3, 1e6, 2));
  ASSERT_EQ(plan.runs.size(), 4u);
  BatchOptions o;
  o.cache_dir = dir.path.string();
  o.runner = [](const RunParams&, const engine::RunHooks&) -> RunSummary {
    throw std::logic_error("runs elsewhere must not run here");
  };
  // the executor reports out of order: run 3 was done there before, run 1 failed there
  o.elsewhere = [](const std::vector<RunParams>& there, const FinishedRun& finished) {
    for (std::size_t i : {std::size_t{3}, std::size_t{0}, std::size_t{2}, std::size_t{1}}) {
      RunSummary s = synthetic(there[i]);
      if (i == 1) s.status = "failed", s.reason = "worker died 3 times";
      finished(i, s, i == 3);
    }
  };
  const BatchResult a = run_batch(plan.runs, o);
  EXPECT_EQ(a.executed, 3u);
  EXPECT_EQ(a.cached, 1u);
  EXPECT_EQ(a.failed, 1u);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_DOUBLE_EQ(a.summaries[i].params.kstar, plan.runs[i].kstar) << i;
    // a failure there may be the queue's, not the run's: not kept here
    EXPECT_EQ(std::filesystem::exists(cache_path(o.cache_dir, a.keys[i])),
              a.summaries[i].status != "failed")
        << i;
  }
  // what the cache has is not asked for again
  std::size_t asked = 0;
  o.elsewhere = [&](const std::vector<RunParams>& there, const FinishedRun& finished) {
    asked += there.size();
    for (std::size_t i = 0; i < there.size(); ++i) finished(i, synthetic(there[i]), false);
  };
  const BatchResult b = run_batch(plan.runs, o);
  EXPECT_EQ(asked, 1u);
  EXPECT_EQ(b.cached, 3u);
  EXPECT_EQ(b.failed, 0u);

  // an executor that breaks the contract is an error, not a silent gap or a double count
  BatchOptions bad;
  bad.elsewhere = [](const std::vector<RunParams>& there, const FinishedRun& finished) {
    finished(0, synthetic(there[0]), false);
  };
  EXPECT_THROW(run_batch(plan.runs, bad), std::runtime_error);
  bad.elsewhere = [](const std::vector<RunParams>& there, const FinishedRun& finished) {
    for (std::size_t i = 0; i < there.size(); ++i) finished(i, synthetic(there[i]), false);
    finished(0, synthetic(there[0]), false);
  };
  EXPECT_THROW(run_batch(plan.runs, bad), std::logic_error);
}

TEST(RunBatch, InvalidRunsAreRejectedBeforeAnyStarts) {
  RunParams p;
  p.nu = 0.9;
  int calls = 0;
  BatchOptions o;
  o.runner = [&](const RunParams& q, const engine::RunHooks&) {
    ++calls;
    return synthetic(q);
  };
  EXPECT_THROW(run_batch({RunParams{}, p}, o), engine::ParamError);
  EXPECT_EQ(calls, 0);
}

// ---- refinement (issue 20) ------------------------------------------------------------------

namespace {

std::vector<RunSummary> run_synthetic(const std::vector<RunParams>& ps) {
  std::vector<RunSummary> out;
  for (const RunParams& p : ps) out.push_back(synthetic(p));
  return out;
}

// The brackets of every crossing of boundary pair (a, b) in a map.
std::vector<Bracket> brackets_of(const FlowMap& m, Regime a, Regime b) {
  std::vector<Bracket> out;
  for (const Boundary& x : m.boundaries)
    if (x.a == a && x.b == b)
      for (const auto& line : x.brackets)
        for (const auto& br : line)
          if (br) out.push_back(*br);
  return out;
}

}  // namespace

TEST(FlowMapRefinement, HalvesTheBracketPerLevelAndSharesTheFinerGridsRuns) {
  // one row at nu = 0.62: elastic-inertial below k* ~ 1e4, quasistatic above; columns a decade
  // apart. Three levels leave a bracket of 1/8 decade.
  MapSpec s = spec({0.62}, 1e2, 1e6, 5);
  s.refine_levels = 3;
  const MapPlan plan = plan_map(s);
  FlowMap m = assemble_map(s, plan, run_all(plan));
  const auto grid = brackets_of(m, Regime::elastic_quasistatic, Regime::elastic_inertial);
  ASSERT_EQ(grid.size(), 1u);
  EXPECT_NEAR(std::log10(grid[0].hi[1] / grid[0].lo[1]), 1.0, 1e-9);  // a grid spacing

  std::size_t asked = 0;
  const std::size_t added = refine_map(m, [&](const std::vector<RunParams>& ps) {
    asked += ps.size();
    return run_synthetic(ps);
  });
  ASSERT_GE(added, 3u);         // at least one midpoint per level on the disagreeing edge
  EXPECT_LE(added, 7u);         // at most 2^3 - 1 on one edge
  EXPECT_EQ(asked, 3 * added);  // along k* a midpoint's runs: its bracket's ends and itself
  for (const RefinedPoint& r : m.refined) {
    EXPECT_EQ(r.along, Along::kstar);
    EXPECT_GE(r.level, 1);
    EXPECT_LE(r.level, 3);
    EXPECT_EQ(r.value, 0.62);
    EXPECT_NE(r.classification.regime, Regime::failed) << r.classification.reason;
  }
  const auto fine = brackets_of(m, Regime::elastic_quasistatic, Regime::elastic_inertial);
  ASSERT_EQ(fine.size(), 1u);
  const Bracket& b = fine[0];
  EXPECT_NEAR(std::log10(b.hi[1] / b.lo[1]), 0.125, 1e-9);
  EXPECT_LT(b.lo[1], 1e4 * 1.0001);  // the synthetic material changes slope at k* = 1e4
  EXPECT_GT(b.hi[1], 1e4 / 10);
  // the crossing lies inside its bracket
  for (const Boundary& x : m.boundaries)
    for (std::size_t n = 0; n < x.polylines.size(); ++n)
      for (std::size_t v = 0; v < x.polylines[n].size(); ++v)
        if (x.brackets[n][v]) {
          EXPECT_GE(x.polylines[n][v][1], x.brackets[n][v]->lo[1] * (1 - 1e-12));
          EXPECT_LE(x.polylines[n][v][1], x.brackets[n][v]->hi[1] * (1 + 1e-12));
        }
  // nothing left to add, and the midpoints are the columns of the 33-column map over the
  // same range (identical doubles, so identical run keys)
  EXPECT_TRUE(refinement_midpoints(m).empty());
  MapSpec uniform = spec({0.62}, 1e2, 1e6, 33);
  const std::vector<double> cols = kstar_columns(uniform);
  for (const RefinedPoint& r : m.refined)
    EXPECT_NE(std::find(cols.begin(), cols.end(), r.kstar), cols.end()) << r.kstar;
}

TEST(FlowMapRefinement, AlongNuTheMidpointUsesItsOwnKstarNeighbours) {
  // nu 0.5 (inertial) and 0.7 (quasistatic at k* >= 1e4): two levels along nu put the bracket
  // at [0.55, 0.6] (the synthetic material switches at 0.6)
  MapSpec s = spec({0.5, 0.7}, 1e5, 1e6, 2);
  s.refine_levels = 2;
  s.refine_along = RefineAlong::axis;
  const MapPlan plan = plan_map(s);
  FlowMap m = assemble_map(s, plan, run_all(plan));
  const std::vector<Midpoint> first = refinement_midpoints(m);
  ASSERT_EQ(first.size(), 2u);  // one per column
  for (const Midpoint& mp : first) {
    EXPECT_EQ(mp.along, Along::axis);
    EXPECT_DOUBLE_EQ(mp.value, 0.6);
    EXPECT_EQ(mp.level, 1);
    // an end column: its one grid neighbour along k*
    const std::vector<RoleRun> runs = midpoint_runs(s, mp);
    EXPECT_EQ(runs.size(), 2u);
  }
  refine_map(m, run_synthetic);
  ASSERT_EQ(m.refined.size(), 4u);  // 0.6, then 0.55, in both columns
  const auto br = brackets_of(m, Regime::elastic_quasistatic, Regime::inertial_collisional);
  ASSERT_EQ(br.size(), 2u);
  for (const Bracket& b : br) {
    EXPECT_EQ(b.along, Along::axis);
    EXPECT_DOUBLE_EQ(b.lo[0], 0.55);
    EXPECT_DOUBLE_EQ(b.hi[0], 0.6);
  }
  // the boundary joins the two columns' crossings at nu = 0.575
  bool joined = false;
  for (const Boundary& x : m.boundaries)
    for (const auto& line : x.polylines)
      if (line.size() == 2 && std::abs(line[0][0] - 0.575) < 1e-12 &&
          std::abs(line[1][0] - 0.575) < 1e-12)
        joined = true;
  EXPECT_TRUE(joined);
}

TEST(FlowMapRefinement, UncertainPointsAreRefinedFailedOnesAreNot) {
  Classification unsure = with(Regime::uncertain, -0.15);
  unsure.candidates = {Regime::elastic_inertial, Regime::elastic_quasistatic};
  unsure.best = Regime::elastic_inertial;
  FlowMap m = hand_map(
      {0.6}, {1e3, 1e4, 1e5},
      {{with(Regime::elastic_inertial, -0.5), unsure, with(Regime::elastic_inertial, -0.4)}});
  EXPECT_TRUE(refinement_midpoints(m).empty());  // no refinement asked
  m.spec.refine_levels = 1;
  const std::vector<Midpoint> mids = refinement_midpoints(m);
  ASSERT_EQ(mids.size(), 2u);  // both sides of the uncertain point, though best agrees
  EXPECT_NEAR(std::log10(mids[0].kstar), 3.5, 1e-9);
  EXPECT_NEAR(std::log10(mids[1].kstar), 4.5, 1e-9);
  EXPECT_DOUBLE_EQ(mids[0].kstar_lower, 1e3);
  EXPECT_DOUBLE_EQ(mids[0].kstar_upper, 1e4);
  // a level-1 midpoint placed but pending (counts as failed) blocks the same midpoint, and a
  // failed point gets no midpoints next to it
  RefinedPoint pending;
  pending.value = 0.6;
  pending.kstar = mids[0].kstar;
  m.refined.push_back(pending);
  EXPECT_EQ(refinement_midpoints(m).size(), 1u);
  m.points[2].classification = Classification{};  // failed
  EXPECT_TRUE(refinement_midpoints(m).empty());
  // the level limit is validated
  MapSpec s = spec({0.6}, 1e3, 1e5, 3);
  s.refine_levels = kMaxRefineLevels + 1;
  try {
    plan_map(s);
    FAIL() << "refine_levels above the maximum was accepted";
  } catch (const engine::ParamError& e) {
    EXPECT_EQ(e.field, "refine.levels");
  }
}

TEST(FlowMapRefinement, StressModeRowsAreRefinedGeometrically) {
  // t* rows 1e-4 (quasistatic) and 1e-2 (inertial): the midpoint along t* is 1e-3, and the
  // crossing between the last two points that disagree is their geometric midpoint
  FlowMap m = hand_map(
      {1e-4, 1e-2}, {1e4, 1e5},
      {{with(Regime::elastic_quasistatic, 0), with(Regime::elastic_quasistatic, 0)},
       {with(Regime::inertial_collisional, -1, 1.0), with(Regime::inertial_collisional, -1, 1.0)}});
  m.spec.mode = engine::Mode::stress;
  m.spec.refine_levels = 1;
  m.spec.refine_along = RefineAlong::axis;
  const std::vector<Midpoint> mids = refinement_midpoints(m);
  ASSERT_EQ(mids.size(), 2u);
  for (const Midpoint& mp : mids) EXPECT_DOUBLE_EQ(mp.value, 1e-3);
  m.spec.refine_along = RefineAlong::kstar;
  EXPECT_TRUE(refinement_midpoints(m).empty());  // rows agree along k*
  // the midpoints classified inertial: the bracket is [1e-4, 1e-3], the crossing at 10^-3.5
  for (const Midpoint& mp : mids) {
    RefinedPoint r;
    r.along = Along::axis;
    r.value = mp.value;
    r.kstar = mp.kstar;
    r.classification = with(Regime::inertial_collisional, -1, 1.0);
    m.refined.push_back(r);
  }
  const std::vector<Boundary> b = find_boundaries(m);
  ASSERT_EQ(b.size(), 1u);
  ASSERT_EQ(b[0].polylines.size(), 1u);
  ASSERT_EQ(b[0].polylines[0].size(), 2u);
  for (std::size_t v = 0; v < 2; ++v) {
    EXPECT_NEAR(std::log10(b[0].polylines[0][v][0]), -3.5, 1e-12);
    ASSERT_TRUE(b[0].brackets[0][v]);
    EXPECT_DOUBLE_EQ(b[0].brackets[0][v]->lo[0], 1e-4);
    EXPECT_DOUBLE_EQ(b[0].brackets[0][v]->hi[0], 1e-3);
  }
}
