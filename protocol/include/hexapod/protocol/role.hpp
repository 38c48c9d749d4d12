#pragma once
// Who may do what (docs/security.md). The roles live with the protocol because the op
// table (ops.hpp) names the least role of every op; the server gives each connection
// its role (server/access.hpp).
namespace hexapod::protocol {

enum class Role {
  None,      // may connect and log in, nothing else
  Observer,  // read, subscribe, info, state
  Operator,  // also write, move, configure, lock
};

}  // namespace hexapod::protocol
