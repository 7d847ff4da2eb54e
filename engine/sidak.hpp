// The Sidak correction, in one place: the per-test level at which m independent tests together
// reach a family-wise level, and the normal quantile a largest of m must exceed. Used by the
// peak rule (engine/shear_test.cpp, one-sided: a peak stands above the plateau) and by the
// calibration's screening (calibrate/selection.cpp, two-sided: a residual pattern's |t|).
#pragma once
#include <algorithm>
#include <boost/math/distributions/normal.hpp>
#include <cmath>

namespace regimemap::engine {

// alpha_1 = 1 - (1 - alpha_family)^(1/m), m >= 1 (m < 1 counts as 1)
inline double sidak_per_test_level(double alpha_family, double m) {
  return -std::expm1(std::log1p(-alpha_family) / std::max(1.0, m));
}

// z such that the largest of m independent standard normals exceeds z with probability
// alpha_family (one-sided); two_sided: the largest of m |z| instead
inline double sidak_normal_quantile(double alpha_family, double m, bool two_sided = false) {
  const double a = sidak_per_test_level(alpha_family, m);
  return boost::math::quantile(
      boost::math::complement(boost::math::normal(), two_sided ? 0.5 * a : a));
}

}  // namespace regimemap::engine
