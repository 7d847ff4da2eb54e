// Issue 35: the second audit's attacks, each as a service test that failed before its fix.
#include "service_fixture.hpp"

namespace {

// Sends raw bytes on a fresh connection and returns what the server answers until it closes.
std::string raw_exchange(int port, const std::string& bytes) {
  const int fd = tcp_connect(port);
  if (fd < 0) return "";
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) break;
    sent += static_cast<std::size_t>(n);
  }
  std::string got = read_until_closed(fd);
  close(fd);
  return got;
}

}  // namespace

// Item 1: a chunked trailer field over 64 KiB made Beast throw length_error on a network
// thread (SIGABRT). Now a trailer longer than the header limit's buffer is 431 and the server
// serves on; a small trailer is still read.
TEST(Hardening, OversizedChunkedTrailerEndsOnlyItsConnection) {
  Server s("trailer");
  s.start({"--workers", "0", "--threads", "1"});
  for (const std::size_t n : {std::size_t(65600), std::size_t(70000), std::size_t(1) << 20}) {
    const std::string req =
        "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n"
        "0\r\nX-T: " +
        std::string(n, 't') + "\r\n\r\n";
    const std::string got = raw_exchange(s.port(), req);
    EXPECT_EQ(got.rfind("HTTP/1.1 431", 0), 0u) << n << ": " << got.substr(0, 200);
    ASSERT_TRUE(s.running()) << "the server died on a trailer of " << n << " bytes";
  }
  // a trailer within the limit is read, and the connection serves the next request
  const std::string ok =
      "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nTransfer-Encoding: chunked\r\n\r\n"
      "0\r\nX-T: small\r\n\r\n"
      "GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  const std::string got = raw_exchange(s.port(), ok);
  EXPECT_EQ(got.rfind("HTTP/1.1 200", 0), 0u) << got.substr(0, 200);
  EXPECT_NE(got.find("HTTP/1.1 200", 10), std::string::npos) << got;
  HttpClient c = s.client();
  EXPECT_EQ(c.get("/api/v1/health").status, 200);
  EXPECT_TRUE(s.running());
}
