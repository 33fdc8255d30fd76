// Minimal thread-safe logging to stderr with levels. Every line is escaped (no control
// characters reach the log, so client text cannot forge lines) and capped in length; protobuf's
// own messages go through the same threshold (route_protobuf_logs).
#pragma once

#include <cstddef>
#include <sstream>
#include <string>
#include <string_view>

namespace wheelgait::server {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3, kOff = 4 };

/// The longest message a log line carries [bytes, after escaping]; longer ones are cut and
/// marked "...(N bytes)".
constexpr std::size_t kMaxLogMessage = 2048;
/// The most bytes of client-supplied text (client_name, ...) a log line quotes.
constexpr std::size_t kMaxClientText = 64;

/// Parses "debug" | "info" | "warn" | "error" | "off"; throws std::invalid_argument otherwise.
LogLevel parse_log_level(std::string_view name);
/// The process-wide threshold (default kInfo).
void set_log_level(LogLevel level);
LogLevel log_level();
/// `text` with every byte outside printable ASCII (control characters, DEL, non-ASCII) written
/// as \xNN and backslashes as "\\"; at most `max_bytes` of the input, then "...(N bytes)".
std::string escape(std::string_view text, std::size_t max_bytes = kMaxLogMessage);
/// At most `max_bytes` of client-supplied `text`, then "...(N bytes)" if it was longer (the log
/// line escapes it).
std::string clip(std::string_view text, std::size_t max_bytes = kMaxClientText);
/// Writes one line "<time> <level> <escape(message)>" to stderr if `level` passes the threshold.
void log_line(LogLevel level, const std::string& message);
/// Sends protobuf's log messages (e.g. "String field contains invalid UTF-8") through log_line:
/// its INFO and WARNING at kWarn, its ERROR and FATAL at kError (FATAL still aborts in protobuf).
void route_protobuf_logs();

/// Builds a message with operator<< and logs it on destruction: `Log(LogLevel::kInfo) << "x"`.
class Log {
 public:
  explicit Log(LogLevel level) : level_(level), enabled_(level >= log_level()) {}
  ~Log() {
    if (enabled_) log_line(level_, stream_.str());
  }
  template <typename T>
  Log& operator<<(const T& value) {
    if (enabled_) stream_ << value;
    return *this;
  }

 private:
  LogLevel level_;
  bool enabled_;
  std::ostringstream stream_;
};

}  // namespace wheelgait::server
