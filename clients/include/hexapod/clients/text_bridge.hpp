#pragma once
// The console's side of the daemon's text console. A line a person types is
// decoded exactly as hexapodd decodes it (protocol::parse_text), travels as a JSON
// request (so that the reply's end is known and events stay apart), and the reply
// is printed exactly as hexapodd prints it (protocol::format_text_reply). The
// console and `telnet host port` thus take the same commands and print the same.
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "hexapod/clients/connection.hpp"
#include "hexapod/protocol/request.hpp"

namespace hexapod::clients {

// An attribute's unit and printf-style format, from the daemon's `info`.
struct AttributeDisplay {
  std::string unit;    // "mm"
  std::string format;  // "%.6f"
};
using AttributeDisplays = std::map<std::string, AttributeDisplay>;

// From an `info` reply ({"attributes":[{"name":..,"unit":..,"format":..},...]}).
AttributeDisplays displays_from_info(const Json& info_reply);

// The JSON request that carries `request` (no "id": Connection adds it).
Json request_to_json(const protocol::Request& request);

// The daemon's answer as the protocol's Reply, to format it as the daemon would.
protocol::Reply reply_from_json(const protocol::Request& request, const Result<Json>& answer,
                                const AttributeDisplays& displays);

// Text as hexapodd's console prints it for this request and reply, without the final '\n'.
std::string format_console_reply(const protocol::Request& request, const protocol::Reply& reply);

// An event line ({"event":"periodic","attr":"z",...}) as hexapodd's console prints it:
// "12:00:01.250 z = 0.100000 mm CHANGING".
std::string format_console_event(const Json& event, const AttributeDisplays& displays);

// A number of an event or reading, in the attribute's format ("%.6f" by default).
std::string format_attribute_value(const Json& value, const std::string& attr, const AttributeDisplays& displays);

}  // namespace hexapod::clients
