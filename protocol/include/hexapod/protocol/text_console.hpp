#pragma once
// The text console: what a person types in telnet or nc. Lines such as
//   read z theta | write z 0.2 | move x=1 z=-2 | mvr z=0.01 | check z=100 | stop
//   watch z 0.5 | cmd SetPivot {"x":0,"y":0,"z":10} | device sim/hexapod/m3 | quit
// decode into the same Request as JSON lines; replies are readable text and
// every error line starts with "ERROR <REASON>: ". docs/protocol.md is the reference.
#include <string>
#include <string_view>
#include <vector>

#include "hexapod/protocol/request.hpp"

namespace hexapod::protocol {

// Decodes one console line (not starting with '{'). Keywords are case-insensitive;
// an empty line decodes to an error with an empty reason (nothing to answer).
// `commands` are the device's: each that names a verb (move, stop...) is decoded by
// what it takes (CommandInfo::arg); the console's own verbs (read, watch...) always are.
Decoded parse_text(std::string_view line, const std::vector<dev::CommandInfo>& commands);

// A console value: a JSON value (0.2, true, "abc", [1,2]), several numbers as an
// array ("0 0 1 0 0 0"), or else the bare word as a string. "nan" and "inf" are
// refused with INVALID_VALUE: the protocol carries finite numbers only.
dev::Result<Json> parse_text_value(std::string_view text);

// The reply as text lines joined by '\n', without the final '\n'.
std::string format_text_reply(const Request& request, const Reply& reply);
// One line, without the final '\n': "[watch 3] z = 0.200000 mm VALID 1765000000.123".
std::string format_text_event(const Event& event);
// A number by a printf-style format of the subset %.Nf, %.Ne, %.Ng (others: text_number).
std::string format_number(double value, std::string_view printf_format);
// A number for people when no format says how: at most 7 decimals, trailing zeros
// dropped, so that 29.999999999999996 (30 deg through radians) reads 30 and
// -1.8000000000000003 reads -1.8; 0.1 nm, 2 nrad and 0.1 us are below anything the
// hexapod resolves. (JSON replies keep every digit: they are for programs.)
std::string text_number(double value);
// A reading's format, no finer than its unit is worth to a person: a leg error in um
// (the encoders count 0.1 um) at 1 nm, not at the 1 pm of the device's default "%.6f".
std::string format_for_unit(const std::string& printf_format, const std::string& unit);
// A JSON value as compact JSON text with each floating-point number as text_number.
std::string text_json(const Json& value);
std::string text_json(const OrderedJson& value);

// Every verb a line may start with: the device commands' (in their order), then the
// console's own. What completion offers and what `help` lists.
std::vector<std::string> text_verbs(const std::vector<dev::CommandInfo>& commands);
// What `help` prints: the device commands' verbs with usage and description, then the console's.
std::string text_help(const std::vector<dev::CommandInfo>& commands);

}  // namespace hexapod::protocol
