#pragma once
// decode_json's shortcut for the commonest requests (json_request_shortcut.cpp).
#include <optional>
#include <string_view>

#include "hexapod/protocol/request.hpp"

namespace hexapod::protocol {

// The decoded request when `line` is a flat request of the shapes the shortcut knows,
// exactly as the general decoder decodes it; nothing for every other line, which the
// general decoder then reads (errors included).
std::optional<Decoded> decode_json_shortcut(std::string_view line);

}  // namespace hexapod::protocol
