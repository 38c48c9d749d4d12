#pragma once
// What the Tango class, its devices, the commands and the event thread share: one per
// FrontEnd, owned by it (FrontEnd::Impl) and handed to each by reference. Nothing here
// is process-wide (tango_class.hpp says where cppTango forces that).
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "event_pusher.hpp"
#include "hexapod/devices/registry.hpp"
#include "hexapod/tango/options.hpp"
#include "lock_mirror.hpp"

namespace hexapod::tango {

struct Context {
  Context(const Options& options, const dev::Registry& registry, server::DeviceLocks& locks,
          std::function<void()> on_shutdown)
      : options(options), registry(registry), lock_mirror(locks), on_shutdown_(std::move(on_shutdown)) {}

  const Options options;
  const dev::Registry& registry;
  LockMirror lock_mirror;
  EventPusher events{lock_mirror};

  // The registry's device of this name (case-insensitive, as Tango's names are), or null.
  std::shared_ptr<dev::Device> find(const std::string& name) const;
  // Tango's shutdown path (a signal, Kill) or the end of its server loop: the event
  // thread ends, then on_shutdown runs (once: motion stops before the ORB does).
  void shut_down();

 private:
  std::function<void()> on_shutdown_;
  std::once_flag shutdown_once_;
};

}  // namespace hexapod::tango
