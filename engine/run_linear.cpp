// Run loop instantiations for the linear normal law (see run_impl.hpp).
#include "engine/run_impl.hpp"

namespace regimemap::engine::detail {

RunResult run_law(const contact::NormalLinear& n, const RunParams& p, const contact::ContactSpec& s,
                  const RunHooks& h, const RunCheckpoint* resume) {
  return run_normal(n, p, s, h, resume);
}

std::unique_ptr<ShearCell> cell_law(const contact::NormalLinear& n, const RunParams& p,
                                    const contact::ContactSpec& s) {
  return cell_normal(n, p, s);
}

}  // namespace regimemap::engine::detail
