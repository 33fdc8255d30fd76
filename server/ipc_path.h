// The socket files of ipc:// endpoints: a server never takes over a path that another live
// server answers on, and removes at exit only a socket file that is still its own.
#pragma once

#include <sys/types.h>

#include <string>

namespace wheelgait::server {

/// The socket file behind an ipc:// endpoint, as this server bound it.
struct IpcFile {
  std::string path;  ///< "" when the endpoint has no file (not ipc, or abstract "ipc://@...")
  dev_t device = 0;
  ino_t inode = 0;
};

/// The file path of an ipc:// endpoint, or "" (other transports, abstract sockets).
std::string ipc_path(const std::string& endpoint);

/// Before binding `endpoint`: throws std::runtime_error if its path exists and is not a
/// socket, or is a socket that accepts a connection (another server is live on it; ZeroMQ would
/// unlink it and bind anew). A socket file that refuses connections is stale: ZeroMQ replaces it.
void refuse_live_ipc(const std::string& endpoint);

/// After binding: the file's identity (device, inode), to recognise it at exit.
IpcFile ipc_file_of(const std::string& endpoint);

/// Removes the file only if it is still the one recorded (not replaced since). Returns whether
/// it removed it.
bool unlink_if_ours(const IpcFile& file);

}  // namespace wheelgait::server
