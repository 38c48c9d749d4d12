#pragma once
// The admin device's (DServer's) commands that hexapodd wraps: its lock commands share
// the JSON port's lock (LockMirror), and without a database its event subscriptions name
// the heartbeat channel as cppTango publishes it (EventSubscriptionCommand).
#include "context.hpp"

namespace hexapod::tango {

// Replaces LockDevice, UnLockDevice, ReLockDevices (and, without a database,
// ZmqEventSubscriptionChange) in the admin class's command list by wrappers that call
// the original. After Tango's server_init (the admin class exists then).
void wrap_admin_commands(Context& context);

}  // namespace hexapod::tango
