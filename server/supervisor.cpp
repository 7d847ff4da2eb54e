#include "server/supervisor.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/use_awaitable.hpp>
#include <cerrno>
#include <cstdio>
#include <cstring>

extern char** environ;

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
  // everything the child needs is built before fork: after it only async-signal-safe calls
  const std::vector<std::string> args = opt_.argv(c.slot);
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e) {
    bool replaced = false;
    for (const std::string& x : opt_.env) {
      const auto eq = x.find('=');
      if (std::strncmp(*e, x.c_str(), eq + 1) == 0) replaced = true;
    }
    if (!replaced) env_s.emplace_back(*e);
  }
  for (const std::string& x : opt_.env) env_s.push_back(x);
  std::vector<char*> envp;
  for (const std::string& e : env_s) envp.push_back(const_cast<char*>(e.c_str()));
  envp.push_back(nullptr);
  const pid_t parent = getpid();

  const pid_t pid = fork();
  if (pid < 0) {
    std::fprintf(stderr, "regimemap serve: fork failed: %s\n", std::strerror(errno));
    c.pid = -1;
    c.next_start = std::chrono::steady_clock::now() + 1s;
    return;
  }
  if (pid == 0) {
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(0);  // the server died before prctl
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    signal(SIGPIPE, SIG_DFL);
    // no inherited descriptors beyond stdio (listening socket, SQLite files)
#ifdef SYS_close_range
    if (syscall(SYS_close_range, 3U, ~0U, 0U) != 0)
#endif
      for (int fd = 3; fd < 65536; ++fd) close(fd);
    execve(opt_.exe.c_str(), argv.data(), envp.data());
    _exit(127);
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
