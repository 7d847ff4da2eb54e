// Run loop instantiations for the hertz normal law (see run_impl.hpp).
#include "engine/run_impl.hpp"

namespace regimemap::engine::detail {

REGIMEMAP_DEFINE_RUN_LAW(NormalHertz)

}  // namespace regimemap::engine::detail
