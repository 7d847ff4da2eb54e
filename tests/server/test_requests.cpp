// Point and map requests turned into runs (server/requests.*) and point classification through
// the regime library (server/classify_point.*): pure functions, no server.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <set>

#include "engine/params.hpp"
#include "io/summary_json.hpp"
#include "regime/flow_map.hpp"
#include "schema/canonical.hpp"
#include "server/classify_point.hpp"
#include "server/requests.hpp"

using nlohmann::json;
using namespace regimemap;
using server::ApiError;
using server::map_from_request;
using server::point_from_request;
using server::refinement_points;
using server::stored_map;

namespace {
// "w" + std::to_string(i) without GCC 12's false -Wrestrict warning (PR 105329)
std::string cat(const char* prefix, int i) {
  std::string s(prefix);
  s += std::to_string(i);
  return s;
}
const json kPoint = {{"mode", "volume"}, {"nu", 0.55}, {"kstar", 1000}, {"mu", 0.5}, {"eps", 0.7}};

std::string field_of(const json& body, bool map = false) {
  try {
    if (map)
      map_from_request(body, "v");
    else
      point_from_request(body, "v");
  } catch (const engine::ParamError& e) {
    return e.field;
  } catch (const server::ApiError& e) {
    return "api:" + e.field;
  }
  return "";
}
}  // namespace

TEST(PointRequest, NeedsRunsAtKstarOverRootTenKstarAndKstarTimesRootTen) {
  json one = kPoint;
  one["replicas"] = 1;
  const schema::PointSpec p = point_from_request(one, "v1");
  ASSERT_EQ(p.runs.size(), 3u);
  EXPECT_EQ(p.runs[0].role, "lower");
  EXPECT_EQ(p.runs[1].role, "center");
  EXPECT_EQ(p.runs[2].role, "upper");
  EXPECT_NEAR(p.runs[0].kstar, 1000 / std::sqrt(10.0), 1e-6);
  EXPECT_DOUBLE_EQ(p.runs[1].kstar, 1000);
  EXPECT_NEAR(p.runs[2].kstar, 1000 * std::sqrt(10.0), 1e-6);
  // keys are the canonical run keys; params round-trip to the same key (what workers check)
  for (const auto& r : p.runs) {
    const engine::RunParams q = schema::params_from_json(json::parse(r.params_json));
    EXPECT_EQ(schema::run_key(q, "v1"), r.key);
  }
  EXPECT_EQ(point_from_request(one, "v1").key, p.key);
  json other = one;
  other["mu"] = 0.4;
  EXPECT_NE(point_from_request(other, "v1").key, p.key);
  EXPECT_NE(point_from_request(one, "v2").runs[1].key, p.runs[1].key);
  json threads = one;
  threads["threads"] = 4;  // execution setting: same runs
  EXPECT_EQ(point_from_request(threads, "v1").key, p.key);
}

TEST(PointRequest, ReplicasRunEachNeighbourAtDerivedSeedsAndAreSharedByKey) {
  // default 2: replica 0 is the unreplicated point's runs (same keys), replica 1 the same k* at
  // regime::replica_seed(seed, 1); the point itself is another point (its key names all runs)
  json one = kPoint;
  one["replicas"] = 1;
  const schema::PointSpec p1 = point_from_request(one, "v1");
  const schema::PointSpec p2 = point_from_request(kPoint, "v1");
  ASSERT_EQ(p2.runs.size(), 6u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(p2.runs[i].key, p1.runs[i].key) << i;
    EXPECT_EQ(p2.runs[i + 3].role, p1.runs[i].role);
    EXPECT_DOUBLE_EQ(p2.runs[i + 3].kstar, p1.runs[i].kstar);
    const engine::RunParams q = schema::params_from_json(json::parse(p2.runs[i + 3].params_json));
    EXPECT_EQ(q.seed, regime::replica_seed(1, 1));
    EXPECT_EQ(schema::run_key(q, "v1"), p2.runs[i + 3].key);
  }
  EXPECT_NE(p2.key, p1.key);
  EXPECT_EQ(p2.params_json, p1.params_json);  // the point's parameters: replica 0's centre
  json two = kPoint;
  two["replicas"] = 2;
  EXPECT_EQ(point_from_request(two, "v1").key, p2.key);
  json three = kPoint;
  three["replicas"] = 3;
  three["seed"] = 5;
  const schema::PointSpec p3 = point_from_request(three, "v1");
  ASSERT_EQ(p3.runs.size(), 9u);
  std::set<std::string> keys;
  for (const auto& r : p3.runs) keys.insert(r.key);
  EXPECT_EQ(keys.size(), 9u);
}

TEST(PointRequest, ReplicasMustBeAnIntegerFrom1To8) {
  for (const json& bad : {json(0), json(9), json(-1), json(2.5), json("2"), json(true),
                          json(nullptr), json::array({2})}) {
    json j = kPoint;
    j["replicas"] = bad;
    EXPECT_EQ(field_of(j), "replicas") << bad.dump();
    try {
      point_from_request(j, "v");
    } catch (const engine::ParamError& e) {
      EXPECT_NE(std::string(e.what()).find("[1, 8]"), std::string::npos) << e.what();
    }
    json m = {{"nu", {0.5}},
              {"kstar", {{"min", 1e3}, {"max", 1e5}, {"count", 3}}},
              {"mu", 0.5},
              {"eps", 0.7},
              {"replicas", bad}};
    EXPECT_EQ(field_of(m, true), "replicas") << bad.dump();
  }
  for (int ok : {1, 8}) {
    json j = kPoint;
    j["replicas"] = ok;
    EXPECT_EQ(field_of(j), "") << ok;
  }
}

TEST(PointRequest, ErrorsNameTheField) {
  json j = kPoint;
  j["nu"] = 0.8;
  EXPECT_EQ(field_of(j), "nu");
  j = kPoint;
  j.erase("mu");
  EXPECT_EQ(field_of(j), "mu");
  j = kPoint;
  j["particles"] = 1e12;
  EXPECT_EQ(field_of(j), "particles");
  j = kPoint;
  j["seed"] = 1e30;
  EXPECT_EQ(field_of(j), "seed");
  j = kPoint;
  j["kstar"] = INFINITY;  // JSON text cannot say it, but a caller's json object can
  EXPECT_EQ(field_of(j), "kstar");
  j = kPoint;
  j["colour"] = "red";
  EXPECT_EQ(field_of(j), "colour");
  EXPECT_EQ(field_of(json::array({1, 2})), "body");
}

TEST(MapRequest, GridPointsUseTheirNeighboursAlongKstar) {
  const json body = {{"mode", "volume"},
                     {"nu", {0.5, 0.6}},
                     {"kstar", {{"min", 1e3}, {"max", 1e5}, {"count", 5}}},
                     {"mu", 0.5},
                     {"eps", 0.7}};
  json one = body;
  one["replicas"] = 1;
  const schema::MapSpec m = map_from_request(one, "v1");
  ASSERT_EQ(m.points.size(), 10u);
  ASSERT_EQ(m.kstar_values.size(), 5u);
  EXPECT_DOUBLE_EQ(m.kstar_values[0], 1e3);
  EXPECT_DOUBLE_EQ(m.kstar_values[2], 1e4);
  EXPECT_DOUBLE_EQ(m.kstar_values[4], 1e5);
  EXPECT_EQ(m.points[0].runs.size(), 2u);  // one-sided at the ends
  EXPECT_EQ(m.points[2].runs.size(), 3u);
  EXPECT_EQ(m.points[4].runs.size(), 2u);
  std::set<std::string> runs;
  for (const auto& p : m.points)
    for (const auto& r : p.runs) runs.insert(r.key);
  EXPECT_EQ(runs.size(), 10u);  // a row of m points costs m runs
  // the interactive point at a grid k* shares the map's runs (rounded neighbours)
  json pt = {{"nu", 0.5}, {"kstar", 1e4}, {"mu", 0.5}, {"eps", 0.7}, {"replicas", 1}};
  const schema::PointSpec p = point_from_request(pt, "v1");
  for (const auto& r : p.runs) EXPECT_TRUE(runs.count(r.key)) << r.kstar;
  EXPECT_EQ(p.key, m.points[2].key);
  // the default, 2 replicas: every point's runs twice (the second at replica_seed), still shared
  // along the row and with the interactive point of the same replicas
  const schema::MapSpec m2 = map_from_request(body, "v1");
  EXPECT_EQ(json::parse(m2.request_json)["replicas"], 2);
  ASSERT_EQ(m2.points.size(), 10u);
  EXPECT_EQ(m2.points[0].runs.size(), 4u);
  EXPECT_EQ(m2.points[2].runs.size(), 6u);
  std::set<std::string> runs2;
  for (const auto& q : m2.points)
    for (const auto& r : q.runs) runs2.insert(r.key);
  EXPECT_EQ(runs2.size(), 20u);
  for (const auto& k : runs) EXPECT_TRUE(runs2.count(k));  // replica 0 = the R = 1 map's runs
  pt.erase("replicas");
  EXPECT_EQ(point_from_request(pt, "v1").key, m2.points[2].key);
}

// The CLI plans a map with regime::plan_map, the server with map_from_request: the same map
// asked both ways must need the same runs (same run keys), or the two never share their cache.
// Before one planner, pow + rounding (server) and exp/log + snap (regime) gave different 12th
// digits in 0.7 % of these random grids (the first three grids below among them).
TEST(MapRequest, SameMapAskedOfTheServerAndTheCliNeedsTheSameRuns) {
  std::mt19937_64 rng(20261221);
  std::uniform_real_distribution<double> u(0, 1);
  auto random_spec = [&](regime::MapSpec& s) {
    s.kstar_min = regime::snap(std::pow(10.0, 2 + 6 * u(rng)));
    s.kstar_max = regime::snap(s.kstar_min * std::pow(10.0, 0.3 + 4 * u(rng)));
    s.kstar_count = 2 + static_cast<int>(u(rng) * 49);
  };
  auto request_of = [](const regime::MapSpec& s) {
    return json{{"mode", "volume"},
                {"nu", {0.55}},
                {"kstar", {{"min", s.kstar_min}, {"max", s.kstar_max}, {"count", s.kstar_count}}},
                {"mu", 0.5},
                {"eps", 0.7},
                {"replicas", 1}};
  };
  // the columns of 2,000 grids, then every run key of 100 of them in both modes
  const std::vector<std::array<double, 3>> known = {{29236588.8961, 414762497.585, 39},
                                                    {2874.4211818, 9983.59115009, 47},
                                                    {89616540.8716, 2551281740.9, 26}};
  for (int g = 0; g < 2000; ++g) {
    regime::MapSpec s;
    random_spec(s);
    if (g < static_cast<int>(known.size())) {
      s.kstar_min = known[g][0];
      s.kstar_max = known[g][1];
      s.kstar_count = static_cast<int>(known[g][2]);
    }
    const std::vector<double> cli = regime::kstar_columns(s);
    const schema::MapSpec m = map_from_request(request_of(s), "v");
    ASSERT_EQ(m.kstar_values.size(), cli.size());
    for (std::size_t c = 0; c < cli.size(); ++c)
      ASSERT_EQ(m.kstar_values[c], cli[c]) << "grid " << g << " column " << c;
    if (g >= 100) continue;
    for (const std::string mode : {"volume", "stress"}) {
      regime::MapSpec spec = s;
      json req = request_of(s);
      const bool volume = mode == "volume";
      spec.base = schema::params_from_json({{"mode", mode},
                                            {volume ? "nu" : "tstar", volume ? 0.55 : 1e-4},
                                            {"kstar", 1e4},
                                            {"mu", 0.5},
                                            {"eps", 0.7}});
      if (volume) {
        spec.values = {0.55, 0.6};
        req["nu"] = {0.55, 0.6};
      } else {
        spec.mode = engine::Mode::stress;
        spec.values = {1e-4, 1e-3};
        req.erase("nu");
        req["mode"] = "stress";
        req["tstar"] = {1e-4, 1e-3};
      }
      spec.replicas = 2;
      req["replicas"] = 2;
      std::set<std::string> cli_keys, server_keys;
      for (const engine::RunParams& p : regime::plan_map(spec).runs)
        cli_keys.insert(schema::run_key(p, "v"));
      for (const auto& p : map_from_request(req, "v").points)
        for (const auto& r : p.runs) server_keys.insert(r.key);
      ASSERT_EQ(cli_keys, server_keys) << mode << " grid " << g;
    }
  }
}

TEST(MapRequest, ErrorsNameTheField) {
  const json base = {{"nu", {0.5, 0.6}},
                     {"kstar", {{"min", 1e3}, {"max", 1e5}, {"count", 3}}},
                     {"mu", 0.5},
                     {"eps", 0.7}};
  json j = base;
  j["nu"] = {0.5, 0.9};
  EXPECT_EQ(field_of(j, true), "nu[1]");
  j = base;
  j["nu"] = {0.5, "x"};
  EXPECT_EQ(field_of(j, true), "nu[1]");
  j = base;
  j["nu"] = json::array();
  EXPECT_EQ(field_of(j, true), "nu");
  j = base;
  j["kstar"]["count"] = 1;
  EXPECT_EQ(field_of(j, true), "kstar.count");
  j = base;
  j["kstar"]["count"] = 2.5;
  EXPECT_EQ(field_of(j, true), "kstar.count");
  j = base;
  j["kstar"]["max"] = 10;
  EXPECT_EQ(field_of(j, true), "kstar.max");
  j = base;
  j["kstar"]["step"] = 10;
  EXPECT_EQ(field_of(j, true), "kstar.step");
  j = base;
  j["kstar"] = 1000;
  EXPECT_EQ(field_of(j, true), "kstar");
  j = base;
  j["tstar"] = {0.01};
  EXPECT_EQ(field_of(j, true), "tstar");
  j = base;
  j["eps"] = 2;
  EXPECT_EQ(field_of(j, true), "eps");
  server::MapLimits small;
  small.max_points = 5;
  try {
    map_from_request(base, "v", small);  // 2 x 3 points
    ADD_FAILURE() << "a map over the point limit was accepted";
  } catch (const server::ApiError& e) {
    EXPECT_EQ(e.status, 422);
    EXPECT_EQ(e.field, "kstar.count");
  }
}

const std::set<std::string> kRegimes = {"elastic_quasistatic", "elastic_inertial",
                                        "inertial_collisional", "inertial_noncollisional",
                                        "uncertain"};

// A converged volume-mode run summary (as stored) with tau^ = 0.3 k*^slope and 1% s.e. on tau_yy.
// tau^ = 0.3 (k*/anchor)^slope, s.e. 1%
json volume_summary(double kstar, double slope, double anchor = 1.0) {
  engine::RunSummary s;
  s.params.nu = 0.55;
  s.params.kstar = kstar;
  s.exponent = 1.0;
  s.status = "converged";
  s.engine_version = "test";
  s.stress_elastic_scaled_yy = 0.3 * std::pow(kstar / anchor, slope);
  s.stress.yy = kstar * s.stress_elastic_scaled_yy;
  s.stress_se.yy = 0.01 * s.stress.yy;
  s.contact_time_ratio = 1.1;
  s.coordination = 0.3;
  s.contact_events = 1000;
  return io::summary_to_json(s, "k");
}

TEST(ClassifyPoint, SlopeOfElasticStressAgainstStiffness) {
  // tau^ proportional to K^(-1/2): the elastic-inertial slope
  std::vector<schema::ClassifyRun> runs;
  const char* roles[] = {"lower", "center", "upper"};
  for (int i = 0; i < 3; ++i) {
    const double k = 1e3 * std::pow(10.0, 0.5 * i);
    runs.push_back({cat("k", i), roles[i], k, volume_summary(k, -0.5)});
  }
  const schema::Classification c = server::classify_point("volume", runs);
  EXPECT_TRUE(kRegimes.count(c.regime)) << c.regime;
  EXPECT_EQ(c.regime, "elastic_inertial") << c.evidence.dump();
  ASSERT_TRUE(c.confidence);
  EXPECT_GT(*c.confidence, 0.9);
  EXPECT_LE(*c.confidence, 1.0);
  EXPECT_EQ(c.candidates, json::array());  // only when uncertain
  EXPECT_EQ(c.evidence["method"], "three_point");
  ASSERT_TRUE(c.evidence["slope"].is_number());
  ASSERT_TRUE(c.evidence["slope_se"].is_number());
  EXPECT_NEAR(c.evidence["slope"].get<double>(), -0.5, 1e-9);
  // se: sigma(ln tau^) = 0.01 at each of x = ln k spaced by ln(10)/2
  EXPECT_NEAR(c.evidence["slope_se"].get<double>(), 0.01 / (std::log(10.0) / 2) / std::sqrt(2.0),
              1e-9);
  EXPECT_DOUBLE_EQ(c.evidence["contact_time_ratio"].get<double>(), 1.1);
  // candidates and reason have columns of their own, not a place in the evidence
  EXPECT_FALSE(c.reason.empty());
  EXPECT_FALSE(c.evidence.contains("reason"));
  EXPECT_FALSE(c.evidence.contains("candidates"));
  runs.pop_back();
  EXPECT_EQ(server::classify_point("volume", runs).evidence["method"], "two_point_lower");
}

TEST(ClassifyPoint, ReplicasOfARoleAreCombined) {
  // two replicas per role (other seeds: other keys), one measuring a steeper slope through the
  // same centre value: they scatter by 0.115 in ln tau^ at the ends, 11x their 1% s.e.
  std::vector<schema::ClassifyRun> runs;
  const char* roles[] = {"lower", "center", "upper"};
  for (int rep = 0; rep < 2; ++rep)
    for (int i = 0; i < 3; ++i) {
      const double k = 1e3 * std::pow(10.0, 0.5 * i);
      json s = volume_summary(k, rep == 0 ? -0.5 : -0.6, 1e3 * std::sqrt(10.0));
      s["params"]["seed"] = 1 + rep;
      s["numerics"]["steady_blocks"] = 6;
      runs.push_back({cat(rep == 0 ? "a" : "b", i), roles[i], k, s});
    }
  const schema::Classification c = server::classify_point("volume", runs);
  EXPECT_EQ(c.regime, "elastic_inertial") << c.evidence.dump();
  EXPECT_EQ(c.evidence["replicas"], 2);
  EXPECT_EQ(c.evidence["runs"].size(), 6u);
  EXPECT_EQ(c.evidence["steady_blocks"], 6);
  EXPECT_DOUBLE_EQ(c.evidence["slope_dof"].get<double>(), 3);  // 6 runs - 3 levels
  EXPECT_GT(c.evidence["slope_scatter_ratio"].get<double>(), 1);
  ASSERT_TRUE(c.confidence);
  EXPECT_LT(*c.confidence, 1.0);
}

TEST(ClassifyPoint, QuasistaticBagnoldAndUncertain) {
  auto classify = [](double slope) {
    std::vector<schema::ClassifyRun> runs;
    const char* roles[] = {"lower", "center", "upper"};
    for (int i = 0; i < 3; ++i) {
      const double k = 1e4 * std::pow(10.0, 0.5 * i);
      runs.push_back({cat("k", i), roles[i], k, volume_summary(k, slope)});
    }
    return server::classify_point("volume", runs);
  };
  EXPECT_EQ(classify(0.0).regime, "elastic_quasistatic");
  EXPECT_EQ(classify(-1.0).regime, "inertial_collisional");
  // on the quasistatic threshold: uncertain between the two neighbouring regimes
  const schema::Classification u = classify(-0.15);
  EXPECT_EQ(u.regime, "uncertain") << u.evidence.dump();
  ASSERT_TRUE(u.confidence);
  EXPECT_FALSE(u.evidence.contains("candidates"));
  ASSERT_EQ(u.candidates.size(), 2u) << u.candidates.dump();
  for (const json& r : u.candidates) EXPECT_TRUE(kRegimes.count(r.get<std::string>()));
  // no centre: failed, no confidence
  std::vector<schema::ClassifyRun> none = {{"k0", "lower", 1e3, volume_summary(1e3, 0.0)}};
  const schema::Classification f = server::classify_point("volume", none);
  EXPECT_EQ(f.regime, "failed");
  EXPECT_FALSE(f.confidence);
}

// A refined map: the server's midpoints (refinement_points on the stored map) are the CLI's
// (regime::refinement_midpoints on the computed map), with the same run keys, and the request's
// refine field is checked like every other.
TEST(MapRequest, RefinedMapsMidpointsAreTheClisWithTheSameRunKeys) {
  const json req = {{"mode", "volume"},
                    {"nu", {0.55, 0.6}},
                    {"kstar", {{"min", 1e3}, {"max", 1e5}, {"count", 3}}},
                    {"mu", 0.5},
                    {"eps", 0.7},
                    {"replicas", 2},
                    {"refine", {{"levels", 2}}}};
  const schema::MapSpec m = map_from_request(req, "v");
  const json accepted = json::parse(m.request_json);
  EXPECT_EQ(accepted["refine"], (json{{"levels", 2}, {"along", "both"}}));

  // the map as stored, classified by hand: row 0.6 changes regime between its k* columns 0 and
  // 1, and the rows differ at column 0
  schema::MapRecord rec;
  rec.request = accepted;
  rec.mode = "volume";
  rec.axis = "nu";
  rec.axis_values = m.axis_values;
  rec.kstar_values = m.kstar_values;
  const char* regimes[2][3] = {{"elastic_inertial", "elastic_inertial", "elastic_inertial"},
                               {"elastic_quasistatic", "elastic_inertial", "elastic_inertial"}};
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) {
      schema::MapPointState p;
      p.row = r;
      p.col = c;
      p.status = "done";
      p.regime = regimes[r][c];
      p.evidence = json{{"slope", -0.5}};
      rec.points.push_back(p);
    }
  const std::vector<schema::RefinedPointSpec> server = refinement_points(rec, "v");

  regime::MapSpec spec;
  spec.values = {0.55, 0.6};
  spec.kstar_min = 1e3;
  spec.kstar_max = 1e5;
  spec.kstar_count = 3;
  spec.replicas = 2;
  spec.refine_levels = 2;
  spec.base = schema::params_from_json(
      {{"mode", "volume"}, {"nu", 0.55}, {"kstar", 1e3}, {"mu", 0.5}, {"eps", 0.7}});
  regime::FlowMap fm = regime::stored_flow_map(stored_map(rec));
  fm.spec = spec;
  const std::vector<regime::Midpoint> cli = regime::refinement_midpoints(fm);
  ASSERT_EQ(server.size(), 2u);  // one along k* (row 0.6), one along nu (column 0)
  ASSERT_EQ(cli.size(), server.size());
  for (std::size_t k = 0; k < cli.size(); ++k) {
    EXPECT_EQ(server[k].along, regime::along_name(cli[k].along));
    EXPECT_EQ(server[k].value, cli[k].value);
    EXPECT_EQ(server[k].kstar, cli[k].kstar);
    EXPECT_EQ(server[k].level, 1);
    std::set<std::string> a, b;
    for (const auto& r : server[k].point.runs) a.insert(r.key);
    for (const auto& r : regime::midpoint_runs(spec, cli[k]))
      b.insert(schema::run_key(r.params, "v"));
    EXPECT_EQ(a, b) << k;
  }
  // along k*: the bracket's two grid runs and the midpoint, at 2 replicas; along nu at an end
  // column: the midpoint and its one k* neighbour
  for (const auto& s : server) EXPECT_EQ(s.point.runs.size(), s.along == "kstar" ? 6u : 4u);
  EXPECT_EQ(server[0].along, "axis");
  EXPECT_DOUBLE_EQ(server[0].value, 0.575);
  EXPECT_EQ(server[1].along, "kstar");
  EXPECT_NEAR(std::log10(server[1].kstar), 3.5, 1e-9);

  // a midpoint pending in the store blocks itself; levels 0 asks for nothing
  schema::RefinedPointState pending;
  pending.along = server[0].along;
  pending.value = server[0].value;
  pending.kstar = server[0].kstar;
  pending.status = "queued";
  rec.refined.push_back(pending);
  EXPECT_EQ(refinement_points(rec, "v").size(), 1u);
  rec.request["refine"]["levels"] = 0;
  EXPECT_TRUE(refinement_points(rec, "v").empty());

  // bad refine fields name themselves
  for (const auto& [bad, field] : std::vector<std::pair<json, std::string>>{
           {json{{"levels", 5}}, "refine.levels"},
           {json{{"levels", 1.5}}, "refine.levels"},
           {json{{"levels", "2"}}, "refine.levels"},
           {json::object(), "refine.levels"},
           {json{{"levels", 1}, {"along", "diagonal"}}, "refine.along"},
           {json{{"levels", 1}, {"depth", 3}}, "refine.depth"},
           {json(3), "refine"}}) {
    json r = req;
    r["refine"] = bad;
    try {
      map_from_request(r, "v");
      ADD_FAILURE() << "accepted refine " << bad.dump();
    } catch (const engine::ParamError& e) {
      EXPECT_EQ(e.field, field) << bad.dump();
    }
  }
  // the worst case of a refined map counts against the point limit
  json big = req;
  big["nu"] = json::array();
  for (int i = 0; i < 10; ++i) big["nu"].push_back(0.5 + 0.01 * i);
  big["kstar"]["count"] = 20;
  big["refine"] = {{"levels", 3}};
  try {
    map_from_request(big, "v");
    ADD_FAILURE() << "a 10 x 20 map refined 3 levels was accepted";
  } catch (const ApiError& e) {
    EXPECT_EQ(e.status, 422);
    EXPECT_EQ(e.field, "refine.levels");
  }
}

// The other mode's fields are refused, not ignored (a volume-mode point once answered 202 to a
// tstar it never used).
TEST(PointRequest, TheOtherModesFieldsAreRefusedByName) {
  const json volume = {{"mode", "volume"}, {"nu", 0.55}, {"kstar", 1e4}, {"mu", 0.5}, {"eps", 0.7}};
  const json stress = {
      {"mode", "stress"}, {"tstar", 1e-3}, {"kstar", 1e4}, {"mu", 0.5}, {"eps", 0.7}};
  auto with = [](json j, const json& patch) {
    j.merge_patch(patch);
    return j;
  };
  for (const auto& [body, field] : std::vector<std::pair<json, std::string>>{
           {with(volume, {{"tstar", 1e-3}}), "tstar"},
           {with(volume, {{"target_se_nu", 1e-3}}), "target_se_nu"},
           {with(stress, {{"nu", 0.55}}), "nu"}}) {
    json b = body;
    try {
      point_from_request(b, "v");
      ADD_FAILURE() << "accepted " << b.dump();
    } catch (const engine::ParamError& e) {
      EXPECT_EQ(e.field, field) << b.dump();
    }
  }
  EXPECT_NO_THROW(point_from_request(with(stress, {{"target_se_nu", 1e-3}}), "v"));
  EXPECT_NO_THROW(point_from_request(volume, "v"));
}
