#include "bounded_parse.h"

#include <google/protobuf/descriptor.h>

#include <cstdint>
#include <unordered_map>
#include <utility>

namespace wheelgait::server {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;

// Heap per parsed element, with the growth of the containers (a capacity up to twice the size)
// and malloc's 16-byte block headers.
// A string: a std::string (32 bytes), its block header, its slot (8, x2), and a heap buffer
// with its header and rounding when it is longer than 15 bytes.
constexpr std::size_t kStringOverhead = 96;
constexpr std::size_t kMessageOverhead = 128;  // a sub-message object, its block header
// An unknown field is a 16-byte UnknownField in a std::vector (x2); a length-delimited one also
// owns a heap std::string.
constexpr std::size_t kUnknownField = 32;
constexpr std::size_t kUnknownString = kUnknownField + kStringOverhead;
constexpr int kMaxDepth = 32;

class Scanner {
 public:
  Scanner(const ParseBounds& b, WireScan* out, const std::uint8_t* start, std::size_t size)
      : b_(b), out_(out), start_(start), size_(size) {
    const double limit =
        b.max_expansion * static_cast<double>(size) + static_cast<double>(b.slack_bytes);
    limit_ = limit >= 1.8e19 ? SIZE_MAX : static_cast<std::size_t>(limit);
  }

  /// Stops the scan as soon as the estimate passes the bound (a flood is refused early).
  bool over_limit(const std::uint8_t* p) {
    if (out_->estimated_bytes <= limit_) return false;
    fail("the message of " + std::to_string(size_) + " bytes would take about " +
         std::to_string(out_->estimated_bytes) + " bytes parsed (after its first " +
         std::to_string(p - start_) + " bytes), over the limit of " + std::to_string(limit_));
    return true;
  }

  bool malformed(std::string message) {
    out_->malformed = out_->ok;
    return fail(std::move(message));
  }

  bool fail(std::string message) {
    if (out_->ok) {
      out_->ok = false;
      out_->error = std::move(message);
    }
    return false;
  }

  bool varint(const std::uint8_t*& p, const std::uint8_t* end, std::uint64_t* v) {
    std::uint64_t x = 0;
    for (int shift = 0; shift < 70; shift += 7) {
      if (p == end) return malformed("truncated varint");
      const std::uint8_t c = *p++;
      x |= static_cast<std::uint64_t>(c & 0x7f) << (shift < 64 ? shift : 63);
      if (!(c & 0x80)) {
        *v = x;
        return true;
      }
    }
    return malformed("varint longer than 10 bytes");
  }

  static std::size_t scalar_bytes(const FieldDescriptor* f) {
    switch (f->cpp_type()) {
      case FieldDescriptor::CPPTYPE_BOOL:
        return 1;
      case FieldDescriptor::CPPTYPE_INT32:
      case FieldDescriptor::CPPTYPE_UINT32:
      case FieldDescriptor::CPPTYPE_FLOAT:
      case FieldDescriptor::CPPTYPE_ENUM:
        return 4;
      default:
        return 8;
    }
  }

  static bool fixed_width(const FieldDescriptor* f, std::size_t* width) {
    switch (f->type()) {
      case FieldDescriptor::TYPE_DOUBLE:
      case FieldDescriptor::TYPE_FIXED64:
      case FieldDescriptor::TYPE_SFIXED64:
        *width = 8;
        return true;
      case FieldDescriptor::TYPE_FLOAT:
      case FieldDescriptor::TYPE_FIXED32:
      case FieldDescriptor::TYPE_SFIXED32:
        *width = 4;
        return true;
      default:
        return false;
    }
  }

  /// The wire type the parser takes `f` in (a packable repeated field also takes 2); a field in
  /// any other wire type is kept as an unknown field.
  static int wire_type_of(const FieldDescriptor* f) {
    std::size_t width = 0;
    if (f->type() == FieldDescriptor::TYPE_STRING || f->type() == FieldDescriptor::TYPE_BYTES ||
        f->type() == FieldDescriptor::TYPE_MESSAGE)
      return 2;
    if (fixed_width(f, &width)) return width == 8 ? 1 : 5;
    return 0;
  }

  /// Scans one occurrence of a message of `type`. `instance` names the parsed message it merges
  /// into: repeated occurrences of a singular message field merge into one message, so their
  /// elements are counted together (Request.step sent 8 times is one StepRequest).
  bool message(const Descriptor* type, std::uint64_t instance, const std::uint8_t* p,
               const std::uint8_t* end, int depth) {
    if (depth > kMaxDepth) return fail("messages nested deeper than " + std::to_string(kMaxDepth));
    while (p < end) {
      std::uint64_t tag;
      if (!varint(p, end, &tag)) return false;
      if ((tag >> 3) > 0x1fffffff) return malformed("field number out of range");
      const auto number = static_cast<int>(tag >> 3);
      const int wire = static_cast<int>(tag & 7);
      if (number == 0) return malformed("field number 0");
      if (type != last_type_ || number != last_number_) {  // floods repeat one field
        last_type_ = type;
        last_number_ = number;
        last_field_ = type ? type->FindFieldByNumber(number) : nullptr;
      }
      const FieldDescriptor* f = last_field_;
      // A known field in a wire type the parser does not take for it is an unknown field.
      if (f && wire != wire_type_of(f) && !(wire == 2 && f->is_packable())) f = nullptr;
      const bool repeated = f && f->is_repeated();
      switch (wire) {
        case 0:
        case 1:
        case 5: {
          if (wire == 0) {
            std::uint64_t v;
            if (!varint(p, end, &v)) return false;
          } else {
            const std::size_t n = wire == 1 ? 8 : 4;
            if (static_cast<std::size_t>(end - p) < n)
              return malformed("truncated fixed-width field");
            p += n;
          }
          if (!f) {
            out_->estimated_bytes += kUnknownField;
          } else if (repeated) {
            out_->estimated_bytes += 2 * scalar_bytes(f);
            if (!count(instance, f, 1, b_.max_repeated_scalars)) return false;
          }
          break;
        }
        case 2: {
          std::uint64_t len;
          if (!varint(p, end, &len)) return false;
          if (len > static_cast<std::uint64_t>(end - p)) {
            return malformed("a length-delimited field of " + std::to_string(len) +
                             " bytes overruns the message");
          }
          const std::uint8_t* body = p;
          p += len;
          if (f && f->type() == FieldDescriptor::TYPE_MESSAGE) {
            std::uint64_t child;
            if (repeated) {
              if (!count(instance, f, 1, b_.max_repeated_objects)) return false;
              child = ++instances_;  // each element is a message of its own
              out_->estimated_bytes += kMessageOverhead;
            } else {
              auto [it, added] = children_.try_emplace({instance, number}, 0);
              if (added) {
                it->second = ++instances_;
                out_->estimated_bytes += kMessageOverhead;
              }
              child = it->second;
            }
            if (!message(f->message_type(), child, body, body + len, depth + 1)) return false;
          } else if (f && repeated && f->is_packable()) {
            std::size_t width = 0, n = 0;
            if (fixed_width(f, &width)) {
              n = len / width;
              // One exact reservation for the first chunk; later ones grow the array (x2).
              out_->estimated_bytes += (elements(instance, f) == 0 ? 1 : 2) * len;
            } else {
              for (const std::uint8_t* q = body; q < body + len; ++q) n += (*q & 0x80) == 0;
              out_->estimated_bytes += 2 * n * scalar_bytes(f);
            }
            if (!count(instance, f, n, b_.max_repeated_scalars)) return false;
          } else {
            // string, bytes, or an unknown field (kept as bytes by the parser).
            if (len > b_.max_string_bytes) {
              return fail(
                  std::string(f ? f->full_name() : "an unknown field " + std::to_string(number)) +
                  " of " + std::to_string(len) + " bytes exceeds the limit of " +
                  std::to_string(b_.max_string_bytes));
            }
            if (repeated && !count(instance, f, 1, b_.max_repeated_objects)) return false;
            out_->estimated_bytes += len + (f ? kStringOverhead : kUnknownString);
          }
          break;
        }
        default:
          return malformed("wire type " + std::to_string(wire) + " (groups are not used)");
      }
      if (over_limit(p)) return false;
    }
    return true;
  }

 private:
  struct PairHash {
    std::size_t operator()(const std::pair<std::uint64_t, int>& k) const {
      return std::hash<std::uint64_t>()(k.first * 0x9e3779b97f4a7c15ull ^
                                        static_cast<std::uint64_t>(k.second));
    }
  };

  std::size_t elements(std::uint64_t instance, const FieldDescriptor* f) const {
    const auto it = counts_.find({instance, f->number()});
    return it == counts_.end() ? 0 : it->second;
  }

  /// Adds `n` elements of repeated field `f` of message `instance`, over all its occurrences.
  bool count(std::uint64_t instance, const FieldDescriptor* f, std::size_t n, std::size_t limit) {
    std::size_t& total = counts_[{instance, f->number()}];
    total += n;
    if (total > limit) {
      return fail(f->full_name() + " has more than " + std::to_string(limit) + " elements");
    }
    return true;
  }

  const ParseBounds& b_;
  WireScan* out_;
  const std::uint8_t* start_;
  std::size_t size_, limit_;
  const Descriptor* last_type_ = nullptr;
  int last_number_ = 0;
  const FieldDescriptor* last_field_ = nullptr;
  // The scan's own memory: one entry per parsed message and field with elements or a message
  // (bounded by the schema: the protocol has no repeated message fields).
  std::uint64_t instances_ = 0;  // the root message is instance 0
  std::unordered_map<std::pair<std::uint64_t, int>, std::size_t, PairHash> counts_;
  std::unordered_map<std::pair<std::uint64_t, int>, std::uint64_t, PairHash> children_;
};

}  // namespace

WireScan scan_wire(const Descriptor* type, const void* data, std::size_t size,
                   const ParseBounds& bounds) {
  WireScan out;
  const auto* p = static_cast<const std::uint8_t*>(data);
  Scanner scanner(bounds, &out, p, size);
  out.estimated_bytes = kMessageOverhead;
  if (!scanner.message(type, 0, p, p + size, 0)) return out;
  scanner.over_limit(p + size);
  return out;
}

}  // namespace wheelgait::server
