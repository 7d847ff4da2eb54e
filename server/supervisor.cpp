#include "server/supervisor.hpp"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/use_awaitable.hpp>
#include <cerrno>
#include <cstdio>
#include <cstring>

#include "server/spawn.hpp"

namespace regimemap::server {

namespace asio = boost::asio;
using namespace std::chrono_literals;

Supervisor::Supervisor(asio::any_io_executor ex, Options o)
    : ex_(std::move(ex)), opt_(std::move(o)), timer_(ex_) {}

Supervisor::~Supervisor() {
  for (Child& c : children_)
    if (c.pid > 0) {
      kill(c.pid, SIGKILL);
      waitpid(c.pid, nullptr, 0);
    }
}

void Supervisor::start() {
  for (int i = 0; i < opt_.count; ++i) {
    Child c;
    c.slot = i;
    children_.push_back(c);
  }
  for (Child& c : children_) spawn(c);
  arm();
}

void Supervisor::spawn(Child& c) {
  ChildSpec spec;
  spec.exe = opt_.exe;
  spec.argv = opt_.argv(c.slot);
  spec.env = opt_.env;
  const pid_t pid = spawn_child(spec);
  if (pid < 0) {
    std::fprintf(stderr, "regimemap serve: fork failed: %s\n", std::strerror(errno));
    c.pid = -1;
    c.next_start = std::chrono::steady_clock::now() + 1s;
    return;
  }
  c.pid = pid;
  ++alive_;
  c.started = std::chrono::steady_clock::now();
  std::fprintf(stderr, "regimemap serve: worker %d started (pid %d)\n", c.slot, int(pid));
}

void Supervisor::poll() {
  const auto now = std::chrono::steady_clock::now();
  for (Child& c : children_) {
    if (c.pid > 0) {
      int st = 0;
      const pid_t r = waitpid(c.pid, &st, WNOHANG);
      if (r != c.pid) continue;
      if (WIFSIGNALED(st))
        std::fprintf(stderr, "regimemap serve: worker %d (pid %d) killed by signal %d\n", c.slot,
                     int(c.pid), WTERMSIG(st));
      else
        std::fprintf(stderr, "regimemap serve: worker %d (pid %d) exited with status %d\n", c.slot,
                     int(c.pid), WEXITSTATUS(st));
      c.pid = -1;
      --alive_;
      if (stopping_) continue;
      // died within 10 s of its start: back off (1 s, doubling, at most 30 s)
      if (now - c.started < 10s)
        c.delay = std::min<std::chrono::milliseconds>(30s, c.delay.count() ? c.delay * 2 : 1s);
      else
        c.delay = 0ms;
      c.next_start = now + c.delay;
    }
    if (c.pid <= 0 && !stopping_ && now >= c.next_start) {
      spawn(c);
      if (opt_.on_restart) opt_.on_restart();
    }
  }
}

void Supervisor::arm() {
  timer_.expires_after(200ms);
  timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec || stopping_) return;
    poll();
    arm();
  });
}

asio::awaitable<void> Supervisor::stop(std::chrono::milliseconds grace) {
  stopping_ = true;
  timer_.cancel();
  for (Child& c : children_)
    if (c.pid > 0) kill(c.pid, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + grace;
  asio::steady_timer t(ex_);
  for (;;) {
    poll();
    if (alive() == 0) break;
    if (std::chrono::steady_clock::now() >= deadline) {
      for (Child& c : children_)
        if (c.pid > 0) {
          std::fprintf(stderr, "regimemap serve: worker %d (pid %d) did not stop; killing it\n",
                       c.slot, int(c.pid));
          kill(c.pid, SIGKILL);
          waitpid(c.pid, nullptr, 0);
          c.pid = -1;
          --alive_;
        }
      break;
    }
    t.expires_after(50ms);
    co_await t.async_wait(asio::use_awaitable);
  }
}

int Supervisor::alive() const {
  return alive_.load();
}

std::vector<pid_t> Supervisor::pids() const {
  std::vector<pid_t> p;
  for (const Child& c : children_)
    if (c.pid > 0) p.push_back(c.pid);
  return p;
}

}  // namespace regimemap::server
