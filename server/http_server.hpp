// HTTP/1.1 listener and sessions after Beast's advanced_server: one coroutine per connection
// on its own strand, a timeout on every read, a header and a body limit (chosen per request
// after the header), requests on a connection answered in order, one at a time.
#pragma once
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <chrono>

#include "server/api.hpp"
#include "server/metrics.hpp"

namespace regimemap::server {

struct HttpLimits {
  std::size_t header_limit = 16 * 1024;
  std::chrono::milliseconds read_timeout{30000};  // a whole request, header to body
  std::chrono::milliseconds idle_timeout{60000};  // between keep-alive requests
  int max_requests_per_connection = 100000;
};

class HttpServer {
 public:
  // Binds and listens at once (throws std::system_error if the address is taken).
  HttpServer(boost::asio::io_context& ioc, const boost::asio::ip::tcp::endpoint& ep, Api& api,
             Metrics& metrics, HttpLimits limits);
  unsigned short port() const;
  boost::asio::ip::tcp::endpoint endpoint() const;
  void start();           // accepts until stop_accepting
  void stop_accepting();  // closes the listening socket (thread-safe)

 private:
  boost::asio::awaitable<void> accept_loop();
  boost::asio::awaitable<void> session(boost::asio::ip::tcp::socket socket);
  boost::asio::awaitable<void> linger(boost::beast::tcp_stream& stream);

  boost::asio::io_context& ioc_;
  boost::asio::ip::tcp::acceptor acceptor_;
  Api& api_;
  Metrics& metrics_;
  HttpLimits limits_;
};

}  // namespace regimemap::server
