// The C++ client's step loop against a running wheelgait-server, the reference that
// clients/python/bench/throughput.py measures the Python client against (same server, same
// batch, same configuration, interleaved rounds).
//
// Usage: client_step_bench ENDPOINT tick|stride BATCH SECONDS
// Prints one JSON line: {"calls": n, "median_call_us": m, "env_steps_per_s": batch / median,
// "cpu_us_per_call": this process's CPU time (all threads, user + system) per call}.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "wheelgait/client/client.h"

namespace {

double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

int run(const std::string& endpoint, const std::string& mode, std::uint32_t batch, double seconds) {
  using namespace wheelgait;
  client::ClientOptions options;
  options.endpoint = endpoint;
  options.timeout = std::chrono::milliseconds(60000);
  client::Client c(options);
  c.handshake();
  const bool tick = mode == "tick";
  const auto env =
      c.create(v1::EnvConfig(), batch, tick ? v1::ACTION_MODE_TICK : v1::ACTION_MODE_STRIDE,
               v1::AUTORESET_MODE_NEXT_STEP, v1::INFO_DETAIL_FULL);
  std::vector<std::uint64_t> seeds(batch);
  for (std::uint32_t i = 0; i < batch; ++i) seeds[i] = i + 1;
  c.reset(env.handle(), seeds);
  const std::vector<double> actions(batch, tick ? 0.0 : 1.12842);
  std::vector<double> us;
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  double checksum = 0;
  const double cpu0 = cpu_seconds();
  while (std::chrono::steady_clock::now() < end || us.size() < 5) {
    const auto t0 = std::chrono::steady_clock::now();
    const v1::StepResponse& r = c.step(env.handle(), actions);
    // What a learner reads of every reply: the arrays, copied out (as the Python client does).
    std::vector<double> obs(r.observation().begin(), r.observation().end());
    std::vector<double> reward(r.reward().begin(), r.reward().end());
    checksum += obs.empty() ? 0 : obs[0] + reward[0];
    us.push_back(
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  const double cpu = cpu_seconds() - cpu0;
  c.close(env.handle());
  std::sort(us.begin(), us.end());
  const double median = us[us.size() / 2];
  std::printf(
      "{\"calls\": %zu, \"median_call_us\": %.3f, \"env_steps_per_s\": %.1f, "
      "\"cpu_us_per_call\": %.1f, \"checksum\": %.6g}\n",
      us.size(), median, batch / (median * 1e-6), 1e6 * cpu / static_cast<double>(us.size()),
      checksum);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s ENDPOINT tick|stride BATCH SECONDS\n", argv[0]);
    return 2;
  }
  const std::string mode = argv[2];
  const long batch = std::strtol(argv[3], nullptr, 10);
  const double seconds = std::strtod(argv[4], nullptr);
  if ((mode != "tick" && mode != "stride") || batch < 1 || !(seconds > 0)) {
    std::fprintf(stderr, "bad arguments: mode %s, batch %s, seconds %s\n", argv[2], argv[3],
                 argv[4]);
    return 2;
  }
  try {
    return run(argv[1], mode, static_cast<std::uint32_t>(batch), seconds);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "client_step_bench: %s\n", e.what());
    return 1;
  }
}
