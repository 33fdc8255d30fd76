#include "ipc_path.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace wheelgait::server {

std::string ipc_path(const std::string& endpoint) {
  if (endpoint.rfind("ipc://", 0) != 0 || endpoint.size() <= 6 || endpoint[6] == '@') return "";
  return endpoint.substr(6);
}

void refuse_live_ipc(const std::string& endpoint) {
  const std::string path = ipc_path(endpoint);
  if (path.empty() || path == "*") return;
  struct stat st;
  if (::lstat(path.c_str(), &st) != 0) return;  // no file: nothing to take over
  if (!S_ISSOCK(st.st_mode)) {
    throw std::runtime_error("cannot bind " + endpoint + ": " + path +
                             " exists and is not a socket (it would be deleted)");
  }
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof addr.sun_path) return;  // ZeroMQ refuses the bind itself
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return;
  const int rc = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr);
  const int error = errno;
  ::close(fd);
  if (rc == 0 || error == EAGAIN) {  // EAGAIN: a live listener with a full backlog
    throw std::runtime_error("cannot bind " + endpoint +
                             ": another server is live on it (stop it, or choose another path)");
  }
}

IpcLock claim_ipc(const std::string& endpoint) {
  const std::string path = ipc_path(endpoint);
  if (path.empty() || path == "*") return IpcLock{};
  IpcLock lock;
  lock.path = path + ".lock";
  for (;;) {
    const int fd = ::open(lock.path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (fd < 0) {
      throw std::runtime_error("cannot bind " + endpoint + ": cannot open the lock file " +
                               lock.path + ": " + std::strerror(errno));
    }
    auto held = std::shared_ptr<int>(new int(fd), [](int* p) {
      ::close(*p);
      delete p;
    });
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int error = errno;
      if (error == EWOULDBLOCK) {
        throw std::runtime_error("cannot bind " + endpoint + ": another server holds " + lock.path +
                                 " (it is live or starting on this path)");
      }
      throw std::runtime_error("cannot bind " + endpoint + ": cannot lock " + lock.path + ": " +
                               std::strerror(error));
    }
    // The file locked must still be the one at the path: a server that exits unlinks it while
    // it holds the lock, so a file locked after that is gone from the path (try again).
    struct stat locked, now;
    if (::fstat(fd, &locked) == 0 && ::stat(lock.path.c_str(), &now) == 0 &&
        locked.st_dev == now.st_dev && locked.st_ino == now.st_ino) {
      lock.fd = std::move(held);
      break;
    }
  }
  try {
    refuse_live_ipc(endpoint);  // a server that takes no lock (an older one), or another program
  } catch (...) {
    ::unlink(lock.path.c_str());  // still held: see unlink_if_ours
    throw;
  }
  return lock;
}

IpcFile ipc_file_of(const std::string& endpoint, IpcLock lock) {
  IpcFile f;
  f.path = ipc_path(endpoint);
  struct stat st;
  if (f.path.empty() || ::lstat(f.path.c_str(), &st) != 0) return IpcFile{};
  f.device = st.st_dev;
  f.inode = st.st_ino;
  f.lock = std::move(lock);
  return f;
}

bool unlink_if_ours(const IpcFile& file) {
  if (file.path.empty()) return false;
  struct stat st;
  const bool ours = ::lstat(file.path.c_str(), &st) == 0 && st.st_dev == file.device &&
                    st.st_ino == file.inode;  // not replaced since
  const bool removed = ours && ::unlink(file.path.c_str()) == 0;
  if (file.lock.fd) ::unlink(file.lock.path.c_str());  // still held: see claim_ipc
  return removed;
}

}  // namespace wheelgait::server
