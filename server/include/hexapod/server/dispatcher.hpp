#pragma once
// Turns a decoded Request into Registry and Device calls and a Reply. Handles the
// ops that talk to devices: read, write, command, info, list, state, status,
// select, plus ping and help. Subscriptions and stats belong to the session.
#include "hexapod/devices/registry.hpp"
#include "hexapod/protocol/request.hpp"

namespace hexapod::server {

class Dispatcher {
 public:
  explicit Dispatcher(const dev::Registry& registry) : registry_(registry) {}

  // May block for as long as the device call does: call it off the io thread.
  // Never throws: a device that throws gives an INTERNAL error reply.
  protocol::Reply dispatch(const protocol::Request& request) const;

 private:
  protocol::Reply dispatch_unguarded(const protocol::Request& request) const;
  const dev::Registry& registry_;
};

// Seconds since the Unix epoch, from the system clock.
double wall_time();

}  // namespace hexapod::server
