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
#include "server/http_limits.hpp"
#include "server/metrics.hpp"

namespace regimemap::server {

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
