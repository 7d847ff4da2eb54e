// Run loop instantiations for the hertz normal law (see run_impl.hpp).
#include "engine/run_impl.hpp"

namespace regimemap::engine::detail {

RunResult run_hertz(const RunParams& p, const contact::ContactSpec& s, const RunHooks& h,
                    const RunCheckpoint* resume) {
  return run_normal(contact::NormalHertz{s.k}, p, s, h, resume);
}

std::unique_ptr<ShearCell> cell_hertz(const RunParams& p, const contact::ContactSpec& s) {
  return cell_normal(contact::NormalHertz{s.k}, p, s);
}

}  // namespace regimemap::engine::detail
