// Minimal thread-safe logging to stderr with levels.
#pragma once

#include <sstream>
#include <string>
#include <string_view>

namespace wheelgait::server {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarn = 2, kError = 3, kOff = 4 };

/// Parses "debug" | "info" | "warn" | "error" | "off"; throws std::invalid_argument otherwise.
LogLevel parse_log_level(std::string_view name);
/// The process-wide threshold (default kInfo).
void set_log_level(LogLevel level);
LogLevel log_level();
/// Writes one line "<time> <level> <message>" to stderr if `level` passes the threshold.
void log_line(LogLevel level, const std::string& message);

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
