// The admin device's commands, wrapped (admin_commands.hpp).
#include "admin_commands.hpp"

#include <string>
#include <vector>

#include <tango.h>
#include <dserverclass.h>

#include "tango_types.hpp"

namespace hexapod::tango {

namespace {

// The admin device's LockDevice, UnLockDevice and ReLockDevices, wrapped: a Tango lock
// is refused while a JSON client holds the device, and a Tango lock holds the JSON port's.
class LockCommand : public Tango::Command {
 public:
  enum class Kind { Lock, Unlock, Relock };
  LockCommand(Tango::Command* original, Kind kind, Context& context)
      : Tango::Command(original->get_name().c_str(), original->get_in_type(), original->get_out_type(),
                       original->get_in_type_desc().c_str(), original->get_out_type_desc().c_str(),
                       original->get_disp_level()),
        original_(original),
        kind_(kind),
        context_(context) {}
  ~LockCommand() override { delete original_; }

  bool is_allowed(Tango::DeviceImpl* d, const CORBA::Any& in) override { return original_->is_allowed(d, in); }

  CORBA::Any* execute(Tango::DeviceImpl* d, const CORBA::Any& in) override {
    const std::vector<std::string> names = device_names(in);
    if (kind_ == Kind::Lock) {
      for (const auto& name : names) {
        const auto device = context_.find(name);
        if (!device) continue;
        if (auto refusal = context_.lock_mirror.tango_lock_refusal(device->name())) throw_error(*refusal, "LockDevice");
      }
    }
    CORBA::Any* out = original_->execute(d, in);
    for (const auto& name : names) sync(name);
    return out;
  }

 private:
  // The devices the command names: ReLockDevices takes a list of names, LockDevice and
  // UnLockDevice a number (validity, or "force") and a name.
  std::vector<std::string> device_names(const CORBA::Any& in) {
    std::vector<std::string> names;
    if (kind_ == Kind::Relock) {
      const Tango::DevVarStringArray* list = nullptr;
      extract(in, list);
      for (CORBA::ULong i = 0; i < list->length(); ++i) names.emplace_back((*list)[i].in());
    } else {
      const Tango::DevVarLongStringArray* list = nullptr;
      extract(in, list);
      for (CORBA::ULong i = 0; i < list->svalue.length(); ++i) names.emplace_back(list->svalue[i].in());
    }
    return names;
  }

  // Mirrors Tango's lock of `name` (just changed, on this thread) into the JSON port's.
  void sync(const std::string& name) {
    const auto device = context_.find(name);
    if (!device) return;
    Tango::DeviceImpl* impl = nullptr;
    try {
      impl = Tango::Util::instance()->get_device_by_name(device->name());
    } catch (const Tango::DevFailed&) {
      return;
    }
    context_.lock_mirror.sync(device->name(), *impl);
  }

  Tango::Command* original_;
  Kind kind_;
  Context& context_;
};

// The admin device's ZmqEventSubscriptionChange, wrapped, for a server without a database.
// A client (cppTango 9.3 and later, so PyTango and Taurus) subscribes to the server's
// heartbeat under the channel name this command returns, fqdn prefix + admin device name
// ("tango://host:port/dserver/hexapodd/nodb"), and takes the channel for dead when no
// heartbeat comes for 10 s. cppTango 9.3.4 publishes the heartbeat of a database-less
// server as ".../dserver/hexapodd/nodb#dbase=no.heartbeat" (ZmqEventSupplier) but returns
// the channel name without "#dbase=no": the client's ZMQ filter never matches, and 12 s
// after a subscription it reports API_EventTimeout and its events stop. The channel name
// returned here is the one the heartbeat is published under.
class EventSubscriptionCommand : public Tango::Command {
 public:
  explicit EventSubscriptionCommand(Tango::Command* original)
      : Tango::Command(original->get_name().c_str(), original->get_in_type(), original->get_out_type(),
                       original->get_in_type_desc().c_str(), original->get_out_type_desc().c_str(),
                       original->get_disp_level()),
        original_(original) {}
  ~EventSubscriptionCommand() override { delete original_; }

  bool is_allowed(Tango::DeviceImpl* d, const CORBA::Any& in) override { return original_->is_allowed(d, in); }

  CORBA::Any* execute(Tango::DeviceImpl* d, const CORBA::Any& in) override {
    CORBA::Any* out = original_->execute(d, in);
    const Tango::DevVarStringArray* request = nullptr;
    const Tango::DevVarLongStringArray* reply = nullptr;
    // A subscription: {device, attribute, "subscribe", event, ...} -> {[lib version, ...],
    // [endpoints ..., event topic, channel name]} (the last two since 9.3).
    if (!(in >>= request) || request->length() < 4 || lower((*request)[2].in()) != "subscribe") return out;
    if (!(*out >>= reply) || reply->lvalue.length() == 0 || reply->lvalue[0] < 930 || reply->svalue.length() < 2)
      return out;
    const std::string channel = reply->svalue[reply->svalue.length() - 1].in();
    if (channel.find('#') != std::string::npos) return out;
    auto* patched = new Tango::DevVarLongStringArray(*reply);
    patched->svalue[patched->svalue.length() - 1] = Tango::string_dup((channel + MODIFIER_DBASE_NO).c_str());
    delete out;
    return insert(patched);
  }

 private:
  Tango::Command* original_;
};

}  // namespace

void wrap_admin_commands(Context& context) {
  auto& admin_commands = Tango::DServerClass::instance()->get_command_list();
  for (auto& command : admin_commands) {
    const std::string name = command->get_lower_name();
    if (name == "lockdevice") command = new LockCommand(command, LockCommand::Kind::Lock, context);
    else if (name == "unlockdevice") command = new LockCommand(command, LockCommand::Kind::Unlock, context);
    else if (name == "relockdevices") command = new LockCommand(command, LockCommand::Kind::Relock, context);
    else if (name == "zmqeventsubscriptionchange" && context.options.nodb())
      command = new EventSubscriptionCommand(command);
  }
}

}  // namespace hexapod::tango
