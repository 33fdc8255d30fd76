// A request-level error: a status code of the wire protocol and a human-readable message.
#pragma once

#include <stdexcept>
#include <string>

#include "wheelgait/v1/wheelgait.pb.h"

namespace wheelgait::server {

/// Thrown while serving a request; becomes the `Status` of its reply. The request changes nothing.
class StatusError : public std::runtime_error {
 public:
  StatusError(v1::StatusCode code, const std::string& message)
      : std::runtime_error(message), code_(code) {}
  v1::StatusCode code() const { return code_; }

 private:
  v1::StatusCode code_;
};

/// Fills `response` with an error Status (clearing any payload).
inline void set_error(v1::Response* response, v1::StatusCode code, const std::string& message) {
  v1::Status* status = response->mutable_error();
  status->set_code(code);
  status->set_message(message);
}

}  // namespace wheelgait::server
