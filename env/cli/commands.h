// The subcommands of the wheelgait program. Each returns the process exit code.
#pragma once

namespace wheelgait::cli {

/// `wheelgait rollout`: walks strides from the paper's Eq. (20) start or a post-impact state.
int rollout(int argc, char** argv);
/// `wheelgait fixed-point`: a fixed point or period-n orbit by Newton's method, and its
/// multipliers.
int fixed_point(int argc, char** argv);
/// `wheelgait sweep`: the first-return maps of the paper's Figs. 3 and 4 on a thread pool.
int sweep(int argc, char** argv);

}  // namespace wheelgait::cli
