// Runs the built wheelgait program for the CLI tests (WHEELGAIT_CLI is set by tests/CMakeLists).
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace wheelgait::testing {

/// Exit status and everything the program printed (stdout and stderr together).
struct Output {
  int status;
  std::string out;
};

/// Runs `wheelgait ARGS` through the shell.
inline Output run(const std::string& args) {
  const std::string command = std::string(WHEELGAIT_CLI) + " " + args + " 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  Output r{-1, ""};
  if (!pipe) return r;
  char buffer[4096];
  while (size_t n = fread(buffer, 1, sizeof buffer, pipe)) r.out.append(buffer, n);
  const int status = pclose(pipe);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace wheelgait::testing
