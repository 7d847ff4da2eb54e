// Run loop instantiations for the linear normal law (see run_impl.hpp).
#include "engine/run_impl.hpp"

namespace regimemap::engine::detail {

REGIMEMAP_DEFINE_RUN_LAW(NormalLinear)

}  // namespace regimemap::engine::detail
