// A child process of the server: fork and exec, with everything the child needs built before
// the fork (the server is multithreaded: after fork only async-signal-safe calls are allowed).
// The child dies with the server (PR_SET_PDEATHSIG), starts with no signal mask and SIGPIPE at
// its default, and inherits no descriptor beyond stdio: not the listening socket, the clients'
// sockets or the SQLite files.
#pragma once
#include <sys/types.h>

#include <string>
#include <vector>

namespace regimemap::server {

struct ChildSpec {
  std::string exe = "/proc/self/exe";
  std::vector<std::string> argv;  // argv[0] included
  std::vector<std::string> env;   // "NAME=value" entries added to (or replacing) the server's
  std::string stdout_path, stderr_path;  // empty: inherited
};

// The child's pid, or -1 with errno set when fork fails.
pid_t spawn_child(const ChildSpec& spec);

}  // namespace regimemap::server
