// The socket files of ipc:// endpoints: a server never takes over a path that another live
// server answers on, and removes at exit only a socket file that is still its own.
#pragma once

#include <sys/types.h>

#include <memory>
#include <string>

namespace wheelgait::server {

/// The lock of an ipc path: the file `path + ".lock"`, held with flock(LOCK_EX) from before the
/// bind until the server is done with the path. Empty for endpoints without a file.
struct IpcLock {
  std::string path;         ///< of the lock file
  std::shared_ptr<int> fd;  ///< closed (the lock released) with the last copy
};

/// The socket file behind an ipc:// endpoint, as this server bound it.
struct IpcFile {
  std::string path;  ///< "" when the endpoint has no file (not ipc, or abstract "ipc://@...")
  dev_t device = 0;
  ino_t inode = 0;
  IpcLock lock;  ///< held while this server owns the path
};

/// The file path of an ipc:// endpoint, or "" (other transports, abstract sockets).
std::string ipc_path(const std::string& endpoint);

/// Before binding `endpoint`: throws std::runtime_error if its path exists and is not a
/// socket, or is a socket that accepts a connection (another server is live on it; ZeroMQ would
/// unlink it and bind anew). A socket file that refuses connections is stale: ZeroMQ replaces it.
void refuse_live_ipc(const std::string& endpoint);

/// Before binding: takes the lock of `endpoint`'s path, then refuse_live_ipc(). Throws
/// std::runtime_error if another server holds the lock (it may not have bound yet: the probe
/// alone had a race between two servers starting at once) or answers on the path. The lock file
/// is created next to the socket file (its directory must be writable, as for the socket).
IpcLock claim_ipc(const std::string& endpoint);

/// After binding: the file's identity (device, inode), to recognise it at exit, and its lock.
IpcFile ipc_file_of(const std::string& endpoint, IpcLock lock = {});

/// Removes the file only if it is still the one recorded (not replaced since), and then the lock
/// file (still held, so no other server can be between locking and checking it). Returns whether
/// it removed the socket file.
bool unlink_if_ours(const IpcFile& file);

}  // namespace wheelgait::server
