// Run loop instantiations for the linear normal law (see run_impl.hpp).
#include "engine/run_impl.hpp"

namespace regimemap::engine::detail {

RunResult run_linear(const RunParams& p, const contact::ContactSpec& s, const RunHooks& h) {
  return run_normal(contact::NormalLinear{s.k}, p, s, h);
}

std::vector<SteadyShearTiming> time_linear(const RunParams& p, const contact::ContactSpec& s,
                                           double warmup, long steps, const std::vector<int>& t) {
  return time_normal(contact::NormalLinear{s.k}, p, s, warmup, steps, t);
}

}  // namespace regimemap::engine::detail
