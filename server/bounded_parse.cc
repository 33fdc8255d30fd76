#include "bounded_parse.h"

#include <google/protobuf/descriptor.h>

#include <vector>

namespace wheelgait::server {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;

constexpr std::size_t kStringOverhead = 40;  // std::string + the RepeatedPtrField slot
constexpr std::size_t kMessageOverhead = 96;
constexpr int kMaxDepth = 32;

class Scanner {
 public:
  Scanner(const ParseBounds& b, WireScan* out) : b_(b), out_(out) {}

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

  bool message(const Descriptor* type, const std::uint8_t* p, const std::uint8_t* end, int depth) {
    if (depth > kMaxDepth) return fail("messages nested deeper than " + std::to_string(kMaxDepth));
    out_->estimated_bytes += kMessageOverhead;
    std::vector<std::size_t> objects(static_cast<std::size_t>(type ? type->field_count() : 0));
    while (p < end) {
      std::uint64_t tag;
      if (!varint(p, end, &tag)) return false;
      const auto number = static_cast<int>(tag >> 3);
      const int wire = static_cast<int>(tag & 7);
      if (number == 0) return malformed("field number 0");
      const FieldDescriptor* f = type ? type->FindFieldByNumber(number) : nullptr;
      const bool repeated = f && f->is_repeated();
      switch (wire) {
        case 0: {
          std::uint64_t v;
          if (!varint(p, end, &v)) return false;
          if (repeated) {
            out_->estimated_bytes += 2 * scalar_bytes(f);
            if (!count_scalars(f, 1, &objects)) return false;
          }
          break;
        }
        case 1:
        case 5: {
          const std::size_t n = wire == 1 ? 8 : 4;
          if (static_cast<std::size_t>(end - p) < n)
            return malformed("truncated fixed-width field");
          p += n;
          if (repeated) {
            out_->estimated_bytes += 2 * scalar_bytes(f);
            if (!count_scalars(f, 1, &objects)) return false;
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
            if (repeated && !count(f, &objects)) return false;
            if (!message(f->message_type(), body, body + len, depth + 1)) return false;
          } else if (f && repeated && f->is_packable()) {
            std::size_t width = 0, n = 0;
            if (fixed_width(f, &width)) {
              n = len / width;
              out_->estimated_bytes += len;  // parsed with one exact reservation
            } else {
              for (const std::uint8_t* q = body; q < body + len; ++q) n += (*q & 0x80) == 0;
              out_->estimated_bytes += 2 * n * scalar_bytes(f);
            }
            if (!count_scalars(f, n, &objects)) return false;
          } else {
            // string, bytes, or an unknown field (kept as bytes by the parser).
            if (len > b_.max_string_bytes) {
              return fail(
                  std::string(f ? f->full_name() : "an unknown field " + std::to_string(number)) +
                  " of " + std::to_string(len) + " bytes exceeds the limit of " +
                  std::to_string(b_.max_string_bytes));
            }
            if (repeated && !count(f, &objects)) return false;
            out_->estimated_bytes += len + kStringOverhead;
          }
          break;
        }
        default:
          return malformed("wire type " + std::to_string(wire) + " (groups are not used)");
      }
    }
    return true;
  }

 private:
  bool count_scalars(const FieldDescriptor* f, std::size_t n, std::vector<std::size_t>* counts) {
    std::size_t& total = (*counts)[static_cast<std::size_t>(f->index())];
    total += n;
    if (total > b_.max_repeated_scalars) {
      return fail(f->full_name() + " has more than " + std::to_string(b_.max_repeated_scalars) +
                  " elements");
    }
    return true;
  }

  bool count(const FieldDescriptor* f, std::vector<std::size_t>* objects) {
    std::size_t& n = (*objects)[static_cast<std::size_t>(f->index())];
    if (++n > b_.max_repeated_objects) {
      return fail(f->full_name() + " has more than " + std::to_string(b_.max_repeated_objects) +
                  " elements");
    }
    return true;
  }

  const ParseBounds& b_;
  WireScan* out_;
};

}  // namespace

WireScan scan_wire(const Descriptor* type, const void* data, std::size_t size,
                   const ParseBounds& bounds) {
  WireScan out;
  Scanner scanner(bounds, &out);
  const auto* p = static_cast<const std::uint8_t*>(data);
  if (!scanner.message(type, p, p + size, 0)) return out;
  const double limit =
      bounds.max_expansion * static_cast<double>(size) + static_cast<double>(bounds.slack_bytes);
  if (static_cast<double>(out.estimated_bytes) > limit) {
    out.ok = false;
    out.error = "the message of " + std::to_string(size) + " bytes would take about " +
                std::to_string(out.estimated_bytes) + " bytes parsed, over the limit of " +
                std::to_string(static_cast<std::size_t>(limit));
  }
  return out;
}

}  // namespace wheelgait::server
