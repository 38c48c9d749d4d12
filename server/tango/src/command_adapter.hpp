#pragma once
// A command of the device model as a Tango command, generated from its CommandInfo:
// DevVarDoubleArray of six for {axis: value}, DevVarDoubleArray for doubles, DevString
// (JSON) for an object; a DevString for text and objects (JSON), DevVarStringArray of
// reasons for CheckMove-like commands. Executed on the Tango device's device.
#include <tango.h>

#include "context.hpp"
#include "hexapod/devices/device.hpp"

namespace hexapod::tango {

class SchemaCommand : public Tango::Command {
 public:
  SchemaCommand(const dev::CommandInfo& info, Context& context);

  bool is_allowed(Tango::DeviceImpl*, const CORBA::Any&) override { return true; }
  CORBA::Any* execute(Tango::DeviceImpl* d, const CORBA::Any& in) override;

 private:
  dev::Json argument(const CORBA::Any& in);
  CORBA::Any* result(const dev::Json& value);

  dev::CommandInfo info_;
  Context& context_;
};

}  // namespace hexapod::tango
