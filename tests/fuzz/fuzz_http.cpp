// One input = the bytes a client sends on one connection (first byte: how many bytes each read
// returns, 1 to 256, so the parser sees every split). They are read as a session reads them
// (server/http_server.cpp): the header with the header limit, then the body with the body
// limit, into a buffer bounded by buffer_limit, request after request. A parse error ends the
// connection (the session answers 4xx); any exception escapes, so libFuzzer reports it: on a
// network thread it would end the connection's operation outside its coroutine (issue 35: a
// chunked trailer field over 64 KiB made Beast throw length_error and the server abort).
#include <boost/asio/buffer.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/http.hpp>
#include <cstddef>
#include <cstdint>

#include "server/http_limits.hpp"

namespace beast = boost::beast;
namespace http = beast::http;

namespace {

// A SyncReadStream over the input, a few bytes per read_some.
struct InputStream {
  const std::uint8_t* data;
  std::size_t size, at = 0, slice;
  template <class Buffers>
  std::size_t read_some(const Buffers& b, beast::error_code& ec) {
    if (at == size) {
      ec = boost::asio::error::eof;
      return 0;
    }
    const std::size_t n =
        boost::asio::buffer_copy(b, boost::asio::buffer(data + at, std::min(slice, size - at)));
    at += n;
    ec = {};
    return n;
  }
  template <class Buffers>
  std::size_t read_some(const Buffers& b) {
    beast::error_code ec;
    const std::size_t n = read_some(b, ec);
    if (ec) throw beast::system_error(ec);
    return n;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const regimemap::server::HttpLimits limits;
  InputStream in{data + 1, size - 1, 0, std::size_t(data[0]) + 1};
  beast::flat_buffer buffer(regimemap::server::buffer_limit(limits));
  for (int served = 0; served < 100; ++served) {
    http::request_parser<http::empty_body> hp;
    hp.header_limit(static_cast<std::uint32_t>(limits.header_limit));
    hp.body_limit(boost::none);
    beast::error_code ec;
    http::read_header(in, buffer, hp, ec);
    if (ec) return 0;
    http::request_parser<http::string_body> p(std::move(hp));
    p.body_limit(64 * 1024);  // serve's default --max-body-kib
    http::read(in, buffer, p, ec);
    if (ec || !p.get().keep_alive()) return 0;
  }
  return 0;
}
