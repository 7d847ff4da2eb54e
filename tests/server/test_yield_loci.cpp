// POST/GET /api/v1/yieldloci (issue 33 §2) against a real `regimemap serve` on loopback: a
// tester's export evaluated at once and checked against the geometry of the Mohr circles of a
// locus made by hand; bad exports and settings refused naming the line or the field and its
// range; a dear study refused with its cost; a cheap simulated study run as its own process to
// a locus with errors from its replicas, found again by a restarted server.
#include <cmath>
#include <cstdio>

#include "cli/yieldlocus_simulate.hpp"
#include "engine/shear_test.hpp"
#include "service_fixture.hpp"

using namespace service_fixture;

namespace {

constexpr double kDeg = M_PI / 180;

// A level on the exact locus tau = c + tan(phi) sigma, its preshear point on the Mohr circle of
// steady flow with major principal stress sigma_1 (tangent to the locus), past the tangent point
// (Schulze, Powders and Bulk Solids, 2008, ch. 3: the circle through the preshear point tangent
// to the locus).
struct HandLocus {
  double c, phi_deg, sigma_1;
  double sigma_p = 0, tau_p = 0, m = 0, R = 0;
  std::vector<double> sigma_s, tau_y;
  HandLocus(double c_pa, double phi, double s1) : c(c_pa), phi_deg(phi), sigma_1(s1) {
    const double t = std::tan(phi * kDeg), s = std::sin(phi * kDeg);
    m = (sigma_1 - s * c / t) / (1 + s);  // R = (m + c/t) sin(phi), sigma_1 = m + R
    R = sigma_1 - m;
    const double theta = std::acos(-s) * 0.8;
    sigma_p = m + R * std::cos(M_PI - theta);
    tau_p = R * std::sin(M_PI - theta);
    for (int i = 0; i < 4; ++i) {
      sigma_s.push_back(sigma_p * (0.2 + 0.2 * i));
      tau_y.push_back(c + t * sigma_s.back());
    }
  }
  // the unconfined yield strength: the circle through the origin tangent to the locus
  double sigma_c() const {
    return 2 * c * (1 + std::sin(phi_deg * kDeg)) / std::cos(phi_deg * kDeg);
  }
  double phi_e_deg() const { return std::asin(R / m) / kDeg; }  // the origin's tangent
};

std::string pa(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.3f Pa", v);
  return b;
}

// The RheoCompass layout (calibrate/yield_locus.hpp): a header, then per level its preshear
// lines and its pairs of points.
std::string tester_export(const std::vector<HandLocus>& levels) {
  std::string t = "Anton Paar RheoCompass\nProject: api test\nYield locus function\n\n";
  for (const HandLocus& l : levels) {
    t += "Preshear normal stress σ_p: " + pa(l.sigma_p) + "\n";
    t += "Preshear stress τ_p: " + pa(l.tau_p) + "\n";
    for (std::size_t i = 0; i < l.sigma_s.size(); ++i) {
      t += "Shear-to-failure normal stress σ_S: " + pa(l.sigma_s[i]) + "\n";
      t += "Yield shear stress τ_y: " + pa(l.tau_y[i]) + "\n";
    }
    t += "Bulk solid density ρ_b: 1.40 g/cm³\n\n";
  }
  return t;
}

std::string run_cli(const std::string& args) {
  std::string out;
  FILE* p = popen((std::string(REGIMEMAP_EXE) + " " + args + " 2>/dev/null").c_str(), "r");
  if (!p) return out;
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

// A cheap test in simulation units: 100 particles, short strains, 2 packings, 3 loads.
json cheap_simulate() {
  return {{"tstar", 1e-2},
          {"kstar", 1e4},
          {"mu", 0.5},
          {"eps", 0.7},
          {"polydispersity", 0.2},
          {"particles", 100},
          {"load_ratios", {0.25, 0.5, 0.75}},
          {"replicas", 2},
          {"jobs", 2},
          {"max_strain", 40},
          {"failure_strain", 0.6},
          {"pause_strain", 0.5},
          {"seed", 11},
          {"target_se", 0.05},
          {"target_se_nu", 0.003}};
}

}  // namespace

TEST(YieldLoci, AnExportIsEvaluatedAtOnceAsTheCliDoesAndAsTheMohrCirclesSay) {
  Server s("yl-export");
  s.start({"--workers", "0"});
  HttpClient c = s.client();
  const std::vector<HandLocus> levels = {HandLocus(300, 30, 4000), HandLocus(800, 35, 9000)};
  const std::string text = tester_export(levels);
  const HttpResponse r = c.post("/api/v1/yieldloci", json{{"export", text}});
  ASSERT_EQ(r.status, 200) << r.body;
  const json got = r.json()["levels"];
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0]["line"], 5);  // its preshear line
  for (std::size_t i = 0; i < levels.size(); ++i) {
    const HandLocus& l = levels[i];
    const json& y = got[i];
    // within the export's rounding (1e-3 Pa)
    EXPECT_NEAR(y["tau_c"]["value"].get<double>(), l.c, 0.02) << y.dump();
    EXPECT_NEAR(y["phi_lin"]["value"].get<double>(), l.phi_deg, 1e-3);
    EXPECT_NEAR(y["sigma_c"]["value"].get<double>(), l.sigma_c(), 0.05);
    EXPECT_NEAR(y["sigma_1"]["value"].get<double>(), l.sigma_1, 0.05);
    EXPECT_NEAR(y["phi_e"]["value"].get<double>(), l.phi_e_deg(), 2e-3);
    EXPECT_NEAR(y["ffc"]["value"].get<double>(), l.sigma_1 / l.sigma_c(), 1e-3);
    EXPECT_GT(y["phi_e"]["value"].get<double>(), l.phi_deg);  // cohesive: phi_e above phi_lin
    EXPECT_LT(y["tau_c"]["se"].get<double>(), 0.02);          // points on the line: no scatter
    EXPECT_EQ(y["points"], 4);
    EXPECT_DOUBLE_EQ(y["bulk_density_kg_m3"].get<double>(), 1400);
  }
  // the same numbers as `regimemap yieldlocus --export FILE` (one function makes both)
  const fs::path f = s.dir() / "export.txt";
  std::ofstream(f) << text;
  const json cli = json::parse(run_cli("yieldlocus --export " + f.string()), nullptr, false);
  ASSERT_TRUE(cli.is_object());
  EXPECT_EQ(cli["levels"], got);

  // a bad value names its line; so does a level whose locus does not rise
  std::string bad = text;
  bad.replace(bad.find("Pa\nShear-to-failure"), 2, "psi");  // line 6, the preshear stress
  HttpResponse b = c.post("/api/v1/yieldloci", json{{"export", bad}});
  EXPECT_EQ(b.status, 400);
  EXPECT_EQ(b.json()["field"], "export");
  EXPECT_EQ(b.json()["detail"].get<std::string>().rfind("line 6:", 0), 0u) << b.body;
  const std::string falling =
      "Preshear normal stress σ_p: 2000 Pa\nPreshear stress τ_p: 900 Pa\n"
      "Shear-to-failure normal stress σ_S: 500 Pa\nYield shear stress τ_y: 800 Pa\n"
      "Shear-to-failure normal stress σ_S: 1500 Pa\nYield shear stress τ_y: 400 Pa\n";
  b = c.post("/api/v1/yieldloci", json{{"export", falling}});
  EXPECT_EQ(b.status, 400);
  EXPECT_EQ(b.json()["detail"].get<std::string>().rfind("line 1:", 0), 0u) << b.body;
  b = c.post("/api/v1/yieldloci", json{{"export", "Yield locus function\nnothing here\n"}});
  EXPECT_EQ(b.status, 400);
  EXPECT_EQ(b.json()["field"], "export");
  EXPECT_EQ(
      c.post("/api/v1/yieldloci", json{{"export", text}, {"simulate", json::object()}}).status,
      400);
  EXPECT_EQ(c.get("/api/v1/yieldloci/7").status, 404);
  EXPECT_TRUE(s.running());
}

// The served schema and the CLI are made from one table: every setting is a flag of
// `yieldlocus`, with the protocol's defaults; bad settings are refused naming the field and the
// range, before any process starts; a dear study is refused with its estimated cost.
TEST(YieldLoci, SettingsAreDescribedOnceAndCheckedBeforeAnythingRuns) {
  Server s("yl-settings");
  s.start({"--workers", "0", "--max-run-cpu-hours", "0.5"});
  HttpClient c = s.client();
  const json api = get_json(c, "/api/v1/openapi.json");
  const json& props = api["components"]["schemas"]["YieldLocusSimulate"]["properties"];
  const std::string help = run_cli("yieldlocus --help");
  for (const auto& row : regimemap::cli::yieldlocus_settings()) {
    ASSERT_TRUE(props.contains(row.name)) << row.name;
    EXPECT_EQ(props[row.name]["x-flag"], row.flag);
    EXPECT_NE(help.find(row.flag), std::string::npos) << row.flag;
  }
  const regimemap::engine::ShearTestParams protocol;
  EXPECT_EQ(props["failure_rate"]["default"], protocol.failure_rate);
  EXPECT_EQ(props["pause_strain"]["default"], protocol.pause_strain);
  EXPECT_EQ(props["peak_search_strain"]["default"], protocol.peak_search_strain);
  EXPECT_EQ(props["load_ratios"]["items"]["maximum"], 1);
  EXPECT_TRUE(props.contains("particles"));  // the run parameters' rows, from their table
  EXPECT_FALSE(props.contains("mode"));
  EXPECT_FALSE(props.contains("threads"));  // a study's machine share is its jobs
  EXPECT_EQ(props["particles"],
            api["components"]["schemas"]["RunParameters"]["properties"]["particles"]);

  auto refused = [&](json sim, const std::string& field, const std::string& range) {
    const HttpResponse r = c.post("/api/v1/yieldloci", json{{"simulate", sim}});
    EXPECT_EQ(r.status, 400) << field << ": " << r.body;
    EXPECT_EQ(r.json().value("field", ""), field) << r.body;
    EXPECT_NE(r.json().value("detail", "").find(range), std::string::npos) << r.body;
  };
  json sim = cheap_simulate();
  sim["load_ratios"] = {0.3, 1.5};
  refused(sim, "simulate.load_ratios", "(0, 1)");
  sim = cheap_simulate();
  sim["replicas"] = 0;
  refused(sim, "simulate.replicas", "[1, 1000]");
  sim["replicas"] = 2.5;
  refused(sim, "simulate.replicas", "an integer in [1, 1000]");
  sim = cheap_simulate();
  sim["failure_rate"] = -1;
  refused(sim, "simulate.failure_rate", "(0, inf)");
  sim = cheap_simulate();
  sim["particles"] = 3;  // a run parameter: the engine's table's range
  refused(sim, "simulate.particles", "particles");
  sim = cheap_simulate();
  sim["colour"] = "red";
  refused(sim, "simulate.colour", "unknown field");
  sim = cheap_simulate();
  sim["threads"] = 1024;
  refused(sim, "simulate.threads", "unknown field");
  sim = cheap_simulate();
  sim["material"] = "glass-0.5mm";  // physical units need sigma_p_pa
  sim.erase("kstar");
  sim.erase("tstar");
  sim["shear_rate"] = 1;
  refused(sim, "simulate.sigma_p_pa", "sigma-p");
  sim.erase("shear_rate");  // a check that names it by its flag, named as the API names it
  sim["sigma_p_pa"] = 1000;
  refused(sim, "simulate.shear_rate", "shear-rate");
  sim["shear_rate"] = 0;
  refused(sim, "simulate.shear_rate", "(0, inf)");
  sim["shear_rate"] = 1;
  sim["tstar_sim"] = 0;  // an optional setting given is in its range too
  refused(sim, "simulate.tstar_sim", "(0, inf)");
  sim["material"] = "cheese";
  refused(sim, "simulate.material", "one of");

  // dear: 50000 particles to strain 200, each preshear ~1.1 CPU-hours; refused with the
  // estimate, nothing started
  sim = cheap_simulate();
  sim["particles"] = 50000;
  sim["max_strain"] = 200;
  const HttpResponse dear = c.post("/api/v1/yieldloci", json{{"simulate", sim}});
  EXPECT_EQ(dear.status, 422) << dear.body;
  EXPECT_EQ(dear.json().value("field", ""), "cost");
  const std::string why = dear.json().value("detail", "");
  EXPECT_NE(why.find("CPU-hours"), std::string::npos) << why;
  EXPECT_NE(why.find("at most 0.5 CPU-hours per run"), std::string::npos) << why;
  const fs::path dir = s.results().parent_path() / "yieldloci";
  EXPECT_TRUE(fs::is_empty(dir));  // no study was started by any of these
  EXPECT_TRUE(s.running());
}

// A cheap simulated test (100 particles, 2 packings, short strains) runs as its own process
// and ends with a locus whose every number has its error from the 2 replicas; a second study
// beyond the server's cap is refused (503); a restarted server finds the first on disk, and
// marks the one that died with the old server interrupted.
TEST(YieldLoci, ASimulatedTestRunsAsItsOwnProcessAndSurvivesARestart) {
  Server s("yl-simulate");
  s.start({"--workers", "0", "--max-yieldloci", "1"});
  HttpClient c = s.client();
  const auto t0 = std::chrono::steady_clock::now();
  const HttpResponse r = c.post("/api/v1/yieldloci", json{{"simulate", cheap_simulate()}});
  ASSERT_EQ(r.status, 202) << r.body;
  const std::string id = r.json()["id"];
  EXPECT_EQ(r.json()["cost"]["runs"], 8);  // 2 x (preshear + 3 shears to failure)
  const bool seen = eventually(
      [&] {
        for (pid_t p : s.workers())
          if (read_text("/proc/" + std::to_string(p) + "/cmdline").find("yieldlocus") !=
              std::string::npos)
            return true;
        return false;
      },
      5);
  EXPECT_TRUE(seen) << "no yieldlocus process among the server's children";
  const json done = wait_status(c, "/api/v1/yieldloci/" + id, {"done", "failed"}, 240);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(done.value("status", ""), "done") << done.dump();
  const json& res = done["result"];
  EXPECT_EQ(res["simulated"]["replicas"], 2);
  EXPECT_EQ(res["simulated"]["particles"], 100);
  // reproducible: the engine, every preshear parameter with its seed, the protocol
  EXPECT_EQ(res["simulated"]["engine_version"].get<std::string>().rfind("0.1.0", 0), 0u);
  EXPECT_EQ(res["simulated"]["preshear"]["particles"], 100);
  EXPECT_TRUE(res["simulated"]["preshear"].contains("seed"));
  EXPECT_TRUE(res["simulated"]["protocol"]["load_ratios"].is_array());
  const json& locus = res["locus"];
  ASSERT_TRUE(locus.is_object()) << res.dump();
  for (const char* k : {"tau_c", "sigma_c", "sigma_1", "ffc", "phi_lin", "phi_e"}) {
    ASSERT_TRUE(locus[k]["value"].is_number()) << k << " " << locus.dump();
    ASSERT_TRUE(locus[k]["se"].is_number()) << k << " " << locus.dump();
    EXPECT_TRUE(std::isfinite(locus[k]["se"].get<double>())) << k;
    EXPECT_GE(locus[k]["se"].get<double>(), 0) << k;
  }
  // the circles' relations hold in what the process reports: ff_c = sigma_1 / sigma_c, and
  // the major principal stress of steady flow exceeds the preshear load
  const double s1 = locus["sigma_1"]["value"], sc = locus["sigma_c"]["value"];
  if (sc > 0) {
    EXPECT_NEAR(locus["ffc"]["value"].get<double>(), s1 / sc, 1e-6 * s1 / sc);
  }
  EXPECT_GT(s1, res["sigma_p"].get<double>());
  std::fprintf(stderr,
               "simulated yield locus over HTTP: %.1f s wall, tau_c %.4g ± %.2g, "
               "phi_lin %.3g ± %.2g deg, ff_c %.3g ± %.2g\n",
               wall, locus["tau_c"]["value"].get<double>(), locus["tau_c"]["se"].get<double>(),
               locus["phi_lin"]["value"].get<double>(), locus["phi_lin"]["se"].get<double>(),
               locus["ffc"]["value"].get<double>(), locus["ffc"]["se"].get<double>());
  EXPECT_EQ(done["request"]["simulate"], cheap_simulate());

  // a preshear that cannot reach steady flow in its strain fails, saying why, with no result
  json short_preshear = cheap_simulate();
  short_preshear["max_strain"] = 6;  // fewer than the 8 blocks the steady state needs
  const HttpResponse r3 = c.post("/api/v1/yieldloci", json{{"simulate", short_preshear}});
  ASSERT_EQ(r3.status, 202) << r3.body;
  const json failed = wait_status(c, "/api/v1/yieldloci/" + r3.json()["id"].get<std::string>(),
                                  {"done", "failed"}, 120);
  EXPECT_EQ(failed.value("status", ""), "failed") << failed.dump();
  EXPECT_NE(failed.value("error", "").find("did not reach steady flow"), std::string::npos)
      << failed.dump();
  EXPECT_FALSE(failed.contains("result"));

  // a second, longer study dies with its server (kill -9); the restarted server reads both
  json longer = cheap_simulate();
  longer["max_strain"] = 400;
  longer["target_se"] = 0.001;  // runs to its strain limit
  longer["seed"] = 99;
  const HttpResponse r2 = c.post("/api/v1/yieldloci", json{{"simulate", longer}});
  ASSERT_EQ(r2.status, 202) << r2.body;
  const std::string id2 = r2.json()["id"];
  EXPECT_NE(id2, id);
  // one at a time on this server: a second while it runs is 503, not queued
  const HttpResponse busy = c.post("/api/v1/yieldloci", json{{"simulate", cheap_simulate()}});
  EXPECT_EQ(busy.status, 503) << busy.body;
  EXPECT_NE(busy.body.find("1 yield locus studies are running"), std::string::npos) << busy.body;
  // while it runs, its progress is read from its directory
  json running;
  const bool progressing = eventually(
      [&] {
        running = c.get("/api/v1/yieldloci/" + id2).json();
        return running.contains("progress") && running["progress"].contains("strain");
      },
      20);
  EXPECT_TRUE(progressing) << running.dump();
  EXPECT_EQ(running.value("status", ""), "running");
  EXPECT_EQ(running["progress"]["runs_total"], 8);
  s.kill9();
  s.start({"--workers", "0"});
  HttpClient c2 = s.client();
  const json again = get_json(c2, "/api/v1/yieldloci/" + id);
  EXPECT_EQ(again["status"], "done");
  EXPECT_EQ(again["result"], res);
  EXPECT_EQ(get_json(c2, "/api/v1/yieldloci/" + id2)["status"], "interrupted");
}
