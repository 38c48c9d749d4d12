#pragma once
// The Tango-style device model the server talks to: a named device with a state,
// a status text, attributes (read, write, configuration), commands and properties.
// Values cross this boundary as JSON in the protocol's units (mm, degrees).
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hexapod/devices/error.hpp"

namespace hexapod::dev {

using Json = nlohmann::json;

enum class DevState { ON, OFF, MOVING, STANDBY, FAULT, ALARM, INIT, DISABLE, UNKNOWN };
const char* to_string(DevState state);

// Now, in s since the Unix epoch: the time readings and records carry.
double wall_clock_now();

enum class Quality { VALID, INVALID, ALARM, WARNING, CHANGING };
const char* to_string(Quality quality);

// The configuration of an attribute, as Tango's AttributeInfo.
struct AttributeInfo {
  std::string name;                  // "z"
  std::string type;                  // "double", "double[6]", "bool", "string", "state"
  bool writable = false;
  std::string unit;                  // "mm", "deg", "" ...
  std::string format;                // printf-style, "%.6f"
  std::string description;
  std::optional<double> min_value;   // writable range (a hexapod axis: what is reachable from the set point)
  std::optional<double> max_value;
  std::optional<double> machine_min_value;  // a hexapod axis: the static machine range, whatever the pose
  std::optional<double> machine_max_value;
  std::optional<double> min_warning, max_warning;
  std::optional<double> min_alarm, max_alarm;
  std::optional<double> abs_change;  // the smallest change worth a change event (Tango's abs_change)
  bool persisted = false;            // its set value is kept across restarts (the properties file)
  Json to_json() const;
};

// What a command takes, typed, so that each front end maps it to its own form (the
// text console's NAME=VALUE pairs, Tango's DevVarDoubleArray...) without a table of its own.
enum class ArgType {
  Void,        // no argument
  AxisValues,  // {axis: value} or double[6] (mm, deg)
  Doubles,     // double[arg_count]
  Object,      // a JSON object, described by in_type
  // A name, and optionally axis values: "name" or {name, pose: {axis: value}} (mm, deg);
  // the text console's `verb NAME [AXIS=VALUE...]`.
  NameAndAxisValues,
};
const char* to_string(ArgType type);

// What a command returns, typed likewise.
enum class ResultType {
  Text,     // a sentence for people (a JSON string)
  Object,   // a JSON object, described by out_type
  Reasons,  // {reachable, reasons: [string]}: empty reasons, reachable
};
const char* to_string(ResultType type);

struct CommandInfo {
  std::string name{};      // "MoveTo"
  std::string in_type{};   // for people: "{axis: value...}", "void"
  std::string out_type{};  // for people
  std::string description{};
  bool moves = false;      // starts motion or changes configuration (operator-only)
  bool stops = false;      // stops motion: any operator may, even while another holds the lock
  bool recovers = false;   // Init, Reset: brings the device back (plans no motion, never waits)
  ArgType arg = ArgType::Void;
  int arg_count = 0;       // ArgType::Doubles: how many
  ResultType result = ResultType::Text;
  std::string verb{};      // the text console's verb ("move"); empty: only as `cmd NAME`
  Json to_json() const;
  // From to_json's form (what a client reads in `info`); fields it lacks keep their defaults.
  static CommandInfo from_json(const Json& j);
};

struct AttributeReading {
  Json value;              // number, array, bool or string
  Json w_value;            // set value (null when not writable)
  Quality quality = Quality::VALID;
  double time = 0;         // s since the Unix epoch, when the value was measured
  Json to_json() const;    // {"value":..,"w_value":..,"quality":"VALID","time":..}
};

class Device {
 public:
  virtual ~Device() = default;

  virtual const std::string& name() const = 0;  // "sim/hexapod/m3"
  virtual DevState state() const = 0;
  virtual std::string status() const = 0;

  virtual std::vector<AttributeInfo> attribute_infos() const = 0;
  virtual std::vector<CommandInfo> command_infos() const = 0;

  virtual Result<AttributeReading> read(const std::string& attribute) = 0;
  // The same read, answered at once on the caller's thread when the device can tell
  // without waiting: nothing when it cannot (its lock is held by a command, the value
  // needs a drive that may be slow to answer), and the caller then asks read() where
  // waiting is allowed (a device lane). An io thread calls it for every JSON read, so a
  // device that answers must never block here: no lock it waits for, no drive call.
  // The default never answers, and every read runs on the device's lane.
  virtual std::optional<Result<AttributeReading>> read_at_once(const std::string& attribute) {
    (void)attribute;
    return std::nullopt;
  }
  virtual Status write(const std::string& attribute, const Json& value) = 0;
  // `argument` is null for commands without input.
  virtual Result<Json> command(const std::string& command, const Json& argument) = 0;

  // The stop fence: a move sent before a Stop never begins after it, however long it
  // waited for its turn. The server counts each Stop and Abort in as it arrives
  // (stop_sent(), before it runs) and reads stops_sent() as any other request arrives;
  // command_fenced() and write_fenced() take that count, and refuse what would start
  // motion once a Stop or Abort was sent after it. command() and write() are the same
  // calls fenced at the moment they are made. Cheap and non-blocking (an io thread calls
  // them); a device without a fence has these defaults.
  virtual void stop_sent() {}
  virtual std::uint64_t stops_sent() const { return 0; }
  virtual Result<Json> command_fenced(const std::string& name, const Json& argument, std::uint64_t stops_when_sent) {
    (void)stops_when_sent;
    return command(name, argument);
  }
  virtual Status write_fenced(const std::string& attribute, const Json& value, std::uint64_t stops_when_sent) {
    (void)stops_when_sent;
    return write(attribute, value);
  }

  // Called (from any thread) whenever new readings exist: after each state
  // estimate, each state change. Cheap; the listener must not block. One listener
  // per device; setting a new one replaces the old, an empty function removes it.
  // HexapodDevice calls it with no lock held (it may call back into the device), and
  // once this returns the old listener is not running and is not called again.
  virtual void set_update_listener(std::function<void()> listener) = 0;
  // Another listener, for a front end other than the server's event hub (Tango): called
  // like the update listener and never replaced by it; it must not block either. False
  // when the device offers none (the front end then polls).
  virtual bool add_update_observer(std::function<void()> observer) {
    (void)observer;
    return false;
  }
};

}  // namespace hexapod::dev
