// Bad input is rejected naming the field and its allowed range; canonical keys are stable.
#include <gtest/gtest.h>

#include <functional>

#include "engine/params.hpp"
#include "schema/canonical.hpp"

using namespace regimemap;
using engine::ParamError;
using engine::RunParams;

namespace {
void expect_rejected(const std::function<void(RunParams&)>& spoil, const std::string& field,
                     const std::string& range) {
  RunParams p;
  spoil(p);
  try {
    engine::validate(p);
    ADD_FAILURE() << field << " accepted";
  } catch (const ParamError& e) {
    EXPECT_EQ(e.field, field);
    EXPECT_NE(std::string(e.what()).find(range), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(Params, RangesNameTheField) {
  expect_rejected([](RunParams& p) { p.nu = 0.0; }, "nu", "(0, 0.74)");
  expect_rejected([](RunParams& p) { p.nu = 0.74; }, "nu", "(0, 0.74)");
  expect_rejected([](RunParams& p) { p.nu = NAN; }, "nu", "(0, 0.74)");
  expect_rejected([](RunParams& p) { p.kstar = 0; }, "kstar", "(0, 1e+20]");
  expect_rejected([](RunParams& p) { p.kstar = 4e39; }, "kstar", "(0, 1e+20]");
  expect_rejected([](RunParams& p) { p.mu = -0.1; }, "mu", "[0, inf)");
  expect_rejected([](RunParams& p) { p.eps = 0; }, "eps", "(0, 1]");
  expect_rejected([](RunParams& p) { p.eps = 1.01; }, "eps", "(0, 1]");
  expect_rejected([](RunParams& p) { p.law = "power", p.exponent = 0; }, "exponent", "(0, inf)");
  expect_rejected([](RunParams& p) { p.particles = 49; }, "particles", "[50, 2000000]");
  expect_rejected([](RunParams& p) { p.law = "spring"; }, "law", "linear, hertz, power");
  expect_rejected([](RunParams& p) { p.dt_fraction = 0.05; }, "dt_fraction", "(0, 0.02]");
  RunParams ok;
  EXPECT_NO_THROW(engine::validate(ok));
}

TEST(Params, KeyIgnoresThreadsButNotPhysics) {
  RunParams a, b;
  b.threads = 7;
  EXPECT_EQ(schema::run_key(a, "v"), schema::run_key(b, "v"));
  b.mu = 0.4;
  EXPECT_NE(schema::run_key(a, "v"), schema::run_key(b, "v"));
  EXPECT_NE(schema::run_key(a, "v1"), schema::run_key(a, "v2"));
  EXPECT_EQ(schema::run_key(a, "v").size(), 64u);
}

TEST(Params, JsonRequestsValidated) {
  const auto ok = schema::params_from_json(
      nlohmann::json::parse(R"({"mode":"volume","nu":0.58,"kstar":1e5,"mu":0.5,"eps":0.7})"));
  EXPECT_DOUBLE_EQ(ok.nu, 0.58);
  auto field_of = [](const char* body) {
    try {
      schema::params_from_json(nlohmann::json::parse(body));
    } catch (const ParamError& e) {
      return e.field;
    }
    return std::string("accepted");
  };
  EXPECT_EQ(field_of(R"({"nu":0.8,"kstar":1e5,"mu":0.5,"eps":0.7})"), "nu");
  EXPECT_EQ(field_of(R"({"nu":0.5,"kstar":"stiff","mu":0.5,"eps":0.7})"), "kstar");
  EXPECT_EQ(field_of(R"({"nu":0.5,"kstar":1e5,"mu":0.5})"), "eps");
  EXPECT_EQ(field_of(R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"colour":1})"), "colour");
  EXPECT_EQ(field_of(R"({"mode":"fluid","nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7})"), "mode");
  EXPECT_EQ(field_of(R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"particles":1e12})"), "particles");
  EXPECT_EQ(field_of(R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"seed":1e30})"), "seed");
  EXPECT_EQ(field_of(R"({"nu":0.5,"kstar":1e5,"mu":0.5,"eps":0.7,"particles":4294967346})"),
            "particles");
}
