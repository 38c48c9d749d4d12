#pragma once
// The JSON-lines form of the protocol: one JSON object per line each way.
// Request:  {"id":1,"op":"read","device":"sim/hexapod/m3","attrs":["z"]}
// Reply:    {"id":1,"ok":true,"values":{"z":{"value":0.0,"w_value":0.0,"quality":"VALID","time":1765000000.123}}}
// Failure:  {"id":1,"ok":false,"error":{"reason":"OUT_OF_RANGE","desc":"..."}}
// Event:    {"event":"change","sub":5,"device":"sim/hexapod/m3","attr":"z","value":..,"w_value":..,"quality":..,"time":..}
// docs/protocol.md is the reference.
#include <string>
#include <string_view>

#include "hexapod/protocol/request.hpp"

namespace hexapod::protocol {

// Arrays and objects nested deeper than this are refused before parsing: nlohmann
// copies and serializes recursively, so one line of 100000 '[' overflowed the stack
// (found by fuzz/json_request_fuzz.cpp). Requests need a few levels.
inline constexpr int kMaxJsonDepth = 100;

// True when `text` nests arrays and objects deeper than `max_depth` (brackets inside
// strings do not count). Linear, allocates nothing.
bool json_nesting_exceeds(std::string_view text, int max_depth = kMaxJsonDepth);

// Decodes one JSON request line. Malformed JSON, a missing or unknown op and
// fields of the wrong type give a BAD_REQUEST error whose desc names the field.
// Unknown fields are ignored so that clients may send newer requests.
Decoded decode_json(std::string_view line);
// decode_json without its shortcut for the commonest requests (a flat read, ping,
// state...): nlohmann's parser on every line. decode_json gives what this gives for
// every line (fuzz/json_request_fuzz.cpp and tests/protocol check).
Decoded decode_json_parsed(std::string_view line);

// A wait's timeout (s) must be finite, > 0 and at most kMaxWaitTimeout: the
// INVALID_VALUE error naming the value and the range, or nothing. Both forms use it.
std::optional<dev::Error> check_wait_timeout(double timeout_s);

// One line, without the terminating '\n'.
std::string encode_json_reply(const Reply& reply);
std::string encode_json_event(const Event& event);

// Serializes without throwing: NaN and infinities become null, invalid UTF-8 is
// replaced (a client's bytes may be echoed in an error description).
std::string dump_json(const OrderedJson& value);
std::string dump_json(const Json& value);

}  // namespace hexapod::protocol
