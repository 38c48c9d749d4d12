// Fuzz target: the JSON request decoder (protocol/json_codec.hpp), fed what a client
// may send on a connection. The bytes are split into lines as the server does, and
// each line is decoded and answered the way a session answers it.
//
// Invariants beyond "no crash, no leak, no undefined behaviour":
// - a decoded request satisfies what the dispatcher relies on (op and verb agree,
//   required fields present, subscription parameters inside their ranges);
// - a refusal is BAD_REQUEST or INVALID_VALUE with a description;
// - the reply is one line of valid JSON that echoes the request's id and says
//   ok exactly when decoding succeeded;
// - decode_line (the server's entry point) agrees with decode_json on JSON lines;
// - decode_json (with its shortcut for the common requests) agrees with
//   decode_json_parsed (nlohmann's parser on every line);
// - a line nested deeper than kMaxJsonDepth is refused (deeper ones overflowed the
//   stack in nlohmann's recursive copy and dump);
// - a command's argument or a written value, given to each of the hexapod device's
//   argument parsers (devices/src/command_args.hpp), gives a typed request or a
//   refusal with a reason and a description, and a typed request holds only finite
//   numbers within what the parser promises.
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_check.hpp"
#include "request_checks.hpp"
#include "hexapod/protocol/json_codec.hpp"
#include "command_args.hpp"
#include "hexapod/protocol/request.hpp"

namespace {

using hexapod::protocol::Decoded;
using hexapod::protocol::EventKind;
using hexapod::protocol::Json;
using hexapod::protocol::Op;
using hexapod::protocol::Request;
namespace reason = hexapod::dev::reason;

void check_request(const Request& r) {
  FUZZ_CHECK(r.form == hexapod::protocol::Form::Json, "a JSON line decoded into a text request");
  const auto op = hexapod::protocol::op_from_string(r.verb);
  FUZZ_CHECK(op && *op == r.op, "verb '" + r.verb + "' does not name op " + hexapod::protocol::to_string(r.op));
  hexapod::fuzz::check_request_fields(r);
  if (r.op == Op::Subscribe)
    FUZZ_CHECK(r.subscription.kind == EventKind::Change || r.subscription.kind == EventKind::Periodic,
               "unknown event kind");
  if (r.op == Op::Select) FUZZ_CHECK(!r.device.empty(), "select without a device");
}

template <class T>
bool parsed(const hexapod::dev::Result<T>& r, const char* parser) {
  if (!r) FUZZ_CHECK(!r.error().reason.empty() && !r.error().desc.empty(), std::string(parser) + ": a refusal without words");
  return bool(r);
}

void check_axes(const hexapod::dev::AxisRequest& r, const char* parser) {
  for (const auto& v : r.values)
    FUZZ_CHECK(!v || (std::isfinite(*v) && std::abs(*v) <= 6 * hexapod::dev::kAbsurdCoordinate),
               std::string(parser) + ": an axis value that is not finite or absurd");
}

// The device's parsers, on a command argument or a written value.
void check_device_arguments(const Json& arg) {
  namespace dev = hexapod::dev;
  static const hexapod::kin::WorkspaceLimits ranges{};
  for (const bool relative : {false, true})
    if (auto r = dev::axis_request(arg, relative, ranges); parsed(r, "axis_request")) check_axes(r.value(), "axis_request");
  if (auto r = dev::trajectory_request(arg, ranges); parsed(r, "trajectory_request")) {
    FUZZ_CHECK(!r.value().points.empty() && r.value().points.size() <= dev::kMaxTrajectoryPoints, "trajectory points");
    for (const auto& p : r.value().points) check_axes(p, "trajectory_request");
  }
  if (auto r = dev::fly_scan_args(arg, ranges); parsed(r, "fly_scan_args")) {
    check_axes(r.value().first, "fly_scan_args");
    FUZZ_CHECK(std::isfinite(r.value().interval_s), "fly_scan_args: interval");
  }
  parsed(dev::record_args(arg), "record_args");
  if (auto r = dev::recorder_query(arg); parsed(r, "recorder_query"))
    FUZZ_CHECK(r.value().from <= r.value().to && r.value().every >= 1, "recorder_query: from, to, every");
  if (auto r = dev::reach_direction(arg); parsed(r, "reach_direction") && r.value())
    FUZZ_CHECK(r.value()->allFinite() && r.value()->norm() > 0, "reach_direction: a direction that is none");
  const dev::LegLimitRange speed{"velocity", "mm/s", 0.1, 10, 200};
  if (auto r = dev::leg_limit_value(arg, speed); parsed(r, "leg_limit_value"))
    FUZZ_CHECK(r.value() >= speed.min && r.value() <= speed.max, "leg_limit_value: outside its range");
  for (const char* name : {"user_frame", "pose"}) parsed(dev::frame_from(name, arg), "frame_from");
  parsed(dev::pivot_from(arg), "pivot_from");
}

void check_line(std::string_view line) {
  const Decoded decoded = hexapod::protocol::decode_json(line);
  // decode_json's shortcut for the common requests decides as the parser does.
  const Decoded general = hexapod::protocol::decode_json_parsed(line);
  FUZZ_CHECK(decoded.ok() == general.ok() && decoded.request.op == general.request.op &&
                 decoded.request.verb == general.request.verb && decoded.request.device == general.request.device &&
                 decoded.request.attrs == general.request.attrs && decoded.request.id == general.request.id &&
                 decoded.request.id.dump() == general.request.id.dump() &&
                 (decoded.ok() || (decoded.error->reason == general.error->reason && decoded.error->desc == general.error->desc)),
             "decode_json and decode_json_parsed disagree");
  if (hexapod::protocol::json_nesting_exceeds(line))
    FUZZ_CHECK(!decoded.ok(), "a line nested deeper than kMaxJsonDepth was accepted");
  if (decoded.ok()) {
    check_request(decoded.request);
    if (decoded.request.op == Op::Command) check_device_arguments(decoded.request.arg);
    if (decoded.request.op == Op::Write) check_device_arguments(decoded.request.value);
  } else {
    const auto& error = *decoded.error;
    FUZZ_CHECK(error.reason == reason::kBadRequest || error.reason == reason::kInvalidValue,
               "unexpected reason " + error.reason);
    FUZZ_CHECK(!error.desc.empty(), "a refusal without a description");
  }

  // The reply a session sends back: one line, valid JSON, the id echoed.
  const auto reply = decoded.ok() ? hexapod::protocol::ok_reply(decoded.request)
                                  : hexapod::protocol::error_reply(decoded.request, *decoded.error);
  const std::string bytes = hexapod::protocol::encode_reply(decoded.request, reply);
  FUZZ_CHECK(!bytes.empty() && bytes.back() == '\n', "the reply does not end its line");
  FUZZ_CHECK(hexapod::fuzz::count_char(bytes, '\n') == 1, "the reply spans several lines: " + bytes);
  const Json parsed = Json::parse(bytes.begin(), bytes.end() - 1, nullptr, false);
  FUZZ_CHECK(!parsed.is_discarded() && parsed.is_object(), "the reply is not a JSON object: " + bytes);
  FUZZ_CHECK(parsed.contains("id") && parsed["id"] == decoded.request.id, "the reply does not echo the id: " + bytes);
  FUZZ_CHECK(parsed.contains("ok") && parsed["ok"] == decoded.ok(), "the reply's ok is wrong: " + bytes);
  if (!decoded.ok()) {
    FUZZ_CHECK(parsed.contains("error") && parsed["error"].is_object() &&
                   parsed["error"].value("reason", std::string()) == decoded.error->reason &&
                   !parsed["error"].value("desc", std::string()).empty(),
               "the error reply lost its reason or description: " + bytes);
  }

  // The server's entry point routes a line that starts with '{' to the same decoder.
  std::string_view trimmed = line;
  if (!trimmed.empty() && trimmed.back() == '\r') trimmed.remove_suffix(1);
  const auto first = trimmed.find_first_not_of(" \t");
  if (first != std::string_view::npos && trimmed[first] == '{') {
    const Decoded routed = hexapod::protocol::decode_line(line, {});
    const Decoded direct = hexapod::protocol::decode_json(trimmed);
    FUZZ_CHECK(routed.ok() == direct.ok() && routed.request.op == direct.request.op &&
                   (routed.ok() || routed.error->reason == direct.error->reason),
               "decode_line and decode_json disagree");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  for (std::string_view line : hexapod::fuzz::split_lines(hexapod::fuzz::as_text(data, size))) check_line(line);
  return 0;
}
