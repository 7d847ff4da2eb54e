// Classification of a point from its runs, as the server stores it.
//
// classify_point() converts the stored run summaries (JSON) to engine::RunSummary, fills a
// regime::Neighbourhood by role ("lower", "center", "upper", and in stress mode optionally
// "tstar_lower", "tstar_upper"; several runs of one role are its replicas, numbered in key
// order) and calls regime::classify_volume / classify_stress
// (regime/classifier.hpp). The result is regime::classification_to_json's: regime, confidence
// (null when failed), candidates (uncertain: the two candidate regimes, the more likely first)
// and reason (the decision in words, or why it failed) go to their own columns, the library's
// evidence object to the evidence column.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "server/store/store.hpp"

namespace regimemap::server {

// The one place the server classifies a point (schema::Store calls it through its Classifier
// when the last of a point's runs completes).
schema::Classification classify_point(const std::string& mode,
                                      const std::vector<schema::ClassifyRun>& runs);

// Weighted least-squares slope of y against x with s.e. sigma (>= 2 points, distinct x);
// regime::weighted_slope.
struct SlopeFit {
  double value = 0, se = 0;
};
SlopeFit weighted_slope(const std::vector<double>& x, const std::vector<double>& y,
                        const std::vector<double>& sigma);

}  // namespace regimemap::server
