// Local worker processes of `regimemap serve`: started with fork/exec of this executable,
// restarted when they die (with a back-off when they die young), terminated on shutdown.
// Children get PR_SET_PDEATHSIG(SIGTERM), so they stop if the server is killed.
#pragma once
#include <sys/types.h>

#include <atomic>
#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <string>
#include <vector>

namespace regimemap::server {

class Supervisor {
 public:
  struct Options {
    std::string exe = "/proc/self/exe";
    int count = 0;
    // argv for slot i (argv[0] included); env: extra "NAME=value" entries for the children
    std::function<std::vector<std::string>(int slot)> argv;
    std::vector<std::string> env;
    std::function<void()> on_restart;
  };
  // ex must be a strand (or a one-thread context): the supervisor's state lives on it.
  Supervisor(boost::asio::any_io_executor ex, Options o);
  ~Supervisor();  // SIGKILLs any child still alive

  void start();
  // SIGTERM to every child, wait up to grace for them to exit, then SIGKILL the rest.
  boost::asio::awaitable<void> stop(std::chrono::milliseconds grace);
  int alive() const;
  std::vector<pid_t> pids() const;

 private:
  struct Child {
    int slot = 0;
    pid_t pid = -1;
    std::chrono::steady_clock::time_point started, next_start;
    std::chrono::milliseconds delay{0};
  };
  void spawn(Child& c);
  void poll();
  void arm();

  boost::asio::any_io_executor ex_;
  Options opt_;
  boost::asio::steady_timer timer_;
  std::vector<Child> children_;
  bool stopping_ = false;
  std::atomic<int> alive_{0};  // read from any thread (metrics)
};

}  // namespace regimemap::server
