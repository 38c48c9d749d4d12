#pragma once
// The refusal both decoders give to a request they cannot read.
#include <string>
#include <utility>

#include "hexapod/devices/error.hpp"

namespace hexapod::protocol {

inline dev::Error bad_request(std::string desc) { return dev::Error{dev::reason::kBadRequest, std::move(desc)}; }

}  // namespace hexapod::protocol
