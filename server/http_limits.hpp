// The limits of one HTTP connection, and how a request's parser and buffer are bounded by
// them: shared by the sessions (http_server.cpp) and the parser's fuzz target
// (tests/fuzz/fuzz_http.cpp), which reads requests exactly as a session does.
#pragma once
#include <chrono>
#include <cstddef>

namespace regimemap::server {

struct HttpLimits {
  std::size_t header_limit = 16 * 1024;
  // a request's header, and the longest gap between two pieces of its body or of a response
  // (uploads and downloads of run files take minutes on a slow link; a gap is what times out)
  std::chrono::milliseconds read_timeout{30000};
  // below this average rate, once read_timeout has passed since a body began, the transfer is
  // cut: a client trickling a byte per gap cannot hold a connection for the length of a 1 GiB
  // upload (a 64 KB/s link is 8 times above it)
  double min_bytes_per_second = 8192;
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

// Beast's parser needs a header, a chunk line and a chunked trailer whole in the buffer; a
// trailer counts against no limit of the parser, and one field of it over 64 KiB makes Beast
// throw std::length_error. The buffer's bound is therefore the trailer's: a longer one is
// http::error::buffer_overflow, answered 431 like a header over the limit.
inline std::size_t buffer_limit(const HttpLimits& l) {
  return l.header_limit + 4096;
}

}  // namespace regimemap::server
