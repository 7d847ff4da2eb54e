#include <iostream>
#include <random>

#include "engine/params.hpp"
#include "schema/canonical.hpp"

// Sub-model coefficients: RunParams fields before the coefficient store (issue 17), stored by
// their table name after it. Build with -DCOEFFICIENT_STORE for the later trees.
#ifdef COEFFICIENT_STORE
#define SET_COEFFICIENT(p, name, value) (p).set_coefficient(#name, value)
#else
#define SET_COEFFICIENT(p, name, value) (p).name = (value)
#endif
using namespace regimemap;
using nlohmann::json;
int main() {
  std::mt19937_64 g(42);
  std::uniform_real_distribution<double> u(0, 1);
  auto pick = [&](std::vector<std::string> v) { return v[g() % v.size()]; };
  for (int i = 0; i < 3000; ++i) {
    engine::RunParams p;
    p.mode = u(g) < 0.5 ? engine::Mode::volume : engine::Mode::stress;
    p.nu = 0.3 + 0.4 * u(g);
    p.law = pick({"linear", "hertz", "power"});
    p.exponent = 0.5 + 2 * u(g);
    p.tstar = 1e-6 + 1e-3 * u(g);
    p.kstar = std::pow(10, 2 + 5 * u(g));
    p.mu = u(g);
    p.eps = 0.1 + 0.9 * u(g);
    p.damping = pick({"", "tsuji", "linear"});
    p.tangential = pick({"", "mindlin", "linear_history"});
    p.friction = pick({"coulomb", "load_dependent"});
    p.coulomb_cap = pick({"abs", "positive"});
    p.torque_arm = pick({"radius", "contact_point"});
    SET_COEFFICIENT(p, friction_alpha, 0.1 + u(g));
    SET_COEFFICIENT(p, friction_fref, 1e-4 + 0.1 * u(g));
    p.cohesion = pick({"none", "constant"});
    SET_COEFFICIENT(p, cohesion_force, 1e-4 * u(g));
    p.rolling = pick({"none", "constant_torque"});
    SET_COEFFICIENT(p, rolling_mu, 0.3 * u(g));
    p.kt_ratio = 0.1 + u(g);
    p.particles = 50 + g() % 5000;
    p.polydispersity = 0.4 * u(g);
    p.seed = g() >> 1;
    p.target_se = 0.01 + 0.1 * u(g);
    p.target_se_nu = 1e-4 + 1e-3 * u(g);
    p.max_strain = 1 + 500 * u(g);
    p.dt_fraction = 0.001 + 0.019 * u(g);
    p.growth_strain = 5 * u(g);
    p.block_strain = 0.1 + 2 * u(g);
    p.min_blocks = 4 + g() % 20;
    p.skin = 0.01 + 0.5 * u(g);
    p.overlap_mean_limit = 0.01 + 0.1 * u(g);
    p.overlap_max_limit = 0.1 + 0.5 * u(g);
    p.threads = 1 + g() % 8;
    std::string verdict = "ok";
    try {
      engine::validate(p);
    } catch (const engine::ParamError& e) {
      verdict = "reject " + e.field + ": " + e.what();
    }
    std::cout << "P " << schema::canonical_params_string(p) << " " << schema::run_key(p, "v") << " "
              << verdict << "\n";
    // and the JSON path
    json j = schema::canonical_params(p);
    if (p.mode == engine::Mode::volume) j.erase("target_se_nu");
    if (u(g) < 0.3) j.erase("damping");
    if (u(g) < 0.3) j.erase("tangential");
    j.erase("exponent");
    if (p.law == "power") j["exponent"] = p.exponent;
    try {
      auto q = schema::params_from_json(j);
      std::cout << "J " << schema::run_key(q, "v") << "\n";
    } catch (const engine::ParamError& e) {
      std::cout << "J reject " << e.field << ": " << e.what() << "\n";
    }
  }
  // hostile JSON bodies
  std::vector<std::string> bodies = {
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"damping":"foo"})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"tangential":"bogus"})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"law":"hertz","damping":"linear"})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"spatial_sort":"on"})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"threads":0})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"threads":3})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"min_blocks":2})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"min_blocks":2.5})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"seed":-1})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"seed":"x"})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"law":3})",
      R"({"mode":"stress","tstar":0.1,"kstar":1e5,"mu":0.5,"eps":0.7})",
      R"({"mode":"stress","tstar":0.01,"kstar":1e5,"mu":0.5,"eps":0.7,"law":"hertz"})",
      R"({"mode":"stress","kstar":1e5,"mu":0.5,"eps":0.7})",
      R"({"mode":"stress","tstar":0.001,"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7})",
      R"({"nu":0.5,"tstar":0.001,"kstar":1e5,"mu":0.5,"eps":0.7})",
      R"({"nu":0.5,"target_se_nu":0.001,"kstar":1e5,"mu":0.5,"eps":0.7})",
      R"({"kstar":1e5,"mu":0.5,"eps":0.7})",
      R"({"nu":0.5,"mu":0.5,"eps":0.7})",
      R"({"nu":0.5,"kstar":1e5,"eps":0.7})",
      R"([1,2])",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"cohesion":"constant","cohesion_force":0.1})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"friction":"coulomb","friction_alpha":0})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"mode":3})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"particles":100.5})",
      R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"particles":true})",
      R"({"nu":null,"kstar":1e5,"mu":0.5,"eps":0.7})",
  };
  for (auto& b : bodies) {
    try {
      auto q = schema::params_from_json(json::parse(b));
      std::cout << "B " << b << " -> " << schema::canonical_params_string(q)
                << " threads=" << q.threads << "\n";
    } catch (const engine::ParamError& e) {
      std::cout << "B " << b << " -> reject " << e.field << ": " << e.what() << "\n";
    }
  }
}
