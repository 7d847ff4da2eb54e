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
  // A request's answer that ends its connection (an error, an early refusal): written, counted
  // from t0 in the metrics, then the connection lingers.
  boost::asio::awaitable<void> answer_and_linger(boost::beast::tcp_stream& stream,
                                                 StringResponse& res,
                                                 std::chrono::steady_clock::time_point t0);
  // 413 for a body over `limit` ("<what> exceeds N bytes"), 431 or 400 for a malformed one.
  boost::asio::awaitable<void> refuse_body(boost::beast::tcp_stream& stream, unsigned version,
                                           const boost::beast::error_code& ec, const char* what,
                                           std::size_t limit,
                                           std::chrono::steady_clock::time_point t0);
  // Writes a handler's reply; true when the connection is to end (a write error, or the reply
  // needs end-of-stream).
  boost::asio::awaitable<bool> write_reply(boost::beast::tcp_stream& stream, Reply& reply,
                                           bool keep_alive,
                                           std::chrono::steady_clock::time_point t0);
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
