// The Tango device class and the class factory (tango_class.hpp).
#include "tango_class.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <vector>

#include "command_adapter.hpp"
#include "tango_device.hpp"
#include "tango_types.hpp"

namespace hexapod::tango {

HexapodTangoClass::HexapodTangoClass(std::string& name, Context& context)
    : Tango::DeviceClass(name), context_(context) {
  set_type(name.c_str());
}

void HexapodTangoClass::command_factory() {
  const auto& devices = context_.registry.devices();
  if (devices.empty()) return;
  for (const dev::CommandInfo& info : devices.front()->command_infos()) {
    if (is_tango_own(info.name)) continue;  // State and Status: Tango's own
    auto* command = new SchemaCommand(info, context_);
    // Init is the device's Init, in place of Tango's (delete_device + init_device).
    const auto same = std::find_if(command_list.begin(), command_list.end(),
                                   [&](Tango::Command* c) { return c->get_lower_name() == lower(info.name); });
    if (same != command_list.end()) {
      delete *same;
      *same = command;
    } else {
      command_list.push_back(command);
    }
  }
}

void HexapodTangoClass::device_factory(const Tango::DevVarStringArray* names) {
  std::vector<std::string> served;
  for (CORBA::ULong i = 0; i < names->length(); ++i) {
    const std::string name = (*names)[i].in();
    auto device = context_.find(name);
    if (!device) {
      spdlog::error("tango: {} is registered for class {} but the daemon has no such device: not served", name,
                    get_name());
      continue;
    }
    auto* impl = new HexapodTangoDevice(this, name, device, context_);
    device_list.push_back(impl);
    if (Tango::Util::_UseDb && !Tango::Util::_FileDb) export_device(impl);
    else export_device(impl, impl->get_name().c_str());
    context_.events.add(impl);
    served.push_back(lower(device->name()));
  }
  for (const auto& d : context_.registry.devices())
    if (std::find(served.begin(), served.end(), lower(d->name())) == served.end())
      spdlog::warn("tango: {} is not served over Tango: register it (tango_admin --add-server hexapodd/{} {} {})",
                   d->name(), context_.options.instance, get_name(), d->name());
}

namespace {

// The one process-wide pointer of the front end, forced by DServer::class_factory's
// signature: set and cleared by ClassRegistration alone, read by class_factory alone.
std::atomic<Context*> registered_context{nullptr};

}  // namespace

ClassRegistration::ClassRegistration(Context& context) {
  Context* none = nullptr;
  registered_ = registered_context.compare_exchange_strong(none, &context);
}

ClassRegistration::~ClassRegistration() {
  if (registered_) registered_context.store(nullptr);
}

}  // namespace hexapod::tango

// The class factory every Tango server defines: the one class, generated from the
// registered front end's context.
void Tango::DServer::class_factory() {
  hexapod::tango::Context* context = hexapod::tango::registered_context.load();
  if (!context) {
    spdlog::error("tango: class factory called with no front end registered: no class served");
    return;
  }
  std::string name = context->options.class_name;
  add_class(new hexapod::tango::HexapodTangoClass(name, *context));
}
