// Run loop instantiations for the power normal law (see run_impl.hpp).
#include "engine/run_impl.hpp"

namespace regimemap::engine::detail {

REGIMEMAP_DEFINE_RUN_LAW(NormalPower)

}  // namespace regimemap::engine::detail
