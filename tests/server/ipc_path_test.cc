// Tests of ipc_path.cc (issue 17, finding 9): a second server bound an ipc path already in use
// and, when the first one exited and unlinked the file, became unreachable.
#include "ipc_path.h"

#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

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
    EXPECT_NE(std::string(e.what()).find("another server is live"), std::string::npos) << e.what();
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

}  // namespace
}  // namespace wheelgait::server
