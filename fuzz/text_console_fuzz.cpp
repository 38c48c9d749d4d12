// Fuzz target: the text-console parser (protocol/text_console.hpp), fed what a
// person or a script may type into telnet or nc. The bytes are split into lines as
// the server does; each line is parsed, answered, and its tail parsed as a value.
//
// Invariants beyond "no crash, no leak, no undefined behaviour":
// - a blank line, and only a blank line, gives the empty refusal (no answer);
// - any other refusal has a known reason and a description, and its reply is
//   exactly one line starting with "ERROR <REASON>: ";
// - a parsed request holds finite numbers only (the protocol has no NaN or
//   infinity), a lower-case verb, and the fields the dispatcher relies on;
// - decode_line (the server's entry point) agrees with parse_text on non-JSON lines.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_check.hpp"
#include "request_checks.hpp"
#include "hexapod/protocol/request.hpp"
#include "hexapod/protocol/text_console.hpp"

namespace {

using hexapod::protocol::Decoded;
using hexapod::protocol::Json;
using hexapod::protocol::Op;
using hexapod::protocol::Request;
namespace reason = hexapod::dev::reason;

// A device's commands, one of each kind of argument, so that every path of the
// command-verb decoding is reached (the parser takes the verbs from the device).
const std::vector<hexapod::dev::CommandInfo>& device_commands() {
  using hexapod::dev::ArgType;
  static const std::vector<hexapod::dev::CommandInfo> all = {
      {.name = "MoveTo", .arg = ArgType::AxisValues, .verb = "move"},
      {.name = "Stop", .stops = true, .verb = "stop"},
      {.name = "SetPivot", .arg = ArgType::Doubles, .arg_count = 3, .verb = "pivot"},
      {.name = "InjectFault", .arg = ArgType::Object, .verb = "inject"},
      {.name = "SavePosition", .arg = ArgType::NameAndAxisValues, .verb = "save"},
  };
  return all;
}

bool is_blank(std::string_view text) {
  return text.find_first_not_of(" \t\r\n") == std::string_view::npos;
}

bool is_text_reason(const std::string& r) {
  return r == reason::kBadRequest || r == reason::kInvalidValue;
}

void check_request(const Request& r) {
  FUZZ_CHECK(r.form == hexapod::protocol::Form::Text, "a text line decoded into a JSON request");
  FUZZ_CHECK(!r.verb.empty(), "a request without a verb");
  FUZZ_CHECK(std::none_of(r.verb.begin(), r.verb.end(), [](unsigned char c) { return std::isupper(c) != 0; }),
             "verb '" + r.verb + "' is not lower case");
  FUZZ_CHECK(hexapod::fuzz::all_numbers_finite(r.value), "a non-finite number in the written value");
  FUZZ_CHECK(hexapod::fuzz::all_numbers_finite(r.arg), "a non-finite number in the command argument");
  hexapod::fuzz::check_request_fields(r);
  if (r.op == Op::Command && r.verb == "move") {
    FUZZ_CHECK(r.arg.is_object(), r.verb + " did not make an AXIS=VALUE object");
    for (const auto& [key, value] : r.arg.items()) {
      FUZZ_CHECK(!key.empty(), "an empty axis name");
      FUZZ_CHECK(!value.is_null(), "axis " + key + " without a value");
    }
  }
}

void check_line(std::string_view line) {
  const Decoded decoded = hexapod::protocol::parse_text(line, device_commands());
  if (decoded.ok()) {
    FUZZ_CHECK(!is_blank(line), "a blank line made a request");
    check_request(decoded.request);
    // Every op's reply formats (empty body: what a device that returns nothing gives).
    const std::string bytes = hexapod::protocol::encode_reply(decoded.request, hexapod::protocol::ok_reply(decoded.request));
    FUZZ_CHECK(!bytes.empty() && bytes.back() == '\n', "the reply does not end its line");
  } else {
    const auto& error = *decoded.error;
    FUZZ_CHECK(error.reason.empty() == is_blank(line), "the empty refusal is for blank lines only");
    if (!error.reason.empty()) {
      FUZZ_CHECK(is_text_reason(error.reason), "unexpected reason " + error.reason);
      FUZZ_CHECK(!error.desc.empty(), "a refusal without a description");
      const std::string bytes =
          hexapod::protocol::encode_reply(decoded.request, hexapod::protocol::error_reply(decoded.request, error));
      const std::string head = "ERROR " + error.reason + ": ";
      FUZZ_CHECK(bytes.rfind(head, 0) == 0, "an error reply not starting with '" + head + "': " + bytes);
      FUZZ_CHECK(bytes.back() == '\n' && hexapod::fuzz::count_char(bytes, '\n') == 1,
                 "an error reply that is not exactly one line: " + bytes);
    }
  }

  // The server's entry point sends every line not starting with '{' here.
  std::string_view trimmed = line;
  if (!trimmed.empty() && trimmed.back() == '\r') trimmed.remove_suffix(1);
  const auto first = trimmed.find_first_not_of(" \t");
  if (first == std::string_view::npos || trimmed[first] != '{') {
    const Decoded routed = hexapod::protocol::decode_line(line, device_commands());
    FUZZ_CHECK(routed.ok() == decoded.ok() && routed.request.op == decoded.request.op &&
                   (routed.ok() || routed.error->reason == decoded.error->reason),
               "decode_line and parse_text disagree");
  }

  // A console value on its own: what follows `write ATTR`.
  const auto value = hexapod::protocol::parse_text_value(line);
  if (value.ok()) {
    FUZZ_CHECK(hexapod::fuzz::all_numbers_finite(value.value()), "parse_text_value gave a non-finite number");
  } else {
    FUZZ_CHECK(is_text_reason(value.error().reason) && !value.error().desc.empty(),
               "parse_text_value refused without a known reason: " + value.error().reason);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  for (std::string_view line : hexapod::fuzz::split_lines(hexapod::fuzz::as_text(data, size))) check_line(line);
  return 0;
}
