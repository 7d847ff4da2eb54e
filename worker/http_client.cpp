#include "worker/http_client.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <cstdlib>
#include <optional>

namespace regimemap::worker {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;

std::string token_or_env(const std::string& given) {
  if (!given.empty()) return given;
  const char* t = std::getenv("REGIMEMAP_TOKEN");
  return t ? t : "";
}

Url parse_url(const std::string& s) {
  const std::string scheme = "http://";
  if (s.rfind(scheme, 0) != 0)
    throw std::invalid_argument("server URL must start with http://, got '" + s + "'");
  std::string rest = s.substr(scheme.size());
  Url u;
  const auto slash = rest.find('/');
  if (slash != std::string::npos) {
    u.prefix = rest.substr(slash);
    while (!u.prefix.empty() && u.prefix.back() == '/') u.prefix.pop_back();
    rest = rest.substr(0, slash);
  }
  if (!rest.empty() && rest[0] == '[') {  // [v6]:port
    const auto close = rest.find(']');
    if (close == std::string::npos) throw std::invalid_argument("bad IPv6 host in '" + s + "'");
    u.host = rest.substr(1, close - 1);
    rest = rest.substr(close + 1);
    u.port = rest.size() > 1 && rest[0] == ':' ? rest.substr(1) : "80";
  } else {
    const auto colon = rest.rfind(':');
    u.host = rest.substr(0, colon);
    u.port = colon == std::string::npos ? "80" : rest.substr(colon + 1);
  }
  if (u.host.empty()) throw std::invalid_argument("no host in server URL '" + s + "'");
  if (u.port.empty() || u.port.find_first_not_of("0123456789") != std::string::npos)
    throw std::invalid_argument("bad port in server URL '" + s + "'");
  return u;
}

nlohmann::json HttpResponse::json() const {
  auto j = nlohmann::json::parse(body, nullptr, false);
  return j.is_discarded() ? nlohmann::json(nullptr) : j;
}

struct HttpClient::Impl {
  Url url;
  std::string token;
  std::chrono::milliseconds timeout;
  asio::io_context ioc;
  std::optional<beast::tcp_stream> stream;
  beast::flat_buffer buffer;

  void connect() {
    stream.emplace(ioc);
    buffer.clear();
    tcp::resolver resolver(ioc);
    beast::error_code ec;
    auto results = resolver.resolve(url.host, url.port, ec);
    if (ec) throw HttpError("cannot resolve " + url.host + ": " + ec.message());
    stream->expires_after(timeout);
    stream->async_connect(results, [&](beast::error_code e, const tcp::endpoint&) { ec = e; });
    run();
    if (ec) {
      stream.reset();
      throw HttpError("cannot connect to " + url.host + ":" + url.port + ": " + ec.message());
    }
    stream->socket().set_option(tcp::no_delay(true));
  }

  void run() {
    ioc.restart();
    ioc.run();
  }

  HttpResponse once(http::request<http::string_body>& req) {
    beast::error_code wec, rec;
    stream->expires_after(timeout);
    http::async_write(*stream, req, [&](beast::error_code e, std::size_t) { wec = e; });
    run();
    // read even after a failed write: the server may have answered early (401, 413)
    http::response_parser<http::string_body> p;
    p.body_limit(std::size_t(1) << 32);
    stream->expires_after(timeout);
    http::async_read(*stream, buffer, p, [&](beast::error_code e, std::size_t) { rec = e; });
    run();
    if (rec) {
      stream.reset();
      throw HttpError(std::string(req.method_string()) + " " + std::string(req.target()) + ": " +
                      (wec ? wec.message() : rec.message()));
    }
    auto res = p.release();
    HttpResponse out;
    out.status = static_cast<int>(res.result_int());
    out.body = std::move(res.body());
    for (const auto& f : res) {
      std::string name(f.name_string());
      for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      out.headers[name] = std::string(f.value());
    }
    if (!res.keep_alive()) stream.reset();
    return out;
  }
};

HttpClient::HttpClient(Url url, std::string token, std::chrono::milliseconds timeout)
    : impl_(std::make_unique<Impl>()) {
  impl_->url = std::move(url);
  impl_->token = std::move(token);
  impl_->timeout = timeout;
}
HttpClient::~HttpClient() = default;
HttpClient::HttpClient(HttpClient&&) noexcept = default;

void HttpClient::set_timeout(std::chrono::milliseconds t) {
  impl_->timeout = t;
}
void HttpClient::close() {
  impl_->stream.reset();
}

HttpResponse HttpClient::request(const std::string& method, const std::string& target,
                                 const std::string& body, const std::string& content_type,
                                 const std::vector<std::pair<std::string, std::string>>& headers) {
  Impl& i = *impl_;
  http::request<http::string_body> req{http::string_to_verb(method), i.url.prefix + target, 11};
  if (req.method() == http::verb::unknown) req.method_string(method);
  req.set(http::field::host, i.url.host + ":" + i.url.port);
  req.set(http::field::user_agent, "regimemap-worker");
  if (!i.token.empty()) req.set(http::field::authorization, "Bearer " + i.token);
  if (!content_type.empty()) req.set(http::field::content_type, content_type);
  for (const auto& [k, v] : headers) req.set(k, v);
  req.body() = body;
  req.keep_alive(true);
  req.prepare_payload();
  const bool reused = i.stream.has_value();
  if (!reused) i.connect();
  try {
    return i.once(req);
  } catch (const HttpError&) {
    if (!reused) throw;
    // the server may have closed an idle keep-alive connection: one fresh try
    i.connect();
    return i.once(req);
  }
}

}  // namespace regimemap::worker
