// The shortcut of decode_json for the requests clients send most (read, ping, state,
// status, info, list): a flat object of plain strings, small integers and arrays of
// plain strings, scanned once without building a JSON tree. Anything else (an escape,
// a non-ASCII byte, a float, a nested object, a repeated or unknown key, any error)
// is not decided here: the general decoder, nlohmann's parser, reads it, so that every
// error and every corner keeps its one meaning. The fuzz target and the codec tests
// check that the two agree on whatever the shortcut decides.
#include <charconv>
#include <cstdint>

#include "json_request_shortcut.hpp"

namespace hexapod::protocol {

namespace {

// A cursor over the line; every reader returns false to give up.
class Scanner {
 public:
  explicit Scanner(std::string_view text) : text_(text) {}

  void skip_blanks() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\t' || text_[pos_] == '\n' || text_[pos_] == '\r'))
      ++pos_;
  }
  bool take(char c) {
    skip_blanks();
    if (pos_ >= text_.size() || text_[pos_] != c) return false;
    ++pos_;
    return true;
  }
  bool next_is(char c) {
    skip_blanks();
    return pos_ < text_.size() && text_[pos_] == c;
  }
  bool at_end() {
    skip_blanks();
    return pos_ == text_.size();
  }
  // A string of printable ASCII without escapes: its bytes are its value.
  bool plain_string(std::string_view& out) {
    if (!take('"')) return false;
    const std::size_t start = pos_;
    for (; pos_ < text_.size(); ++pos_) {
      const char c = text_[pos_];
      if (c == '"') {
        out = text_.substr(start, pos_ - start);
        ++pos_;
        return true;
      }
      if (c < 0x20 || c > 0x7e || c == '\\') return false;
    }
    return false;
  }
  // An integer as JSON writes one (no leading zero, no fraction, no exponent), of at
  // most 18 digits: unsigned when it has no sign, as nlohmann's parser makes it.
  bool small_integer(Json& out) {
    skip_blanks();
    const std::size_t start = pos_;
    const bool negative = pos_ < text_.size() && text_[pos_] == '-';
    if (negative) ++pos_;
    const std::size_t digits = pos_;
    while (pos_ < text_.size() && text_[pos_] >= '0' && text_[pos_] <= '9') ++pos_;
    const std::size_t count = pos_ - digits;
    if (count == 0 || count > 18 || (text_[digits] == '0' && count > 1)) return false;
    if (pos_ < text_.size() && (text_[pos_] == '.' || text_[pos_] == 'e' || text_[pos_] == 'E')) return false;
    std::uint64_t magnitude = 0;
    std::from_chars(text_.data() + digits, text_.data() + pos_, magnitude);
    if (negative) {
      out = -static_cast<std::int64_t>(magnitude);
    } else {
      out = magnitude;
    }
    return pos_ > start;
  }
  bool plain_strings(std::vector<std::string>& out) {
    if (!take('[')) return false;
    if (take(']')) return true;
    do {
      std::string_view item;
      if (!plain_string(item)) return false;
      out.emplace_back(item);
    } while (take(','));
    return take(']');
  }

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
};

// The fields the shortcut knows, each seen at most once.
struct Fields {
  bool has_id = false, has_op = false, has_device = false, has_attr = false, has_attrs = false;
  Json id;
  std::string_view op, device, attr;
  std::vector<std::string> attrs;
};

bool read_field(Scanner& in, std::string_view key, Fields& f) {
  const auto once = [](bool& seen) { return !std::exchange(seen, true); };
  if (key == "id") {
    if (!once(f.has_id)) return false;
    std::string_view text;
    if (in.next_is('"')) {
      if (!in.plain_string(text)) return false;
      f.id = std::string(text);
      return true;
    }
    return in.small_integer(f.id);
  }
  if (key == "op") return once(f.has_op) && in.plain_string(f.op);
  if (key == "device") return once(f.has_device) && in.plain_string(f.device);
  if (key == "attr") return once(f.has_attr) && in.plain_string(f.attr);
  if (key == "attrs") return once(f.has_attrs) && in.plain_strings(f.attrs);
  return false;
}

bool read_object(std::string_view line, Fields& f) {
  Scanner in(line);
  if (!in.take('{')) return false;
  if (!in.take('}')) {
    do {
      std::string_view key;
      if (!in.plain_string(key) || !in.take(':') || !read_field(in, key, f)) return false;
    } while (in.take(','));
    if (!in.take('}')) return false;
  }
  return in.at_end();
}

// The ops whose fields are `device` and, for read and info, attribute names.
std::optional<Op> shortcut_op(std::string_view name) {
  for (const Op op : {Op::Read, Op::Ping, Op::State, Op::Status, Op::Info, Op::List})
    if (name == op_info(op).name) return op;
  return std::nullopt;
}

}  // namespace

std::optional<Decoded> decode_json_shortcut(std::string_view line) {
  Fields f;
  if (!read_object(line, f) || !f.has_op) return std::nullopt;
  const std::optional<Op> op = shortcut_op(f.op);
  if (!op) return std::nullopt;
  Decoded decoded;
  Request& request = decoded.request;
  request.form = Form::Json;
  request.id = std::move(f.id);
  request.op = *op;
  request.verb = std::string(f.op);
  request.device = std::string(f.device);
  if (*op == Op::Read || *op == Op::Info) {
    if (f.has_attr) request.attrs.emplace_back(f.attr);
    for (auto& name : f.attrs) request.attrs.push_back(std::move(name));
    for (const auto& name : request.attrs)
      if (name.empty()) return std::nullopt;  // the general decoder words the refusal
  }
  return decoded;
}

}  // namespace hexapod::protocol
