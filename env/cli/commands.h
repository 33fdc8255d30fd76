// The subcommands of the wheelgait program. Each returns the process exit code.
#pragma once

namespace wheelgait::cli {

/// `wheelgait rollout`: walks strides from the paper's Eq. (20) start or a post-impact state.
int rollout(int argc, char** argv);

}  // namespace wheelgait::cli
