// Model selection: which candidates the base fit's residual points to (screening), and the
// rules that adopt an effect or reject it, each with its reason.
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <boost/math/distributions/normal.hpp>
#include <cmath>

#include "calibrate/calibrator.hpp"
#include "engine/sidak.hpp"

namespace regimemap::calibrate::internal {

namespace {

// The residual patterns each candidate makes (covariates of the diagnosis, "offset" for a
// series' weighted mean): the screening probes first the candidates the residual points to.
const std::vector<std::string>& signature(const std::string& candidate) {
  static const std::vector<std::string> none;
  const Candidate* c = find_candidate(candidate);
  return c ? c->signature : none;
}

// The |t| the largest of m relations must reach to stand for what one relation at |t| = t1
// stands for (Sidak: the chance that any of m independent normal |t| exceeds it equals the chance
// that one exceeds t1). On noise alone the largest of the 6-12 relations a signature covers
// passes 2 far more often than 5 % of the time: the 12-row noise-only set put every candidate
// into a fit at |t| 2.1 (178 runs for no effect, against 74). The relations share their rows
// and correlate, so this is conservative for the budget, never for a verdict (the adoption
// rules decide those).
double sidak_t(double t1, int m) {
  if (m <= 1) return t1;
  const double alpha1 = 2 * boost::math::cdf(boost::math::complement(boost::math::normal(), t1));
  return engine::sidak_normal_quantile(alpha1, m, true);
}

// The two packings' squared difference per quantity, folded into spread2 (the largest so far);
// packings not run (rejected early) add nothing.
void widen_spread(Eigen::ArrayXd& spread2, const Evaluation& a, const Evaluation& b) {
  if (a.ok && b.ok && a.r.size() == spread2.size() && b.r.size() == spread2.size())
    spread2 = spread2.max((a.r - b.r).array().square());
}

}  // namespace

// One candidate's place in the screening (exposed for tests): its strongest |t| among the
// relations of its signature in the base fit's diagnosis, and where the data put it otherwise
// (every row at one rate and stiffness; the material's liquid content, NAN if undeclared).
Screen screen_candidate(const std::string& candidate, const json& diagnosis, double screen_min_t,
                        bool one_rate_and_stiffness, double liquid) {
  Screen s;
  s.name = candidate;
  const Candidate* cand = find_candidate(candidate);
  if (cand && cand->needs_liquid && liquid == 0) {
    s.excluded = true;
    s.placed = "the material is declared dry (material.liquid_content 0)";
  } else if (cand && cand->needs_liquid && liquid > 0) {
    s.preferred = true;
    s.placed =
        "first among the effects the residual points to equally: the material holds "
        "liquid (material.liquid_content " +
        Calibrator::fmt(liquid, 3) + ")";
  }
  const auto& sig = signature(candidate);
  int looked_at = 0;  // relations whose largest |t| is taken
  for (const json& rel : diagnosis["relations"]) {
    if (std::find(sig.begin(), sig.end(), rel["covariate"].get<std::string>()) == sig.end())
      continue;
    ++looked_at;
    if (std::abs(rel["t"].get<double>()) > s.pattern_t) {
      s.pattern_t = std::abs(rel["t"].get<double>());
      s.pattern = rel["residual"].get<std::string>() + " vs " + rel["covariate"].get<std::string>();
    }
  }
  if (std::find(sig.begin(), sig.end(), "offset") != sig.end())
    for (const json& off : diagnosis["offsets"]) {
      if (off["residual"] != "stress_ratio") continue;
      ++looked_at;
      if (std::abs(off["t"].get<double>()) > s.pattern_t) {
        s.pattern_t = std::abs(off["t"].get<double>());
        s.pattern = "offset of " + off["residual"].get<std::string>();
      }
    }
  s.relations = looked_at;
  s.min_t = sidak_t(screen_min_t, looked_at);
  if (cand && cand->acts_through_rate_or_stiffness && one_rate_and_stiffness) {
    // its patterns along the measured rate and stress are the stress's own (at one shear
    // rate ln I = -ln(sigma)/2 + const): the wet set's blind run fitted restitution and
    // the contact exponent first on them, 18 of its 36 minutes for nothing
    s.placed =
        "last: every row runs inside the rate-independent limit at one t* and I, "
        "where " +
        cand->parameter_name +
        " moves every row alike, as mu does (the "
        "residual's " +
        (s.pattern.empty() ? std::string("pattern") : s.pattern) + " at |t| " +
        Calibrator::fmt(s.pattern_t, 3) + " is not its)";
    s.pattern_t = 0;
    s.pattern.clear();
  }
  return s;
}

// Strongest pattern first; among equal patterns (candidates of one signature) the preferred.
void order_screens(std::vector<Screen>& screens) {
  std::stable_sort(screens.begin(), screens.end(), [](const Screen& a, const Screen& b) {
    if (a.pattern_t != b.pattern_t) return a.pattern_t > b.pattern_t;
    return a.preferred && !b.preferred;
  });
}

// 4. screening: the budget goes first to what the residual points to. The base fit's residual
// (mu refit) is diagnosed; each candidate's signature (the covariates its effect moves the
// residual along) gives its strongest |t|, and the candidates are fitted in that order, while
// the budget lasts. Where a candidate's pattern stays below screen_min_t, corrected for the
// number of relations its strongest |t| was taken from (sidak_t), and the base fit's chi2 is
// consistent with the errors (p >= 0.05), there is nothing for it to explain: it is not fitted.
void Calibrator::screen(Loop& loop) {
  const int lo_steps = loop.lo_steps, hi_steps = loop.hi_steps;
  const Fit& fb = loop.fb;
  const Evaluation& hb = loop.hb;
  const long n = loop.n;
  const json diagnosis_base = diagnose_fit(loop, fb, hb);
  const double base_dof = static_cast<double>(n - 1);
  const double base_p = base_dof > 0 && std::isfinite(fb.eval.chi2)
                            ? boost::math::cdf(boost::math::complement(
                                  boost::math::chi_squared(base_dof), fb.eval.chi2))
                            : NAN;
  const bool base_consistent = std::isfinite(base_p) && base_p >= 0.05;
  // every row inside the rate-independent limit: all run at one (t*_sim, I_sim)
  const bool one_rate_and_stiffness =
      !data_.rows.empty() && mapped_rows().size() == data_.rows.size();
  const double liquid = data_.liquid_content;
  std::vector<Screen> screens;
  for (const std::string& c : opt_.candidates)
    screens.push_back(
        screen_candidate(c, diagnosis_base, opt_.screen_min_t, one_rate_and_stiffness, liquid));
  order_screens(screens);
  std::vector<std::size_t> fit_order;
  for (std::size_t k = 0; k < screens.size(); ++k) {
    Screen& s = screens[k];
    if (s.excluded)
      s.reason = "not fitted: " + s.placed + "; a fit would cost " +
                 std::to_string(candidate_fit_runs(lo_steps)) + "-" +
                 std::to_string(candidate_fit_runs(hi_steps)) + " runs";
    else if (base_consistent && s.pattern_t < s.min_t)
      s.reason = "not fitted: the base fit's residual is consistent with the errors (p " +
                 fmt(base_p, 2) + ") and shows no pattern this effect makes (strongest |t| " +
                 fmt(s.pattern_t, 3) + " of " + std::to_string(s.relations) + " relations, below " +
                 fmt(s.min_t, 3) + ": |t| " + fmt(opt_.screen_min_t, 2) +
                 " for one relation, corrected for the " + std::to_string(s.relations) +
                 " looked at); a fit would cost " + std::to_string(candidate_fit_runs(lo_steps)) +
                 "-" + std::to_string(candidate_fit_runs(hi_steps)) + " runs" +
                 (s.placed.empty() ? "" : "; " + s.placed);
    else
      fit_order.push_back(k);
  }
  loop.diagnosis_base = diagnosis_base;
  loop.base_p = base_p;
  loop.one_rate_and_stiffness = one_rate_and_stiffness;
  loop.screens = std::move(screens);
  loop.fit_order = std::move(fit_order);
}

// A fit's residual at every kept row (its fitted rows, then its held-out ones), diagnosed
// against the covariates: what the screening reads.
json Calibrator::diagnose_fit(const Loop& loop, const Fit& f, const Evaluation& held) const {
  std::vector<RunSummary> runs = f.eval.runs;
  if (held.ok) runs.insert(runs.end(), held.runs.begin(), held.runs.end());
  return diagnose(compare(loop.all, runs), loop.all, loop.e_all.runs);
}

// Forward selection: once a fitted effect holds where its fit could not have chosen it (the
// second packing's chi2 fell from the base fit's at z >= adopt_min_parameter_z, and the held-out
// rows' chi2 fell), the candidates still to be fitted are screened again on its residual, as
// the base fit's was: one whose pattern that residual no longer shows is not fitted (a fit costs
// 10-20 minutes of shear tests on a yield-locus set), and one whose signature is the held
// effect's, where the material's declaration preferred the held one (a liquid: bridges over a
// constant pull-off), is not fitted either: the data cannot tell the two apart, the declaration
// can. The adoption rules still decide whether the held effect is adopted.
void Calibrator::rescreen_after(Loop& loop, std::size_t pos) {
  const Fit& f = loop.fits.back();
  const Fit& fb = loop.fb;
  if (!f.rejected_early.empty() || !f.second.ok || !fb.second.ok) return;
  const double c = std::max(1.0, f.final.chi2 / std::max<long>(1, loop.n - 2));
  const double z_second = std::sqrt(std::max(0.0, fb.second.chi2 - f.second.chi2) / c);
  // the held-out rows weighed as choose() weighs them, with the packings' differences known
  // so far (the base fit's pair and this fit's)
  Evaluation hb = loop.hb, h = loop.held.back();
  if (hb.ok) {
    Eigen::ArrayXd spread2 = Eigen::ArrayXd::Zero(hb.r.size());
    widen_spread(spread2, loop.hb_a, loop.hb_b);
    widen_spread(spread2, loop.held_a.back(), loop.held_b.back());
    widen_by(hb, spread2, 0.25);
    widen_by(h, spread2, 0.25);
  }
  const bool held_fell = !hb.ok || (h.ok && h.chi2 < hb.chi2);
  if (!(z_second >= opt_.adopt_min_parameter_z) || !held_fell) return;
  const json diagnosis = diagnose_fit(loop, f, h);
  const Screen& held = loop.screens[loop.fit_screen.back()];
  const Candidate* hc = find_candidate(held.name);
  const std::string after =
      "not fitted: " + held.name + ", fitted before it, holds (its second packing's chi2 fell " +
      fmt(fb.second.chi2 - f.second.chi2) + " from the base fit's, z " + fmt(z_second) +
      (hb.ok ? "; its held-out rows' chi2 " + fmt(hb.chi2) + " -> " + fmt(h.chi2) : "") + ")";
  for (std::size_t q = pos + 1; q < loop.fit_order.size(); ++q) {
    Screen& s = loop.screens[loop.fit_order[q]];
    const Candidate* sc = find_candidate(s.name);
    if (held.preferred && hc && sc && sc->signature == hc->signature) {
      s.reason = after + "; " + s.name + " makes the same residual pattern, which the data " +
                 "cannot tell from " + held.name + "'s, and the declared material chose (" +
                 held.placed + ")";
      continue;
    }
    const Screen again = screen_candidate(s.name, diagnosis, opt_.screen_min_t,
                                          loop.one_rate_and_stiffness, data_.liquid_content);
    if (again.pattern_t < again.min_t)
      s.reason = after + ", and its residual shows no pattern this effect makes (strongest |t| " +
                 fmt(again.pattern_t, 3) + " of " + std::to_string(again.relations) +
                 " relations, below " + fmt(again.min_t, 3) + ")";
  }
}

// the screening in the report: every candidate in its order, fitted or not, and why
json Calibrator::screening_json(const Loop& loop) const {
  const int lo_steps = loop.lo_steps, hi_steps = loop.hi_steps;
  const std::vector<Screen>& screens = loop.screens;
  json screening = json::array();
  for (std::size_t k = 0; k < screens.size(); ++k) {
    const Screen& s = screens[k];
    screening.push_back(
        {{"name", s.name},
         {"order", k + 1},
         {"pattern_t", s.pattern_t},
         {"pattern", s.pattern.empty() ? json(nullptr) : json(s.pattern)},
         {"relations", s.relations},
         {"min_t", s.min_t},
         {"fitted", s.fitted},
         {"reason", s.reason},
         {"fit_cost_runs",
          {{"min", candidate_fit_runs(lo_steps)}, {"max", candidate_fit_runs(hi_steps)}}}});
  }
  return screening;
}

// 4. choose: QAICc with the overdispersion of the best-fitting model, and held-out error.
// The criterion's chi2 counts every row: the fitted rows plus the held-out rows as
// predictions at the fitted parameters. Fitted rows alone let the chaotic run noise decide (a
// candidate whose runs happened to land close to a few noisy rows wins, as restitution did
// over the true, load-dependent friction on another build of the engine); predictions of rows
// the fit never saw weigh only what generalises, and over-fitting costs chi2 there.
// Packings that disagree at a model's fitted parameters: a row near jamming can be stable at
// the declared properties and bistable at a candidate's (one packing jams, the other flows;
// on the worked example the friction fit's second packing lost 6500 in chi2 at one such row).
// Each quantity's simulation variance in the comparison is at least what the two packings'
// difference d at the same parameters shows (d^2 / 2 for one packing, d^2 / 4 for their mean),
// the largest over the models compared, so that one row's bistability decides no choice.
// The held-out rows alike, from the two packings each model's held-out prediction is the mean
// of: on the worked example (N 250, seed 2) one held-out row of the friction fit came out 3.4x
// the measurement against a stated 0.05 in ln, and its chi2 of 1058 outweighed everything the
// fit had shown.
// Of the supported candidates the best by QAICc. One within min_ic_gain is named as an
// alternative the data cannot rule out. (The held-out RMS used to break such ties: an
// unweighted statistic of 3 rows whose weighted chi2 is already in the criterion, it flipped
// with the run noise, 0.067 against 0.071, and named cohesion for hidden friction.) A rival
// within min_ic_separation: the data support both about equally, and naming one would be a
// coin toss between effects of different physics (on the +-30% size-spread set, whose true
// effect the budget left unfitted, load-dependent friction and cohesion gained 15.4 and 15.0
// on the same residual), so none is chosen and the tied are named.
IcChoice choose_by_ic(const std::vector<double>& ic, const std::vector<std::size_t>& supported,
                      double min_ic_gain, double min_ic_separation) {
  IcChoice c;
  for (std::size_t k : supported)
    if (c.chosen < 0 || ic[k] < ic[c.chosen]) c.chosen = static_cast<int>(k);
  if (c.chosen < 0) return c;
  const double best = ic[c.chosen];
  for (std::size_t k : supported)
    if (static_cast<int>(k) != c.chosen && ic[k] - best < min_ic_gain) c.alternatives.push_back(k);
  for (std::size_t k : supported)
    if (static_cast<int>(k) != c.chosen && ic[k] - best < min_ic_separation) c.tied.push_back(k);
  if (!c.tied.empty()) {
    c.tied.insert(c.tied.begin(), static_cast<std::size_t>(c.chosen));
    c.chosen = -1;
  }
  return c;
}

void Calibrator::choose(Loop& loop) {
  Fit& fb = loop.fb;
  std::vector<Fit>& fits = loop.fits;
  std::vector<Evaluation>& held = loop.held;
  Evaluation& hb = loop.hb;
  const long n = loop.n;
  const std::vector<Screen>& screens = loop.screens;
  const std::vector<std::size_t>& fit_screen = loop.fit_screen;
  Eigen::ArrayXd spread2 = Eigen::ArrayXd::Zero(n);
  widen_spread(spread2, fb.eval, fb.second);
  for (const Fit& f : fits) widen_spread(spread2, f.eval, f.second);
  // and a row that flipped at --max-particles within any fit, by its jump (fitting.cpp)
  auto add_flips = [&](const Fit& f) {
    if (f.flip2.size() == n) spread2 = spread2.max(f.flip2);
  };
  add_flips(fb);
  for (const Fit& f : fits) add_flips(f);
  auto reweigh_fit = [&](Fit& f) {
    widen_by(f.final, spread2, 0.25);
    widen_by(f.second, spread2, 0.5);
  };
  reweigh_fit(fb);
  for (Fit& f : fits) reweigh_fit(f);
  const long n_held = hb.ok ? static_cast<long>(hb.r.size()) : 0;
  Eigen::ArrayXd held_spread2 = Eigen::ArrayXd::Zero(n_held);
  widen_spread(held_spread2, loop.hb_a, loop.hb_b);
  for (std::size_t k = 0; k < held.size(); ++k)
    widen_spread(held_spread2, loop.held_a[k], loop.held_b[k]);
  widen_by(hb, held_spread2, 0.25);
  for (Evaluation& h : held) widen_by(h, held_spread2, 0.25);
  json bistable_at_fit = json::array();
  auto list_bistable = [&](const std::vector<std::size_t>& rows, const Eigen::ArrayXd& s2,
                           const Evaluation& at, bool held_out) {
    const std::vector<Quantity> q = quantities(rows);
    for (long k = 0; k < s2.size(); ++k)
      if (at.ok && std::sqrt(s2[k]) > 3.0 * std::sqrt(2.0) * at.sigma[k])
        bistable_at_fit.push_back({{"line", data_.rows[q[k].row].line},
                                   {"quantity", q[k].what},
                                   {"held_out", held_out},
                                   {"packing_difference_ln", std::sqrt(s2[k])}});
  };
  list_bistable(fit_rows_, spread2, fb.eval, false);
  list_bistable(heldout_rows_, held_spread2, loop.hb_a, true);
  const long n_ic = n + n_held;
  auto chi2_ic = [&](const Fit& f, const Evaluation& h) {
    if (!f.final.ok) return kInf;  // rejected by its own fit, never evaluated at two packings
    return f.final.chi2 + (n_held > 0 ? (h.ok ? h.chi2 : kInf) : 0.0);
  };
  const double base_chi2_ic = chi2_ic(fb, hb);
  double c_hat = base_chi2_ic / std::max<long>(1, n_ic - 1);
  for (std::size_t k = 0; k < fits.size(); ++k)
    c_hat = std::min(c_hat, chi2_ic(fits[k], held[k]) / std::max<long>(1, n_ic - 2));
  c_hat = std::max(1.0, c_hat);
  const double base_ic = aicc(base_chi2_ic, c_hat, n_ic, 1);
  const double base_heldout = hb.ok ? rms(hb.r) : NAN;
  json candidates = json::array();
  std::vector<std::size_t> supported;
  int chosen = -1;
  for (std::size_t k = 0; k < fits.size(); ++k) {
    const Fit& f = fits[k];
    const double chi2_all = chi2_ic(f, held[k]);
    const double ic = aicc(chi2_all, c_hat, n_ic, 2), b = bic(chi2_all, c_hat, n_ic, 2);
    const double hr = held[k].ok ? rms(held[k].r) : NAN;
    const OwnVerdict own = own_verdict(f);
    const bool at_bound = own.at_bound;
    const double z_off = own.z_off;
    // the evidence from the fit: what moving the parameter from "off" to its fitted value did
    // to the chi2 of the second packing, which the fit never saw (mu at each model's own fit):
    // a likelihood-ratio z, sqrt(delta chi2 / c). A fit that merely followed its own runs'
    // noise gains nothing there.
    const double d_chi2_second = fb.second.ok && f.second.ok ? fb.second.chi2 - f.second.chi2 : NAN;
    const double z_second =
        std::isfinite(d_chi2_second) ? std::sqrt(std::max(0.0, d_chi2_second) / c_hat) : NAN;
    const bool holds = std::isfinite(z_second) && z_second >= opt_.adopt_min_parameter_z;
    const bool significant =
        holds && (!std::isfinite(z_off) || z_off >= opt_.adopt_min_parameter_z);
    const bool ic_ok = ic <= base_ic - opt_.adopt_min_ic_gain && !at_bound && significant;
    // held out: clearly better than the base fit, and within a few noise levels of the data
    // (an effect that leaves most of the residual does not explain it)
    const double held_noise =
        held[k].ok ? std::sqrt(held[k].sigma.squaredNorm() / held[k].sigma.size()) : NAN;
    // The ratio rule has power only where the two held-out RMS errors differ by more than the
    // noise of an RMS over the held-out quantities, ~ noise sqrt(2 / n): on 3 rows at noise 0.05
    // that is 0.04, and 0.062 against 0.059 vetoed a candidate that won the criterion (which
    // counts the held-out rows too) by 18.8. There the ratio rule abstains and says so.
    const double ratio_resolution =
        held[k].ok ? held_noise * std::sqrt(2.0 / std::max<long>(1, held[k].r.size())) : NAN;
    const bool ratio_abstains = std::isfinite(hr) && std::abs(hr - base_heldout) < ratio_resolution;
    // The held-out rows' own evidence, as the second packing's: what the candidate's fit did to
    // their chi2, a likelihood-ratio z. A fixed 25% cut in RMS asks more than the rows can show
    // where their noise is comparable to the effect: the weak-rolling set's 0.105 -> 0.080 (3
    // rows at noise 0.031) is a chi2 fall of ~14, z ~2 after overdispersion, and was vetoed.
    const double d_chi2_held = hb.ok && held[k].ok ? hb.chi2 - held[k].chi2 : NAN;
    const double z_held =
        std::isfinite(d_chi2_held) ? std::sqrt(std::max(0.0, d_chi2_held) / c_hat) : NAN;
    const bool held_significant = std::isfinite(z_held) && z_held >= opt_.adopt_min_parameter_z;
    const bool ratio_ok = std::isfinite(hr) && (hr <= opt_.adopt_max_heldout_ratio * base_heldout ||
                                                held_significant || ratio_abstains);
    const bool noise_ok = std::isfinite(hr) && hr <= opt_.adopt_max_heldout_noise * held_noise;
    const bool held_ok = heldout_rows_.empty() || (ratio_ok && noise_ok);
    // which rule decided, in words
    std::string decided;
    if (!f.rejected_early.empty())
      decided = "rejected: " + f.rejected_early;
    else if (at_bound)
      decided = "rejected: its parameter ends on a bound of its range";
    else if (!holds)
      decided = "rejected: its fit does not hold at the second packing (delta chi2 " +
                fmt(d_chi2_second) + " from the effect switched off, z " + fmt(z_second) +
                "; needs " + fmt(opt_.adopt_min_parameter_z) + ")";
    else if (!significant)
      decided = "rejected: " + own.off_reason(opt_.adopt_min_parameter_z);
    else if (!(ic <= base_ic - opt_.adopt_min_ic_gain))
      decided = "rejected by the criterion: delta QAICc " + fmt(ic - base_ic) + " (needs <= -" +
                fmt(opt_.adopt_min_ic_gain) + ")";
    else if (!heldout_rows_.empty() && !ratio_ok)
      decided = "rejected by the held-out rows: RMS " + fmt(hr) + " against the base fit's " +
                fmt(base_heldout) + " (needs <= " + fmt(opt_.adopt_max_heldout_ratio) +
                "x, resolvable to " + fmt(ratio_resolution, 2) +
                ", or a fall of their chi2 at z >= " + fmt(opt_.adopt_min_parameter_z) + ": z " +
                fmt(z_held) + ")";
    else if (!heldout_rows_.empty() && !noise_ok)
      decided = "rejected by the held-out rows: RMS " + fmt(hr) + " is more than " +
                fmt(opt_.adopt_max_heldout_noise) + "x their noise " + fmt(held_noise, 2);
    else
      decided = "supported by the criterion (delta QAICc " + fmt(ic - base_ic) + ")" +
                (heldout_rows_.empty() ? std::string()
                 : ratio_abstains      ? "; the held-out ratio rule abstained: RMS " + fmt(hr) +
                                        " against " + fmt(base_heldout) +
                                        " is within their resolution " + fmt(ratio_resolution, 2)
                                  : "; held-out RMS " + fmt(hr) + " against " + fmt(base_heldout) +
                                        (hr <= opt_.adopt_max_heldout_ratio * base_heldout
                                             ? std::string()
                                             : " (their chi2 fell at z " + fmt(z_held) + ")"));
    json cj = {
        {"name", f.model.name},
        {"parameters", parameters_json(f)},
        {"aicc", std::isfinite(ic) ? json(ic) : json(nullptr)},
        {"bic", std::isfinite(b) ? json(b) : json(nullptr)},
        {"delta_aicc", std::isfinite(ic) ? json(ic - base_ic) : json(nullptr)},
        {"chi2", f.eval.chi2},
        {"chi2_two_packings", f.final.ok ? json(f.final.chi2) : json(nullptr)},
        {"rejected_early", !f.rejected_early.empty()},
        {"chi2_heldout", held[k].ok ? json(held[k].chi2) : json(nullptr)},
        {"rms_log_error", rms(f.eval.r)},
        {"heldout_rms_log_error", std::isfinite(hr) ? json(hr) : json(nullptr)},
        {"heldout_residuals", heldout_residuals_json(held[k])},
        {"supported", ic_ok && held_ok},
        {"decided_by", decided},
        {"heldout_ratio_abstained", ratio_abstains},
        {"parameter_at_bound", at_bound},
        {"parameter_z_from_off", std::isfinite(z_off) ? json(z_off) : json(nullptr)},
        {"se_from", f.se_from.back()},
        {"chi2_second_packing", f.second.ok ? json(f.second.chi2) : json(nullptr)},
        {"delta_chi2_second_packing",
         std::isfinite(d_chi2_second) ? json(d_chi2_second) : json(nullptr)},
        {"z_second_packing", std::isfinite(z_second) ? json(z_second) : json(nullptr)},
        {"converged", f.converged},
        {"stop", f.stop},
        {"screening_pattern_t", screens[fit_screen[k]].pattern_t},
        {"heldout_noise_rms_log", std::isfinite(held_noise) ? json(held_noise) : json(nullptr)},
        {"heldout_z", std::isfinite(z_held) ? json(z_held) : json(nullptr)},
        {"iterations", f.iterations},
        {"trace", f.trace}};
    if (!f.note.empty()) cj["note"] = f.note;
    candidates.push_back(cj);
    if (ic_ok && held_ok) supported.push_back(k);
  }
  // Of the supported candidates the best by QAICc. One within the margin is named as an
  // alternative the data cannot rule out. (The held-out RMS used to break such ties: an
  // unweighted statistic of 3 rows whose weighted chi2 is already in the criterion, it flipped
  // with the run noise, 0.067 against 0.071, and named cohesion for hidden friction.)
  std::vector<double> ics(candidates.size(), kInf);
  for (std::size_t k : supported) ics[k] = candidates[k]["aicc"].get<double>();
  const IcChoice pick =
      choose_by_ic(ics, supported, opt_.adopt_min_ic_gain, opt_.adopt_min_ic_separation);
  std::string choice_note;
  json alternatives = json::array();
  for (std::size_t k : pick.alternatives) alternatives.push_back(candidates[k]["name"]);
  if (!pick.tied.empty()) {
    json tied = json::array();
    for (std::size_t k : pick.tied) tied.push_back(candidates[k]["name"]);
    choice_note = "none adopted: " + tied.dump() + " lie within " +
                  fmt(opt_.adopt_min_ic_separation) +
                  " of each other in QAICc, so the data support them about equally; rows "
                  "that separate them: calibrate --plan";
    for (std::size_t k : pick.tied)
      candidates[k]["decided_by"] = candidates[k]["decided_by"].get<std::string>() +
                                    "; not adopted: within " + fmt(opt_.adopt_min_ic_separation) +
                                    " of " + tied.dump() + " in QAICc";
    alternatives = tied;
  } else if (!alternatives.empty()) {
    choice_note = "within " + fmt(opt_.adopt_min_ic_gain) +
                  " of the chosen QAICc: " + alternatives.dump() +
                  "; the data barely tell them apart";
  }
  chosen = pick.chosen;
  loop.bistable_at_fit = bistable_at_fit;
  loop.n_ic = n_ic;
  loop.base_chi2_ic = base_chi2_ic;
  loop.c_hat = c_hat;
  loop.base_ic = base_ic;
  loop.candidates = candidates;
  loop.chosen = chosen;
  loop.alternatives = alternatives;
  loop.choice_note = choice_note;
}

}  // namespace regimemap::calibrate::internal
