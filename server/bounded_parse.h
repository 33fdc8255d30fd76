// A cheap pre-check of a protobuf message's wire format against limits, before it is parsed:
// parsing multiplies memory for some inputs (an empty `bytes` element costs 2 bytes on the wire
// and ~40 in memory; a 1-byte varint becomes 8), so the router scans first and parses only what
// stays within a bounded multiple of its size. Linear in the bytes, no allocation per element.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace google::protobuf {
class Descriptor;
}

namespace wheelgait::server {

struct ParseBounds {
  /// Elements of one repeated string, bytes or message field in one message (e.g. state blobs).
  std::size_t max_repeated_objects = 4096;
  /// Elements of one repeated scalar field in one message (packed or not).
  std::size_t max_repeated_scalars = 4 * 4096;
  /// Bytes of one string or bytes value, or one unknown length-delimited field.
  std::size_t max_string_bytes = 64 << 10;
  /// The parsed message's estimated heap size may be at most this factor times the wire size
  /// plus `slack_bytes`.
  double max_expansion = 3.0;
  std::size_t slack_bytes = 64 << 10;
};

/// The scan of one message.
struct WireScan {
  bool ok = true;
  bool malformed = false;           ///< !ok because the bytes are not valid wire format
  std::string error;                ///< names the field and the count or size, when !ok
  std::size_t estimated_bytes = 0;  ///< heap the parsed message would take (estimate)
};

/// Scans `size` bytes as a `type` message (recursing into known message fields). The estimate
/// counts every field: unknown fields, known fields in a wire type the parser does not take for
/// them (both kept as unknown fields: 32 bytes each, plus their bytes), and every occurrence of
/// a repeated or singular field, added up. Element limits hold over all occurrences: a singular
/// message field sent several times parses into one merged message, so its elements are counted
/// together. Refuses: a repeated string/bytes/message field with more than max_repeated_objects
/// elements, a repeated scalar field with more than max_repeated_scalars, a string or unknown
/// length-delimited field over max_string_bytes, an estimate over the expansion bound, groups,
/// and truncated or invalid wire data.
WireScan scan_wire(const google::protobuf::Descriptor* type, const void* data, std::size_t size,
                   const ParseBounds& bounds);

}  // namespace wheelgait::server
