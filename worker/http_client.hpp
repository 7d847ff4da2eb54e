// A small synchronous HTTP/1.1 client (Boost.Beast) for workers and tests: one keep-alive
// connection, a timeout on every request, one reconnect when a reused connection was closed.
#pragma once
#include <chrono>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace regimemap::worker {

struct Url {
  std::string host, port, prefix;  // prefix: path before /api/v1, usually empty
};
// "http://host:port[/prefix]"; throws std::invalid_argument naming what is wrong.
Url parse_url(const std::string& url);

// The bearer token a client uses: `given` when set, else $REGIMEMAP_TOKEN, else none.
std::string token_or_env(const std::string& given);

struct HttpResponse {
  int status = 0;
  std::string body;
  std::map<std::string, std::string> headers;  // lower-case names
  nlohmann::json json() const;                 // null when the body is not JSON
};

// Transport failure (connect, timeout, reset): the request may or may not have been handled.
struct HttpError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class HttpClient {
 public:
  explicit HttpClient(Url url, std::string token = "",
                      std::chrono::milliseconds timeout = std::chrono::seconds(30));
  ~HttpClient();
  HttpClient(HttpClient&&) noexcept;

  // method: GET, POST, PUT, DELETE, ...; target: "/api/v1/..." (the URL prefix is added).
  HttpResponse request(const std::string& method, const std::string& target,
                       const std::string& body = "", const std::string& content_type = "",
                       const std::vector<std::pair<std::string, std::string>>& headers = {});
  HttpResponse get(const std::string& target) { return request("GET", target); }
  HttpResponse post(const std::string& target, const nlohmann::json& body) {
    return request("POST", target, body.dump(), "application/json");
  }
  void set_timeout(std::chrono::milliseconds t);
  void close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace regimemap::worker
