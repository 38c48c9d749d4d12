#pragma once
// Counters a session and the server keep, readable with the `stats` op.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "hexapod/protocol/request.hpp"

namespace hexapod::server {

struct SessionStats {
  std::uint64_t id = 0;
  std::string peer;                  // "127.0.0.1:53122"
  std::string role;                  // "observer", "operator"
  std::string user;                  // who logged in with a token; empty: by address only
  double connected_for = 0;          // s
  std::uint64_t requests = 0;        // lines answered (errors included)
  std::uint64_t errors = 0;          // replies with ok:false
  std::uint64_t events_sent = 0;
  std::uint64_t events_dropped = 0;  // lost or coalesced because the client read too slowly
  std::uint64_t lines_too_long = 0;
  std::uint64_t bytes_in = 0;
  std::uint64_t bytes_out = 0;
  std::size_t subscriptions = 0;
  std::size_t queued = 0;            // lines waiting to be written
  protocol::OrderedJson to_json() const;
};

struct ServerStats {
  std::uint64_t sessions_accepted = 0;
  std::uint64_t sessions_refused = 0;  // over a connection limit without a reserved slot, or not in the access list
  std::uint64_t sessions_active = 0;
  std::uint64_t idle_closed = 0;       // sessions closed by the idle timeout
  std::uint64_t requests = 0;
  std::uint64_t errors = 0;
  std::uint64_t events_sent = 0;
  std::uint64_t events_dropped = 0;
  std::uint64_t lines_too_long = 0;
  std::size_t subscriptions = 0;
  std::uint64_t periodic_ticks_skipped = 0;  // a periodic read still ran when the next tick came
  std::uint64_t sessions_reserved = 0;  // open sessions in reserved slots (Stop, Abort, state, status only)
  std::size_t waits = 0;                // `wait` requests not yet answered
  std::vector<SessionStats> sessions;  // the open sessions
  protocol::OrderedJson to_json() const;
};

}  // namespace hexapod::server
