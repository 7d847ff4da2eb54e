// One input = a route byte and a body. A body may be refused (ApiError, ParamError,
// DatasetError: the 4xx the API answers); any other exception would be a 500 from the server,
// and escapes so that libFuzzer reports it, as it reports crashes, leaks and UB.
#include <cstddef>
#include <cstdint>
#include <string>

#include "calibrate/dataset.hpp"
#include "engine/params.hpp"
#include "server/requests.hpp"

using namespace regimemap;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const int route = data[0] % 4;
  const std::string body(reinterpret_cast<const char*>(data + 1), size - 1);
  try {
    switch (route) {
      case 0:
        server::point_from_request(server::parse_request_json(body), "fuzz");
        break;
      case 1:
        server::map_from_request(server::parse_request_json(body), "fuzz", server::MapLimits{});
        break;
      case 2:
        server::runs_from_request(server::parse_request_json(body), "fuzz");
        break;
      default:
        calibrate::parse_dataset(body);
    }
  } catch (const server::ApiError&) {
  } catch (const engine::ParamError&) {
  } catch (const calibrate::DatasetError&) {
  }
  return 0;
}
