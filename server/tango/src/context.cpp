// What the Tango front end's parts share (context.hpp).
#include "context.hpp"

#include "tango_types.hpp"

namespace hexapod::tango {

std::shared_ptr<dev::Device> Context::find(const std::string& name) const {
  for (const auto& d : registry.devices())
    if (lower(d->name()) == lower(name)) return d;
  return nullptr;
}

void Context::shut_down() {
  events.stop();
  if (on_shutdown_) std::call_once(shutdown_once_, on_shutdown_);
}

}  // namespace hexapod::tango
