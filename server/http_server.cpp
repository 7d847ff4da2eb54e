#include "server/http_server.hpp"

#include <sys/resource.h>

#include <algorithm>
#include <boost/asio/as_tuple.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core/flat_buffer.hpp>
#include <boost/beast/core/string.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/http/file_body.hpp>
#include <cstdio>
#include <filesystem>
#include <memory>

namespace regimemap::server {

namespace asio = boost::asio;
namespace beast = boost::beast;
using tcp = asio::ip::tcp;
using asio::use_awaitable;
constexpr auto tuple_awaitable = asio::as_tuple(asio::use_awaitable);

namespace {

// A body read or written piece by piece, the timer restarted for each piece (a gap times out,
// not the whole transfer), cut when its average rate falls below the limits' minimum once
// read_timeout has passed: a slow honest link gets through, a trickle does not.
class Pace {
 public:
  Pace(beast::tcp_stream& s, const HttpLimits& l)
      : stream_(s), limits_(l), t0_(std::chrono::steady_clock::now()) {}
  // before each piece; false when the transfer so far is too slow
  bool next(std::size_t moved) {
    total_ += moved;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    const double grace = std::chrono::duration<double>(limits_.read_timeout).count();
    if (el > grace && static_cast<double>(total_) < limits_.min_bytes_per_second * el) return false;
    stream_.expires_after(limits_.read_timeout);
    return true;
  }

 private:
  beast::tcp_stream& stream_;
  const HttpLimits& limits_;
  std::chrono::steady_clock::time_point t0_;
  std::size_t total_ = 0;
};

template <class Parser>
asio::awaitable<std::tuple<beast::error_code, std::size_t>> read_body(beast::tcp_stream& stream,
                                                                      beast::flat_buffer& buffer,
                                                                      Parser& parser,
                                                                      const HttpLimits& limits) {
  Pace pace(stream, limits);
  std::size_t total = 0, n = 0;
  while (!parser.is_done()) {
    if (!pace.next(n)) co_return std::tuple{beast::error_code(beast::error::timeout), total};
    beast::error_code ec;
    std::tie(ec, n) =
        co_await http::async_read_some(stream, buffer, parser, asio::as_tuple(asio::use_awaitable));
    total += n;
    if (ec) co_return std::tuple{ec, total};
  }
  co_return std::tuple{beast::error_code{}, total};
}

template <class Message>
asio::awaitable<std::tuple<beast::error_code, std::size_t>> write_message(
    beast::tcp_stream& stream, Message& m, const HttpLimits& limits) {
  http::serializer<false, typename Message::body_type, typename Message::fields_type> sr{m};
  Pace pace(stream, limits);
  std::size_t total = 0, n = 0;
  while (!sr.is_done()) {
    if (!pace.next(n)) co_return std::tuple{beast::error_code(beast::error::timeout), total};
    beast::error_code ec;
    std::tie(ec, n) =
        co_await http::async_write_some(stream, sr, asio::as_tuple(asio::use_awaitable));
    total += n;
    if (ec) co_return std::tuple{ec, total};
  }
  co_return std::tuple{beast::error_code{}, total};
}

void log_exception(const char* what, std::exception_ptr e) {
  if (!e) return;
  try {
    std::rethrow_exception(e);
  } catch (const std::exception& x) {
    std::fprintf(stderr, "regimemap serve: %s: %s\n", what, x.what());
  }
}

bool is_parse_error(const beast::error_code& ec) {
  return ec.category() == beast::http::make_error_code(beast::http::error::bad_target).category() &&
         ec != beast::http::error::end_of_stream && ec != beast::http::error::partial_message;
}

const char* error_code_of(int status) {
  return status == 413 ? "body_too_large" : status == 431 ? "header_too_large" : "bad_request";
}
std::string error_detail(const beast::error_code& ec) {
  if (ec == http::error::buffer_overflow)
    return "a chunk line or the chunked trailer is too large (at most the header limit)";
  return ec.message();
}

int reply_status(const Reply& r) {
  return std::visit([](const auto& m) { return static_cast<int>(m.result_int()); }, r);
}

}  // namespace

HttpServer::HttpServer(asio::io_context& ioc, const tcp::endpoint& ep, Api& api, Metrics& metrics,
                       HttpLimits limits)
    : ioc_(ioc), acceptor_(asio::make_strand(ioc)), api_(api), metrics_(metrics), limits_(limits) {
  if (limits_.max_connections <= 0) {
    rlimit rl{};
    const long fds = getrlimit(RLIMIT_NOFILE, &rl) == 0 && rl.rlim_cur != RLIM_INFINITY
                         ? static_cast<long>(rl.rlim_cur)
                         : 16384 + 256;
    limits_.max_connections = static_cast<int>(std::clamp(fds - 256, 64L, 16384L));
  }
  if (limits_.busy_connections <= 0)
    limits_.busy_connections = std::max(16, limits_.max_connections / 4);
  acceptor_.open(ep.protocol());
  acceptor_.set_option(asio::socket_base::reuse_address(true));
  acceptor_.bind(ep);
  acceptor_.listen(asio::socket_base::max_listen_connections);
}

unsigned short HttpServer::port() const {
  return acceptor_.local_endpoint().port();
}
tcp::endpoint HttpServer::endpoint() const {
  return acceptor_.local_endpoint();
}

void HttpServer::start() {
  asio::co_spawn(acceptor_.get_executor(), accept_loop(),
                 [](std::exception_ptr e) { log_exception("accept loop", e); });
}

void HttpServer::stop_accepting() {
  asio::post(acceptor_.get_executor(), [this]() {
    beast::error_code ec;
    acceptor_.close(ec);
  });
}

asio::awaitable<void> HttpServer::accept_loop() {
  for (;;) {
    auto strand = asio::make_strand(ioc_);  // not a temporary of the co_await (see api.cpp)
    auto [ec, socket] = co_await acceptor_.async_accept(strand, tuple_awaitable);
    if (ec == asio::error::operation_aborted || !acceptor_.is_open()) co_return;
    if (ec) {
      // e.g. out of descriptors: wait a little instead of spinning
      asio::steady_timer t(acceptor_.get_executor(), std::chrono::milliseconds(50));
      co_await t.async_wait(tuple_awaitable);
      continue;
    }
    auto ex = socket.get_executor();
    // at the cap, the connection that has waited longest for a request makes room; only when
    // every connection is busy with a request is the new one refused
    if (metrics_.connections_open.load() >= limits_.max_connections && evict_longest_idle())
      ++metrics_.connections_evicted;
    else if (metrics_.connections_open.load() >= limits_.max_connections) {
      ++metrics_.connections_refused;
      asio::co_spawn(ex, refuse(std::move(socket)),
                     [](std::exception_ptr e) { log_exception("refuse", e); });
      continue;
    }
    ++metrics_.connections_open;
    asio::co_spawn(ex, session(std::move(socket)),
                   [](std::exception_ptr e) { log_exception("session", e); });
  }
}

// Over the connection cap: a short 503 without reading the request, then close. The write is
// bounded by a short timeout, so a client that never reads cannot hold the descriptor.
asio::awaitable<void> HttpServer::refuse(tcp::socket socket) {
  beast::tcp_stream stream(std::move(socket));
  stream.expires_after(std::chrono::milliseconds(500));
  auto res = Api::error(11, false, 503, "busy", "",
                        "the server is serving its most connections at once (" +
                            std::to_string(limits_.max_connections) + "); retry shortly");
  res.set(http::field::retry_after, "1");
  co_await http::async_write(stream, res, tuple_awaitable);
  beast::error_code ec;
  stream.socket().shutdown(tcp::socket::shutdown_both, ec);
  stream.socket().close(ec);
}

// After an error answered before the body was read: stop sending, then read and discard what
// the client is still sending for a moment, so the kernel does not reset the connection and
// destroy the response before the client reads it.
asio::awaitable<void> HttpServer::linger(beast::tcp_stream& stream) {
  beast::error_code ec;
  stream.socket().shutdown(tcp::socket::shutdown_send, ec);
  stream.expires_after(std::chrono::seconds(2));
  std::vector<char> sink(64 * 1024);
  std::size_t total = 0;
  while (total < (std::size_t(64) << 20)) {
    auto [rec, n] = co_await stream.async_read_some(asio::buffer(sink), tuple_awaitable);
    if (rec) break;
    total += n;
  }
  stream.socket().close(ec);
}

// A session waiting for a request is on the idle list while it waits; the accept loop, at the
// cap, cancels the longest-waiting one to make room. The guard takes it off when the wait ends.
class HttpServer::IdleGuard {
 public:
  IdleGuard(std::shared_ptr<IdleList> list, const std::shared_ptr<beast::tcp_stream>& stream)
      : list_(std::move(list)) {
    std::lock_guard<std::mutex> l(list_->mu);
    entry_ = std::make_shared<Idle>(Idle{stream, false});
    it_ = list_->list.insert(list_->list.end(), entry_);
  }
  ~IdleGuard() {
    std::lock_guard<std::mutex> l(list_->mu);
    if (!entry_->evicted) list_->list.erase(it_);
  }
  IdleGuard(const IdleGuard&) = delete;
  IdleGuard& operator=(const IdleGuard&) = delete;

 private:
  std::shared_ptr<IdleList> list_;
  std::shared_ptr<Idle> entry_;
  std::list<std::shared_ptr<Idle>>::iterator it_;
};

bool HttpServer::evict_longest_idle() {
  std::shared_ptr<beast::tcp_stream> victim;
  {
    std::lock_guard<std::mutex> l(idle_->mu);
    while (!victim && !idle_->list.empty()) {
      idle_->list.front()->evicted = true;
      victim = idle_->list.front()->stream.lock();
      idle_->list.pop_front();
    }
  }
  if (!victim) return false;
  // the stream belongs to its session's strand: cancel it there
  asio::post(victim->get_executor(), [victim]() { victim->cancel(); });
  return true;
}

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

asio::awaitable<void> HttpServer::answer_and_linger(beast::tcp_stream& stream, StringResponse& res,
                                                    std::chrono::steady_clock::time_point t0) {
  const int st = static_cast<int>(res.result_int());
  co_await http::async_write(stream, res, tuple_awaitable);
  metrics_.observe_request(st, seconds_since(t0));
  co_await linger(stream);
}

asio::awaitable<void> HttpServer::refuse_body(beast::tcp_stream& stream, unsigned version,
                                              const beast::error_code& ec, const char* what,
                                              std::size_t limit,
                                              std::chrono::steady_clock::time_point t0) {
  const bool big = ec == http::error::body_limit;
  const int st = big ? 413 : ec == http::error::buffer_overflow ? 431 : 400;
  auto res = Api::error(
      version, false, st, error_code_of(st), "body",
      big ? std::string(what) + " exceeds " + std::to_string(limit) + " bytes" : error_detail(ec));
  co_await answer_and_linger(stream, res, t0);
}

asio::awaitable<bool> HttpServer::write_reply(beast::tcp_stream& stream, Reply& reply,
                                              bool keep_alive,
                                              std::chrono::steady_clock::time_point t0) {
  const int status = reply_status(reply);
  bool eof = false;
  auto [wec, wn] = co_await std::visit(
      [&](auto& m) {
        m.keep_alive(keep_alive && m.keep_alive());
        eof = m.need_eof();
        return write_message(stream, m, limits_);
      },
      reply);
  metrics_.observe_request(status, seconds_since(t0));
  co_return wec || eof;
}

asio::awaitable<void> HttpServer::session(tcp::socket socket) {
  // the connection's place is given back when the frame goes, however it goes: an exception
  // out of an operation's handler (caught by the network thread's loop, serve.cpp) destroys
  // the frame without resuming it
  struct Place {
    std::atomic<long>& open;
    ~Place() { --open; }
  } place{metrics_.connections_open};
  const auto stream_owner = std::make_shared<beast::tcp_stream>(std::move(socket));
  beast::tcp_stream& stream = *stream_owner;
  beast::flat_buffer buffer(buffer_limit(limits_));
  for (int served = 0; served < limits_.max_requests_per_connection; ++served) {
    const bool busy = metrics_.connections_open.load() > limits_.busy_connections;
    stream.expires_after(busy          ? limits_.busy_timeout
                         : served == 0 ? limits_.read_timeout
                                       : limits_.idle_timeout);
    http::request_parser<http::empty_body> hp;
    hp.header_limit(static_cast<std::uint32_t>(limits_.header_limit));
    hp.body_limit(boost::none);  // the real limit is set per request once the header is read
    auto idle = std::make_unique<IdleGuard>(idle_, stream_owner);
    auto [ec, n] = co_await http::async_read_header(stream, buffer, hp, tuple_awaitable);
    idle.reset();
    if (ec) {
      if (ec == http::error::header_limit || is_parse_error(ec)) {
        const bool big = ec == http::error::header_limit || ec == http::error::buffer_overflow;
        auto res = Api::error(11, false, big ? 431 : 400, big ? "header_too_large" : "bad_request",
                              "header", big ? "the request header is too large" : ec.message());
        stream.expires_after(limits_.read_timeout);
        co_await http::async_write(stream, res, tuple_awaitable);
        metrics_.observe_request(big ? 431 : 400, 0);
        co_await linger(stream);
      }
      co_return;  // end of stream, timeout, reset
    }
    const auto t0 = std::chrono::steady_clock::now();
    stream.expires_after(limits_.read_timeout);
    if (auto early = api_.precheck(hp.get())) {
      co_await answer_and_linger(stream, *early, t0);
      co_return;
    }
    if (beast::iequals(hp.get()[http::field::expect], "100-continue")) {
      http::response<http::empty_body> cont{http::status::continue_, hp.get().version()};
      auto [cec, cn] = co_await http::async_write(stream, cont, tuple_awaitable);
      if (cec) co_return;
    }
    // run-file uploads: route, key, token and lease checked on the header, then the body
    // streams to a file (never held in memory), at most the upload limit
    auto upload_task = api_.begin_upload(hp.get());
    auto upload = co_await std::move(upload_task);
    if (upload && std::holds_alternative<StringResponse>(*upload)) {
      co_await answer_and_linger(stream, std::get<StringResponse>(*upload), t0);
      co_return;
    }
    if (upload) {
      const Upload u = std::get<Upload>(*upload);
      http::request_parser<http::file_body> fp(std::move(hp));
      fp.body_limit(api_.upload_limit());
      beast::error_code fec;
      fp.get().body().open(u.part.c_str(), beast::file_mode::write, fec);
      if (!fec) std::tie(fec, n) = co_await read_body(stream, buffer, fp, limits_);
      const bool big = fec == http::error::body_limit;
      if (fec) {
        std::error_code rec;
        std::filesystem::remove(u.part, rec);
        if (big || is_parse_error(fec))
          co_await refuse_body(stream, fp.get().version(), fec, "the upload", api_.upload_limit(),
                               t0);
        co_return;
      }
      fp.get().body().close();
      const bool keep_alive = fp.get().keep_alive();
      auto finish = api_.finish_upload(u, fp.get().version(), keep_alive);
      Reply reply = co_await std::move(finish);
      if (co_await write_reply(stream, reply, keep_alive, t0)) break;
      continue;
    }
    http::request_parser<http::string_body> p(std::move(hp));
    p.body_limit(api_.body_limit(p.get()));
    std::tie(ec, n) = co_await read_body(stream, buffer, p, limits_);
    if (ec) {
      if (ec == http::error::body_limit || is_parse_error(ec))
        co_await refuse_body(stream, p.get().version(), ec, "the request body",
                             api_.body_limit(p.get()), t0);
      co_return;
    }
    Request req = p.release();
    const bool keep_alive = req.keep_alive();
    auto handled = api_.handle(std::move(req));  // own statement: see the note in api.cpp
    Reply reply = co_await std::move(handled);
    if (co_await write_reply(stream, reply, keep_alive, t0)) break;
  }
  beast::error_code ec;
  stream.socket().shutdown(tcp::socket::shutdown_send, ec);
}

}  // namespace regimemap::server
