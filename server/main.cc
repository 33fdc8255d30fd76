// wheelgait-server: serves wheelgait environments over ZeroMQ. See --help.
#include <malloc.h>
#include <pthread.h>
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <future>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "curve.h"
#include "logging.h"
#include "options.h"
#include "server.h"

namespace {

// Blocks of at least this size are mmapped, and so go back to the system when freed. glibc's
// default threshold grows to the largest block freed (up to 32 MiB), so after a flood of 16 MB
// request bodies (allocated by ZeroMQ's I/O thread) every later body came from the heap, and
// the freed heap stayed: 154 MB retained after issue 17's flood 2b, 10 MB with this.
constexpr int kMmapThreshold = 1 << 20;

}  // namespace

int main(int argc, char** argv) {
  using namespace wheelgait::server;
  mallopt(M_MMAP_THRESHOLD, kMmapThreshold);  // fixed: glibc no longer raises it
  // Block SIGINT and SIGTERM in every thread; the main thread waits for them with sigwait, so no
  // ZeroMQ call is ever interrupted by a handler.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  try {
    const CommandLine cl = parse_command_line(std::vector<std::string>(argv + 1, argv + argc));
    if (cl.action == CommandLine::Action::kHelp) {
      std::cout << help_text();
      return 0;
    }
    if (cl.action == CommandLine::Action::kGenKeys) {
      const KeyPair keys = generate_keypair();
      write_keypair(cl.gen_keys_prefix, keys);
      std::cout << "wrote " << cl.gen_keys_prefix << ".key (secret) and " << cl.gen_keys_prefix
                << ".pub (public: " << keys.public_key << ")\n";
      return 0;
    }
    Server server(cl.options);
    server.start();
    std::cout << "wheelgait-server ready on";
    for (const auto& e : server.endpoints()) std::cout << " " << e;
    std::cout << std::endl;
    int sig = 0;
    sigwait(&signals, &sig);
    Log(LogLevel::kInfo) << "signal " << sig << ": shutting down";
    // In-flight requests stop at their next slice boundary and every request is answered
    // UNAVAILABLE before the router closes (Server::stop drains for up to 10 s, then answers
    // what is left itself). Only a server that has not stopped long after that is abandoned.
    std::promise<void> stopped;
    auto done = stopped.get_future();
    std::thread stopper([&] {
      server.stop();
      stopped.set_value();
    });
    if (done.wait_for(std::chrono::seconds(30)) != std::future_status::ready) {
      Log(LogLevel::kWarn) << "the server did not stop within 30 s: exiting without it";
      std::_Exit(1);
    }
    stopper.join();
    return 0;
  } catch (const std::invalid_argument& e) {
    std::cerr << "wheelgait-server: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "wheelgait-server: " << e.what() << "\n";
    return 1;
  }
}
