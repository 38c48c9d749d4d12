#include "daemon_config.hpp"

#include <arpa/inet.h>
#include <fmt/format.h>

#include <fstream>
#include <sstream>

#include "hexapod/config/json_fields.hpp"

namespace hexapod::daemon {

namespace {

using config::FieldError;
using config::Fields;
using nlohmann::json;

std::optional<json> read_json(const std::filesystem::path& file, std::string& error) {
  std::ifstream in(file);
  if (!in) {
    error = "cannot open " + file.string();
    return std::nullopt;
  }
  std::stringstream text;
  text << in.rdbuf();
  json j = json::parse(text.str(), nullptr, false);
  if (j.is_discarded()) {
    error = file.string() + ": not valid JSON (truncated or malformed)";
    return std::nullopt;
  }
  return j;
}

// "access": {"rules": [{"network": "10.2.0.0/16", "role": "observer"}, ...],
//            "tokens_file": "tokens" (relative to the configuration file), "max_failed_logins": 5}
void parse_access(const Fields& f, server::ServerOptions& s, const std::filesystem::path& file) {
  f.only({"rules", "tokens_file", "max_failed_logins"});
  if (f.has("rules")) {
    const auto& list = f.raw("rules");
    if (!list.is_array()) f.fail("rules", "must be an array of {\"network\": \"10.0.0.0/24\", \"role\": \"operator\"}");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Fields rule(list[i], f.path("rules") + "[" + std::to_string(i) + "]");
      rule.only({"network", "role"});
      server::AccessRule r;
      r.network = rule.string("network");
      const std::string role = rule.string("role");
      const auto parsed = server::role_from_string(role);
      if (!parsed) rule.fail("role", "must be \"none\", \"observer\" or \"operator\", got \"" + role + "\"");
      r.role = *parsed;
      s.access.rules.push_back(r);
    }
  }
  if (f.has("tokens_file")) {
    std::filesystem::path tokens = f.string("tokens_file");
    if (tokens.is_relative()) tokens = file.parent_path() / tokens;
    s.access.tokens_file = tokens.string();
  }
  s.max_failed_logins = static_cast<int>(f.integer_or("max_failed_logins", s.max_failed_logins, 1, 1000));
}

void parse_server(const Fields& f, server::ServerOptions& s, const std::filesystem::path& file) {
  f.only({"bind", "port", "max_line_length", "max_queued_events", "idle_timeout_s", "max_sessions",
          "max_sessions_per_address", "reserved_sessions", "io_threads",
          "device_threads", "access", "socket_send_buffer", "max_queued_reply_bytes", "max_subscriptions_per_session",
          "tango", "http"});
  if (auto access = f.optional_object("access")) parse_access(*access, s, file);
  s.bind_address = f.string_or("bind", s.bind_address);
  s.port = static_cast<std::uint16_t>(f.integer_or("port", s.port, 0, 65535));
  s.max_line_length = static_cast<std::size_t>(f.integer_or("max_line_length", static_cast<long>(s.max_line_length), 64, 1 << 24));
  s.max_queued_events = static_cast<std::size_t>(f.integer_or("max_queued_events", static_cast<long>(s.max_queued_events), 1, 1 << 20));
  s.idle_timeout = f.number_or("idle_timeout_s", s.idle_timeout);
  if (s.idle_timeout < 0) f.fail("idle_timeout_s", "must be >= 0 (0: never)");
  s.max_sessions = static_cast<std::size_t>(f.integer_or("max_sessions", static_cast<long>(s.max_sessions), 1, 100000));
  // One address may not take every slot, and a few slots beyond them serve Stop only.
  s.max_sessions_per_address = static_cast<std::size_t>(
      f.integer_or("max_sessions_per_address", static_cast<long>(s.max_sessions_per_address), 1, 100000));
  s.reserved_sessions = static_cast<std::size_t>(
      f.integer_or("reserved_sessions", static_cast<long>(s.reserved_sessions), 0, 1000));
  s.io_threads = static_cast<int>(f.integer_or("io_threads", s.io_threads, 1, 64));
  s.device_threads = static_cast<int>(f.integer_or("device_threads", s.device_threads, 1, 64));
  // What one client that stops reading may hold: the kernel's send buffer, then the queues.
  s.socket_send_buffer = static_cast<int>(f.integer_or("socket_send_buffer", s.socket_send_buffer, 0, 1 << 26));
  s.max_queued_reply_bytes = static_cast<std::size_t>(
      f.integer_or("max_queued_reply_bytes", static_cast<long>(s.max_queued_reply_bytes), 4096, 1L << 30));
  s.max_subscriptions_per_session = static_cast<std::size_t>(
      f.integer_or("max_subscriptions_per_session", static_cast<long>(s.max_subscriptions_per_session), 1, 100000));
}

// server.tango: {"port": P} (no database) or {"instance": NAME} (hexapodd/NAME in the
// database of TANGO_HOST), "address" (an IPv4 literal), "class".
void parse_tango(const Fields& f, tango::Options& t) {
  f.only({"port", "instance", "address", "class", "event_period_s", "slow_event_period_s"});
  t.port = static_cast<int>(f.integer_or("port", t.port, 1, 65535));
  t.instance = f.string_or("instance", t.instance);
  t.address = f.string_or("address", t.address);
  in_addr probe{};
  if (inet_pton(AF_INET, t.address.c_str(), &probe) != 1)
    f.fail("address", "must be an IPv4 literal (omniORB and Tango's ZMQ sockets bind to it), got \"" + t.address + "\"");
  t.class_name = f.string_or("class", t.class_name);
  t.event_period_s = f.number_or("event_period_s", t.event_period_s);
  if (!(t.event_period_s >= 0 && t.event_period_s <= 60)) f.fail("event_period_s", "must be in [0, 60]");
  t.slow_event_period_s = f.number_or("slow_event_period_s", t.slow_event_period_s);
  if (!(t.slow_event_period_s >= 0 && t.slow_event_period_s <= 60)) f.fail("slow_event_period_s", "must be in [0, 60]");
}

// server.http: the panel's port (docs/panel.md), on when the section is there:
// {"port": 8025 (0: any free port), "bind": "127.0.0.1", "hosts": ["panel-name", ...], "max_connections": 64}.
void parse_http(const Fields& f, server::HttpOptions& h) {
  f.only({"port", "bind", "hosts", "max_connections"});
  h.enabled = true;
  h.port = static_cast<std::uint16_t>(f.integer_or("port", h.port, 0, 65535));
  h.bind_address = f.string_or("bind", h.bind_address);
  if (f.has("hosts")) {
    const auto& list = f.raw("hosts");
    if (!list.is_array()) f.fail("hosts", "must be an array of host names, e.g. [\"hexapod-m3.beamline\"]");
    for (const auto& name : list) {
      if (!name.is_string() || name.get<std::string>().empty()) f.fail("hosts", "must be an array of non-empty host names");
      h.hosts.push_back(name.get<std::string>());
    }
  }
  h.max_connections = static_cast<std::size_t>(f.integer_or("max_connections", static_cast<long>(h.max_connections), 1, 10000));
}

void parse_drive(const Fields& f, dev::DriveSpec& d) {
  f.only({"type", "time_scale", "start_homed", "seed", "start_pose_mm_deg", "host", "port", "command_timeout_s",
          "record_period_s", "udp_port", "claim_stale_s"});
  d.type = f.string_or("type", d.type);
  if (d.type != "sim" && d.type != "galil") f.fail("type", "must be \"sim\" or \"galil\", got \"" + d.type + "\"");
  d.sim.time_scale = f.number_or("time_scale", d.sim.time_scale);
  if (!(d.sim.time_scale > 0 && d.sim.time_scale <= 1000)) f.fail("time_scale", "must be in (0, 1000]");
  d.sim.start_homed = f.boolean_or("start_homed", d.sim.start_homed);
  d.sim.seed = static_cast<std::uint64_t>(f.integer_or("seed", static_cast<long>(d.sim.seed), 0, 1L << 62));
  if (f.has("start_pose_mm_deg")) d.sim.start_pose_mm_deg = f.numbers<6>("start_pose_mm_deg");
  d.galil.host = f.string_or("host", d.galil.host);
  d.galil.port = static_cast<std::uint16_t>(f.integer_or("port", d.galil.port, 1, 65535));
  d.galil.command_timeout_s = f.number_or("command_timeout_s", d.galil.command_timeout_s);
  if (!(d.galil.command_timeout_s > 0)) f.fail("command_timeout_s", "must be > 0");
  d.galil.record_period_s = f.number_or("record_period_s", d.galil.record_period_s);
  if (!(d.galil.record_period_s >= 0.002)) f.fail("record_period_s", "must be >= 0.002 (the DR minimum)");
  d.galil.udp_port = static_cast<std::uint16_t>(f.integer_or("udp_port", d.galil.udp_port, 0, 65535));
  // At least twice the slowest heartbeat (one per read(), 1 s at the lowest estimate rate).
  d.galil.claim_stale_s = f.number_or("claim_stale_s", d.galil.claim_stale_s);
  if (!(d.galil.claim_stale_s >= 2 && d.galil.claim_stale_s <= 3600))
    f.fail("claim_stale_s",
           fmt::format("must be in [2, 3600] s (a claim's heartbeat comes at least every second), got {}",
                       d.galil.claim_stale_s));
}

// "soleil/m3/hexapod" -> "soleil_m3_hexapod": the device's name for its state files.
std::string device_file_base(const std::string& device) {
  std::string name = device;
  for (char& c : name)
    if (c == '/') c = '_';
  return name;
}

std::string default_properties_name(const std::string& device) { return device_file_base(device) + ".properties.json"; }

// Beside the properties file, state of this daemon like it: the Galil record stream's
// last local UDP port.
void set_state_files(DeviceConfig& d) {
  d.drive.galil.udp_port_file =
      (d.options.properties_file.parent_path() / (device_file_base(d.options.name) + ".galil-udp-port")).string();
}

void parse_device(const Fields& f, DeviceConfig& d, const std::filesystem::path& state_dir) {
  d.options.name = f.string_or("name", d.options.name);
  const auto slash = std::count(d.options.name.begin(), d.options.name.end(), '/');
  if (slash != 2 || d.options.name.front() == '/' || d.options.name.back() == '/' ||
      d.options.name.find("//") != std::string::npos)
    f.fail("name", "must be domain/family/member, got \"" + d.options.name + "\"");
  d.options.estimate_rate_hz = f.number_or("estimate_rate_hz", d.options.estimate_rate_hz);
  if (!(d.options.estimate_rate_hz >= 1 && d.options.estimate_rate_hz <= 10000))
    f.fail("estimate_rate_hz", "must be between 1 and 10000 Hz");
  d.options.max_correction_tries = static_cast<int>(f.integer_or("max_correction_tries", d.options.max_correction_tries, 1, 100));
  d.options.settle_timeout_s = f.number_or("settle_timeout_s", d.options.settle_timeout_s);
  if (!(d.options.settle_timeout_s > 0)) f.fail("settle_timeout_s", "must be > 0");
  d.options.recorder_seconds = f.number_or("recorder_seconds", d.options.recorder_seconds);
  if (!(d.options.recorder_seconds > 0 && d.options.recorder_seconds * d.options.estimate_rate_hz <= 1e7))
    f.fail("recorder_seconds", "must be > 0 and hold at most 10 million estimates (recorder_seconds x estimate_rate_hz)");
  d.options.properties_file = f.has("properties_file") ? std::filesystem::path(f.string("properties_file"))
                                                       : state_dir / default_properties_name(d.options.name);
  set_state_files(d);
}

DaemonConfig parse(const json& root_json, const std::filesystem::path& file, const std::filesystem::path& state_dir) {
  const Fields root(root_json, "");
  DaemonConfig out;
  if (root.has("server")) {
    parse_server(root.object("server"), out.server, file);
    if (auto tango = root.object("server").optional_object("tango")) parse_tango(*tango, out.tango);
    if (auto http = root.object("server").optional_object("http")) parse_http(*http, out.server.http);
  }

  if (root.has("devices")) {
    root.only({"description", "server", "devices"});
    const auto& list = root.raw("devices");
    if (!list.is_array() || list.empty()) root.fail("devices", "must be a non-empty array of devices");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Fields entry(list[i], "devices[" + std::to_string(i) + "]");
      entry.only({"name", "hexapod", "drive", "estimate_rate_hz", "properties_file", "max_correction_tries",
                  "settle_timeout_s", "recorder_seconds"});
      DeviceConfig d;
      std::filesystem::path hexapod_file = entry.string("hexapod");
      if (hexapod_file.is_relative()) hexapod_file = file.parent_path() / hexapod_file;
      auto loaded = config::load_hexapod_config(hexapod_file);
      if (!loaded.ok()) entry.fail("hexapod", loaded.error);
      d.hexapod = *loaded.config;
      parse_device(entry, d, state_dir);
      if (auto drive = entry.optional_object("drive")) parse_drive(*drive, d.drive);
      for (const auto& other : out.devices)
        if (other.options.name == d.options.name) entry.fail("name", "two devices are named " + d.options.name);
      out.devices.push_back(std::move(d));
    }
    return out;
  }

  // A hexapod file, possibly with the daemon's sections.
  auto loaded = config::parse_hexapod_config(root_json);
  if (!loaded.ok()) throw FieldError(loaded.error);
  DeviceConfig d;
  d.hexapod = *loaded.config;
  if (auto device = root.optional_object("device")) {
    device->only({"name", "estimate_rate_hz", "properties_file", "max_correction_tries", "settle_timeout_s",
                  "recorder_seconds"});
    parse_device(*device, d, state_dir);
  } else {
    d.options.properties_file = state_dir / default_properties_name(d.options.name);
    set_state_files(d);
  }
  if (auto drive = root.optional_object("drive")) parse_drive(*drive, d.drive);
  out.devices.push_back(std::move(d));
  return out;
}

}  // namespace

DaemonConfigResult load_daemon_config(const std::filesystem::path& file, const std::filesystem::path& state_dir) {
  DaemonConfigResult result;
  auto j = read_json(file, result.error);
  if (!j) return result;
  try {
    result.config = parse(*j, file, state_dir);
  } catch (const FieldError& e) {
    result.error = file.string() + ": " + e.what();
  }
  return result;
}

}  // namespace hexapod::daemon
