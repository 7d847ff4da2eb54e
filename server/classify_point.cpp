#include "server/classify_point.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <stdexcept>

#include "io/summary_json.hpp"
#include "regime/classifier.hpp"
#include "regime/regime_json.hpp"

namespace regimemap::server {

using nlohmann::json;

SlopeFit weighted_slope(const std::vector<double>& x, const std::vector<double>& y,
                        const std::vector<double>& sigma) {
  const regime::Slope s = regime::weighted_slope(x, y, sigma);
  return {s.value, s.se};
}

schema::Classification classify_point(const std::string& mode,
                                      const std::vector<schema::ClassifyRun>& runs) {
  if (mode != "volume" && mode != "stress")
    throw std::invalid_argument("unknown mode \"" + mode + "\"");
  // Summaries by role, the replicas of a role (same role, other seeds) in key order; a malformed
  // stored summary counts as a missing run (noted).
  std::vector<const schema::ClassifyRun*> sorted;
  for (const auto& r : runs) sorted.push_back(&r);
  std::sort(sorted.begin(), sorted.end(),
            [](const auto* a, const auto* b) { return a->key < b->key; });
  std::map<std::string, std::vector<std::unique_ptr<engine::RunSummary>>> by_role;
  std::vector<std::string> notes;
  for (const schema::ClassifyRun* r : sorted) {
    try {
      by_role[r->role].push_back(
          std::make_unique<engine::RunSummary>(io::summary_from_json(r->summary)));
    } catch (const std::exception& e) {
      notes.push_back("run " + r->key + " (" + r->role + "): unreadable summary: " + e.what());
    }
  }
  auto at = [&](const char* role) -> const engine::RunSummary* {
    auto it = by_role.find(role);
    return it == by_role.end() ? nullptr : it->second.front().get();
  };
  auto more = [&](const char* role) {
    std::vector<const engine::RunSummary*> out;
    auto it = by_role.find(role);
    if (it != by_role.end())
      for (std::size_t i = 1; i < it->second.size(); ++i) out.push_back(it->second[i].get());
    return out;
  };
  schema::Classification out;
  if (!at("center")) {
    out.regime = regime::regime_name(regime::Regime::failed);
    notes.push_back("no usable centre run");
    out.evidence = {{"method", "none"}, {"notes", notes}};
    out.reason = "no usable centre run";
    return out;
  }
  regime::Neighbourhood n;
  n.lower = at("lower");
  n.center = at("center");
  n.upper = at("upper");
  n.more.lower = more("lower");
  n.more.center = more("center");
  n.more.upper = more("upper");
  if (mode == "stress") {
    n.tstar_lower = at("tstar_lower");
    n.tstar_upper = at("tstar_upper");
    n.more.tstar_lower = more("tstar_lower");
    n.more.tstar_upper = more("tstar_upper");
  }
  const regime::Classification c =
      mode == "volume" ? regime::classify_volume(n) : regime::classify_stress(n);
  const json j = regime::classification_to_json(c);
  out.regime = j.at("regime").get<std::string>();
  if (c.regime != regime::Regime::failed && j.at("confidence").is_number())
    out.confidence = j.at("confidence").get<double>();
  out.evidence = j.at("evidence");
  if (!notes.empty()) {
    json& en = out.evidence["notes"];
    if (!en.is_array()) en = json::array();
    for (const auto& s : notes) en.push_back(s);
  }
  out.candidates = j.at("candidates");
  out.reason = j.at("reason").get<std::string>();
  return out;
}

}  // namespace regimemap::server
