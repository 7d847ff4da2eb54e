#include "engine/run.hpp"
#include "engine_version.h"  // generated at every build (cmake/engine_version.cmake)

namespace regimemap::engine {

std::string engine_version() {
  return REGIMEMAP_VERSION;
}

}  // namespace regimemap::engine
