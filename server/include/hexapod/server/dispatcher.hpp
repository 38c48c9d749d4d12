#pragma once
// Turns a decoded Request into Registry and Device calls and a Reply. Answers the
// ops that talk to devices: read, write, command, info, list, state, status, plus
// ping and help. The session answers the ops of its own state (protocol::kOps says
// which runs where).
#include <cstdint>
#include <exception>
#include <optional>

#include "hexapod/devices/registry.hpp"
#include "hexapod/protocol/request.hpp"

namespace hexapod::server {

class Dispatcher {
 public:
  explicit Dispatcher(const dev::Registry& registry) : registry_(registry) {}

  // May block for as long as the device call does: call it off the io thread.
  // Never throws: a device that throws gives an INTERNAL error reply.
  protocol::Reply dispatch(const protocol::Request& request) const;

  // dispatch() without the exception guard, for a caller that guards every op it
  // runs with answer_guarded (the session). An op of the session's gives INTERNAL.
  // `stops_when_sent`: the device's stop fence when the request arrived
  // (dev::Device::command_fenced); nothing: as the call is made.
  protocol::Reply answer(const protocol::Request& request,
                         std::optional<std::uint64_t> stops_when_sent = std::nullopt) const;

  // The reply to a JSON read of named attributes when every one of them can be read
  // at once (dev::Device::read_at_once): never blocks, so the io thread may call it.
  // Nothing for any other request, or when one attribute cannot be read at once: then
  // answer() it on the device's lane.
  std::optional<protocol::Reply> answer_at_once(const protocol::Request& request) const;

 private:
  const dev::Registry& registry_;
};

// The INTERNAL error reply naming the op that threw `cause` (null: not a std::exception).
protocol::Reply internal_error_reply(const protocol::Request& request, const std::exception* cause);

// The one exception boundary of every op: what `handler` throws becomes an INTERNAL
// error reply ("command failed: ..."), so that no exception reaches the io thread or
// the device pool. `handler` returns a Reply, or a std::optional<Reply> (nothing: the
// reply comes later, as a wait's does).
template <class Handler>
auto answer_guarded(const protocol::Request& request, Handler&& handler) -> decltype(handler()) {
  try {
    return handler();
  } catch (const std::exception& e) {
    return internal_error_reply(request, &e);
  } catch (...) {
    return internal_error_reply(request, nullptr);
  }
}

// Seconds since the Unix epoch, from the system clock.
double wall_time();

}  // namespace hexapod::server
