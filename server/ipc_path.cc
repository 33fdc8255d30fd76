#include "ipc_path.h"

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

IpcFile ipc_file_of(const std::string& endpoint) {
  IpcFile f;
  f.path = ipc_path(endpoint);
  struct stat st;
  if (f.path.empty() || ::lstat(f.path.c_str(), &st) != 0) return IpcFile{};
  f.device = st.st_dev;
  f.inode = st.st_ino;
  return f;
}

bool unlink_if_ours(const IpcFile& file) {
  if (file.path.empty()) return false;
  struct stat st;
  if (::lstat(file.path.c_str(), &st) != 0) return false;
  if (st.st_dev != file.device || st.st_ino != file.inode) return false;  // replaced since
  return ::unlink(file.path.c_str()) == 0;
}

}  // namespace wheelgait::server
