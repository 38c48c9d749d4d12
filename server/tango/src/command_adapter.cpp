// The device model's commands as Tango commands (command_adapter.hpp).
#include "command_adapter.hpp"

#include <fmt/format.h>

#include "tango_device.hpp"
#include "tango_types.hpp"

namespace hexapod::tango {

using dev::Json;

namespace {

Tango::CmdArgType tango_in_type(const dev::CommandInfo& info) {
  switch (info.arg) {
    case dev::ArgType::Void: return Tango::DEV_VOID;
    case dev::ArgType::AxisValues:
    case dev::ArgType::Doubles: return Tango::DEVVAR_DOUBLEARRAY;
    case dev::ArgType::Object:
    case dev::ArgType::NameAndAxisValues: return Tango::DEV_STRING;
  }
  return Tango::DEV_VOID;
}

Tango::CmdArgType tango_out_type(const dev::CommandInfo& info) {
  return info.result == dev::ResultType::Reasons ? Tango::DEVVAR_STRINGARRAY : Tango::DEV_STRING;
}

std::string tango_out_desc(const dev::CommandInfo& info) {
  switch (info.result) {
    case dev::ResultType::Text: return "text";
    case dev::ResultType::Object: return "JSON " + info.out_type;
    case dev::ResultType::Reasons: return "why not, one reason each (empty: reachable)";
  }
  return info.out_type;
}

std::string tango_in_desc(const dev::CommandInfo& info) {
  if (info.arg == dev::ArgType::AxisValues) return "x, y, z (mm), theta, phi, psi (deg)";
  if (info.arg == dev::ArgType::Object || info.arg == dev::ArgType::NameAndAxisValues)
    return "JSON " + info.in_type + " (text that is not JSON: a string)";
  return info.in_type;
}

const char* text_of(const Json& value) {
  return value.is_string() ? value.get_ref<const std::string&>().c_str() : nullptr;
}

}  // namespace

SchemaCommand::SchemaCommand(const dev::CommandInfo& info, Context& context)
    : Tango::Command(info.name.c_str(), tango_in_type(info), tango_out_type(info), tango_in_desc(info).c_str(),
                     tango_out_desc(info).c_str(), Tango::OPERATOR),
      info_(info),
      context_(context) {}

CORBA::Any* SchemaCommand::execute(Tango::DeviceImpl* d, const CORBA::Any& in) {
  const auto& device = static_cast<HexapodTangoDevice*>(d)->device();
  const Json given = argument(in);
  // A JSON client's lock holds back what moves; Stop and Abort pass, questions too.
  if (info_.moves && !info_.stops)
    if (auto refusal = context_.lock_mirror.refusal(device->name(), "command " + info_.name))
      throw_error(*refusal, "SchemaCommand::execute");
  auto outcome = device->command(info_.name, given);
  if (!outcome) throw_error(outcome.error(), "SchemaCommand::execute");
  context_.events.notify();
  return result(outcome.value());
}

// The Tango argument as the device's JSON; a wrong count of numbers is refused
// (INVALID_VALUE, naming what it takes).
Json SchemaCommand::argument(const CORBA::Any& in) {
  Json argument;
  switch (info_.arg) {
    case dev::ArgType::Void: break;
    case dev::ArgType::AxisValues:
    case dev::ArgType::Doubles: {
      const Tango::DevVarDoubleArray* values = nullptr;
      extract(in, values);
      const std::size_t expected = info_.arg == dev::ArgType::AxisValues ? 6 : static_cast<std::size_t>(info_.arg_count);
      if (expected > 0 && values->length() != expected)
        throw_error({dev::reason::kInvalidValue,
                     fmt::format("{} takes {} numbers{}, got {}", info_.name, expected,
                                 info_.arg == dev::ArgType::AxisValues ? " (x, y, z mm, theta, phi, psi deg)" : "",
                                 values->length())},
                    "SchemaCommand::execute");
      argument = Json::array();
      for (CORBA::ULong i = 0; i < values->length(); ++i) argument.push_back((*values)[i]);
      break;
    }
    case dev::ArgType::Object:
    case dev::ArgType::NameAndAxisValues: {
      // JSON text; empty is no argument, and text that is not JSON is a string ("p1" or p1).
      const char* text = nullptr;
      extract(in, text);
      const std::string given = text ? text : "";
      if (!given.empty()) {
        argument = Json::parse(given, nullptr, false);
        if (argument.is_discarded()) argument = given;
      }
      break;
    }
  }
  return argument;
}

// The device's result in the command's Tango type.
CORBA::Any* SchemaCommand::result(const Json& value) {
  switch (info_.result) {
    case dev::ResultType::Text: {
      const char* text = text_of(value);
      return insert(static_cast<const char*>(text ? text : value.dump().c_str()));
    }
    case dev::ResultType::Object: return insert(static_cast<const char*>(value.dump().c_str()));
    case dev::ResultType::Reasons: {
      auto* reasons = new Tango::DevVarStringArray();
      const Json list = value.contains("reasons") && value["reasons"].is_array() ? value["reasons"] : Json::array();
      reasons->length(static_cast<CORBA::ULong>(list.size()));
      for (std::size_t i = 0; i < list.size(); ++i) {
        const char* text = text_of(list[i]);
        (*reasons)[static_cast<CORBA::ULong>(i)] = CORBA::string_dup(text ? text : list[i].dump().c_str());
      }
      return insert(reasons);
    }
  }
  return insert();
}

}  // namespace hexapod::tango
