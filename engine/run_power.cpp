// Run loop instantiations for the power normal law (see run_impl.hpp).
#include "engine/run_impl.hpp"

namespace regimemap::engine::detail {

RunResult run_power(const RunParams& p, const contact::ContactSpec& s, const RunHooks& h,
                    const RunCheckpoint* resume) {
  return run_normal(contact::NormalPower{s.k, s.exponent}, p, s, h, resume);
}

std::unique_ptr<ShearCell> cell_power(const RunParams& p, const contact::ContactSpec& s) {
  return cell_normal(contact::NormalPower{s.k, s.exponent}, p, s);
}

}  // namespace regimemap::engine::detail
