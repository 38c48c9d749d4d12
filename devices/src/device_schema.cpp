#include "hexapod/devices/device_schema.hpp"

namespace hexapod::dev {

AttributeSpec& DeviceSchema::add_attribute(AttributeInfo info, std::function<AttributeReading()> read,
                                           std::function<Status(const Json&)> write) {
  info.writable = static_cast<bool>(write);
  attributes_.push_back(AttributeSpec{std::move(info), std::move(read), std::move(write)});
  return attributes_.back();
}

CommandSpec& DeviceSchema::add_command(CommandInfo info, std::function<Result<Json>(const Json&)> run) {
  commands_.push_back(CommandSpec{std::move(info), std::move(run)});
  return commands_.back();
}

const AttributeSpec* DeviceSchema::attribute(const std::string& name) const {
  for (const auto& a : attributes_)
    if (a.info.name == name) return &a;
  return nullptr;
}

const CommandSpec* DeviceSchema::command(const std::string& name) const {
  for (const auto& c : commands_)
    if (c.info.name == name) return &c;
  return nullptr;
}

std::vector<AttributeInfo> DeviceSchema::attribute_infos() const {
  std::vector<AttributeInfo> out;
  out.reserve(attributes_.size());
  for (const auto& a : attributes_) out.push_back(a.info);
  return out;
}

std::vector<CommandInfo> DeviceSchema::command_infos() const {
  std::vector<CommandInfo> out;
  out.reserve(commands_.size());
  for (const auto& c : commands_) out.push_back(c.info);
  return out;
}

std::string DeviceSchema::command_names() const {
  std::string out;
  for (const auto& c : commands_) out += (out.empty() ? "" : " ") + c.info.name;
  return out;
}

}  // namespace hexapod::dev
