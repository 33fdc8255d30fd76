// wheelgait: command-line front end of the simulator.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "cli/commands.h"

namespace {

constexpr const char* kUsage =
    "usage: wheelgait <command> [options]\n"
    "\n"
    "Simulator of the wheel gait of a compass-like biped (Sedoguchi and Asano).\n"
    "\n"
    "commands:\n"
    "  rollout      walk a number of strides from a start state, print one line per stride\n"
    "  fixed-point  find a fixed point or period-n orbit by Newton's method, and its multipliers\n"
    "  sweep        map the first return over a grid of dtheta1^(1) x T_set (Figs. 3 and 4)\n"
    "\n"
    "Run 'wheelgait <command> --help' for the options of a command.\n";

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs("wheelgait: error: missing command (try --help)\n", stderr);
    return 2;
  }
  if (std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  const std::string command = argv[1];
  try {
    if (command == "rollout") return wheelgait::cli::rollout(argc - 1, argv + 1);
    if (command == "fixed-point") return wheelgait::cli::fixed_point(argc - 1, argv + 1);
    if (command == "sweep") return wheelgait::cli::sweep(argc - 1, argv + 1);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "wheelgait %s: error: %s\n", command.c_str(), e.what());
    return 2;
  }
  std::fprintf(stderr, "wheelgait: error: unknown command '%s' (try --help)\n", command.c_str());
  return 2;
}
