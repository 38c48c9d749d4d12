#include "hexapod/devices/drive_spec.hpp"

#include <charconv>

#include "hexapod/devices/galil_drive.hpp"
#include "hexapod/devices/sim_drive.hpp"

namespace hexapod::dev {

Result<DriveSpec> parse_drive_option(const std::string& text, DriveSpec base) {
  if (text == "sim") {
    base.type = "sim";
    return base;
  }
  const std::string prefix = "galil:";
  if (text.rfind(prefix, 0) == 0) {
    const std::string rest = text.substr(prefix.size());
    const auto colon = rest.rfind(':');
    const std::string host = colon == std::string::npos ? rest : rest.substr(0, colon);
    unsigned port = 23;
    if (colon != std::string::npos) {
      const std::string p = rest.substr(colon + 1);
      const auto [end, ec] = std::from_chars(p.data(), p.data() + p.size(), port);
      if (ec != std::errc() || end != p.data() + p.size() || port == 0 || port > 65535)
        return Error{reason::kInvalidValue, "the port in '" + text + "' must be 1 to 65535"};
    }
    if (host.empty()) return Error{reason::kInvalidValue, "'" + text + "' names no host: use galil:HOST:PORT"};
    base.type = "galil";
    base.galil.host = host;
    base.galil.port = static_cast<std::uint16_t>(port);
    return base;
  }
  return Error{reason::kInvalidValue, "unknown drive '" + text + "': use 'sim' or 'galil:HOST:PORT'"};
}

Result<std::unique_ptr<Drive>> make_drive(const DriveSpec& spec, const config::HexapodConfig& config) {
  if (spec.type == "sim") return std::unique_ptr<Drive>(std::make_unique<SimDrive>(config, spec.sim));
  if (spec.type == "galil") return std::unique_ptr<Drive>(std::make_unique<GalilDrive>(config, spec.galil));
  return Error{reason::kInvalidValue, "unknown drive type '" + spec.type + "'"};
}

}  // namespace hexapod::dev
