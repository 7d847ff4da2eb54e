// HTTP/1.1 listener and sessions after Beast's advanced_server: one coroutine per connection
// on its own strand, a timeout on every read, a header and a body limit (chosen per request
// after the header), requests on a connection answered in order, one at a time.
#pragma once
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core/tcp_stream.hpp>
#include <chrono>
#include <list>
#include <memory>
#include <mutex>

#include "server/api.hpp"
#include "server/metrics.hpp"

namespace regimemap::server {

struct HttpLimits {
  std::size_t header_limit = 16 * 1024;
  std::chrono::milliseconds read_timeout{30000};  // a whole request, header to body
  std::chrono::milliseconds idle_timeout{60000};  // between keep-alive requests
  int max_requests_per_connection = 100000;
  // Connections served at once. A new connection beyond it closes the one that has waited
  // longest for a request, or, when every connection is busy with one, gets a 503 and is
  // closed. 0: the descriptor limit less a reserve (SQLite, run files), at most 16384.
  int max_connections = 0;
  // Above this many open connections (0: a quarter of the cap) every wait for a request
  // uses busy_timeout: idle sockets cannot hold descriptors that requests need.
  int busy_connections = 0;
  std::chrono::milliseconds busy_timeout{1000};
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
  boost::asio::awaitable<void> refuse(boost::asio::ip::tcp::socket socket);
  bool evict_longest_idle();  // false: no connection is waiting for a request

  struct Idle {
    std::weak_ptr<boost::beast::tcp_stream> stream;
    bool evicted;
  };
  class IdleGuard;
  // shared with the sessions: their frames can outlive the server (io_context destroys them)
  struct IdleList {
    std::mutex mu;
    std::list<std::shared_ptr<Idle>> list;  // oldest first
  };
  std::shared_ptr<IdleList> idle_ = std::make_shared<IdleList>();

  boost::asio::io_context& ioc_;
  boost::asio::ip::tcp::acceptor acceptor_;
  Api& api_;
  Metrics& metrics_;
  HttpLimits limits_;
};

}  // namespace regimemap::server
