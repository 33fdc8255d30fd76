// Tests of ipc_path.cc (issue 17, finding 9): a second server bound an ipc path already in use
// and, when the first one exited and unlinked the file, became unreachable.
#include "ipc_path.h"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>

#include "server_test_util.h"

namespace wheelgait::server {
namespace {

using testing::client_options;
using testing::test_options;

std::string temp_dir() {
  char pattern[] = "/tmp/wg-ipc-XXXXXX";
  const char* d = ::mkdtemp(pattern);
  EXPECT_NE(d, nullptr);
  return d ? d : "/tmp";
}

/// A plain AF_UNIX listener at `path` (another program's socket); -1 on failure.
int listen_at(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  std::memcpy(a.sun_path, path.c_str(), path.size() + 1);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd, 4) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool exists(const std::string& path) {
  struct stat st;
  return ::lstat(path.c_str(), &st) == 0;
}

TEST(IpcPath, PathsOfEndpoints) {
  EXPECT_EQ(ipc_path("ipc:///tmp/a.sock"), "/tmp/a.sock");
  EXPECT_EQ(ipc_path("ipc://@abstract"), "");
  EXPECT_EQ(ipc_path("tcp://127.0.0.1:5555"), "");
}

TEST(IpcPath, RefusesALiveSocketOrAFileButNotAStaleSocket) {
  const std::string dir = temp_dir();
  const std::string live = dir + "/live.sock", stale = dir + "/stale.sock", file = dir + "/f";
  const int fd = listen_at(live);
  ASSERT_GE(fd, 0);
  EXPECT_THROW(refuse_live_ipc("ipc://" + live), std::runtime_error);
  const int gone = listen_at(stale);
  ASSERT_GE(gone, 0);
  ::close(gone);  // the file stays: a stale socket
  EXPECT_NO_THROW(refuse_live_ipc("ipc://" + stale));
  std::ofstream(file) << "data";
  EXPECT_THROW(refuse_live_ipc("ipc://" + file), std::runtime_error);
  EXPECT_NO_THROW(refuse_live_ipc("ipc://" + dir + "/none.sock"));
  ::close(fd);
  std::filesystem::remove_all(dir);
}

TEST(IpcPath, ASecondServerCannotTakeOverALivePath) {
  const std::string dir = temp_dir();
  const std::string path = dir + "/wg.sock";
  ServerOptions o = test_options();
  o.bind = "ipc://" + path;
  auto first = std::make_unique<Server>(o);
  first->start();
  Server second(o);
  try {
    second.start();
    ADD_FAILURE() << "the second server bound a live path";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("another server"), std::string::npos) << e.what();
  }
  client::Client c(client_options(*first));
  EXPECT_NO_THROW(c.handshake());  // the first one still answers on it
  first->stop();
  EXPECT_FALSE(exists(path));  // its own file, removed at exit
  // A stale file (a server that crashed) is taken over.
  const int crashed = listen_at(path);
  ::close(crashed);
  ASSERT_TRUE(exists(path));
  Server third(o);
  EXPECT_NO_THROW(third.start());
  third.stop();
  std::filesystem::remove_all(dir);
}

TEST(IpcPath, AtExitOnlyItsOwnSocketFileIsRemoved) {
  const std::string dir = temp_dir();
  const std::string path = dir + "/wg.sock";
  ServerOptions o = test_options();
  o.bind = "ipc://" + path;
  Server s(o);
  s.start();
  // Someone replaces the file with a socket of their own while the server runs.
  ASSERT_EQ(::unlink(path.c_str()), 0);
  const int theirs = listen_at(path);
  ASSERT_GE(theirs, 0);
  s.stop();
  EXPECT_TRUE(exists(path));  // not this server's any more: left alone
  ::close(theirs);
  std::filesystem::remove_all(dir);
}

// The probe alone had a race: two servers starting at once on a free path both found no live
// socket, and the second bind took the path over. Now a server holds the path's lock file from
// before its bind: a second claim is refused even before the first has bound.
TEST(IpcPath, APathClaimedButNotYetBoundIsRefused) {
  const std::string dir = temp_dir();
  const std::string endpoint = "ipc://" + dir + "/wg.sock";
  {
    const IpcLock first = claim_ipc(endpoint);
    EXPECT_TRUE(first.fd);
    EXPECT_EQ(first.path, dir + "/wg.sock.lock");
    EXPECT_FALSE(exists(dir + "/wg.sock"));  // not bound yet
    try {
      (void)claim_ipc(endpoint);
      ADD_FAILURE() << "a second claim of a claimed path succeeded";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("another server holds"), std::string::npos) << e.what();
    }
  }  // released
  EXPECT_TRUE(claim_ipc(endpoint).fd);
  // Another program's live socket: refused by the probe, and the lock file is not left behind.
  const int theirs = listen_at(dir + "/theirs.sock");
  ASSERT_GE(theirs, 0);
  EXPECT_THROW(claim_ipc("ipc://" + dir + "/theirs.sock"), std::runtime_error);
  EXPECT_FALSE(exists(dir + "/theirs.sock.lock"));
  ::close(theirs);
  EXPECT_FALSE(claim_ipc("ipc://@abstract").fd);  // no file, no lock
  EXPECT_FALSE(claim_ipc("tcp://127.0.0.1:*").fd);
  std::filesystem::remove_all(dir);
}

TEST(IpcPath, TwoServersStartingAtOnceGetThePathOnceAndTheLockGoesAtExit) {
  const std::string dir = temp_dir();
  const std::string path = dir + "/wg.sock";
  ServerOptions o = test_options(1);
  o.bind = "ipc://" + path;
  for (int round = 0; round < 4; ++round) {
    Server a(o), b(o);
    std::atomic<int> started{0};
    std::thread other([&] {
      try {
        b.start();
        ++started;
      } catch (const std::runtime_error&) {
      }
    });
    try {
      a.start();
      ++started;
    } catch (const std::runtime_error&) {
    }
    other.join();
    EXPECT_EQ(started.load(), 1) << "round " << round;
    a.stop();
    b.stop();
    EXPECT_FALSE(exists(path)) << "round " << round;
    EXPECT_FALSE(exists(path + ".lock")) << "round " << round;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace wheelgait::server
