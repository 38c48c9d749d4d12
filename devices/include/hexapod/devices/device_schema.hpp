#pragma once
// One declaration per attribute and per command of a device: its configuration (what
// `info` shows and what every front end derives ranges, units, roles and refusals
// from) together with how it is read, written or run. Adding a read-only attribute is
// one row; a writable one is one row with its write function.
#include <deque>
#include <functional>
#include <string>
#include <vector>

#include "hexapod/devices/device.hpp"

namespace hexapod::dev {

struct AttributeSpec {
  AttributeInfo info;                                 // info.writable follows `write`
  std::function<AttributeReading()> read;             // called with the device's lock held
  std::function<Status(const Json& value)> write;     // called without it; empty: read-only
  // Kept across restarts under this key of the properties file (empty: not kept). The
  // file holds the set value (the value of a read-only one); `restore` takes it back
  // at start-up, with the lock held, checked as a write is but moving nothing and
  // saving nothing.
  std::string persisted_as{};
  std::function<Status(const Json& saved)> restore{};
  // `read` asks nothing but the device's memory (no drive call, nothing it may wait
  // for besides the device's lock): the device may answer it on an io thread at once
  // (Device::read_at_once). A row that asks the drive (its description) stays false.
  bool at_once = false;

  AttributeSpec& answers_at_once() {
    at_once = true;
    return *this;
  }

  AttributeSpec& persist(std::string key, std::function<Status(const Json&)> restore_saved) {
    persisted_as = std::move(key);
    restore = std::move(restore_saved);
    info.persisted = true;
    return *this;
  }
};

struct CommandSpec {
  CommandInfo info;
  std::function<Result<Json>(const Json& argument)> run;  // called with the device's lock held
};

class DeviceSchema {
 public:
  // Rows keep their place: a returned reference stays valid as rows are added.
  AttributeSpec& add_attribute(AttributeInfo info, std::function<AttributeReading()> read,
                               std::function<Status(const Json&)> write = {});
  CommandSpec& add_command(CommandInfo info, std::function<Result<Json>(const Json&)> run);

  const AttributeSpec* attribute(const std::string& name) const;  // nullptr: no such attribute
  const CommandSpec* command(const std::string& name) const;      // nullptr: no such command

  const std::deque<AttributeSpec>& attributes() const { return attributes_; }
  std::vector<AttributeInfo> attribute_infos() const;
  std::vector<CommandInfo> command_infos() const;
  std::string command_names() const;  // "Init On Off ...", in declaration order

 private:
  std::deque<AttributeSpec> attributes_;
  std::deque<CommandSpec> commands_;
};

}  // namespace hexapod::dev
