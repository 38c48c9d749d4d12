#pragma once
// Every op of the protocol, declared once. The JSON codec (name <-> Op), `help`, the
// unknown-op message, access control (the least role) and the session (where an op
// runs, what a reserved slot serves) all read this table, so a new op is one row
// here, one case in the JSON codec and one handler in the server's switch; the
// compiler names every switch over Op that lacks it (docs/architecture.md, Adding an op).
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hexapod/protocol/role.hpp"

namespace hexapod::protocol {

enum class Op {
  Read,         // attrs (empty: every attribute)
  Write,        // attr, value
  Command,      // name, arg
  Subscribe,    // attrs, subscription
  Unsubscribe,  // sub, or all
  Info,         // attrs: attribute or command names (empty: everything)
  List,         // devices, their attributes and commands
  Ping,
  Stats,        // this session's and the server's counters
  State,        // the device's state and status
  Status,       // same reply as State; the text console prints the status text
  Select,       // device: the session's default device from now on
  Help,
  Quit,         // reply, then close the connection
  Login,        // token: take the role the token gives (docs/security.md)
  Lock,         // device: only this connection may write or move it until unlock or disconnect
  Unlock,       // device
  Wait,         // device, timeout: the reply comes when the device is no longer MOVING
};

// Where the server answers an op. Device calls may block (a device mutex, a drive
// that is slow to answer), so they never run on the io thread.
enum class RunsOn {
  IoThread,      // answered at once by the dispatcher, on the connection's strand; touches no device
  DeviceThread,  // on the device pool: it calls a device
  Session,       // the connection's own state (role, lock, selection, subscriptions), on its strand
};

struct OpInfo {
  Op op;
  const char* name;        // the JSON spelling ("read", "unsubscribe", ...)
  Role role;               // the least role that may send it; a command's CommandInfo may ask for more
  RunsOn runs_on;
  bool in_reserved_slot;   // served to a connection in a reserved slot (besides commands that stop)
};

// In the order of Op, one row per op (checked below).
inline constexpr std::array kOps{
    OpInfo{Op::Read, "read", Role::Observer, RunsOn::DeviceThread, false},
    OpInfo{Op::Write, "write", Role::Operator, RunsOn::DeviceThread, false},
    OpInfo{Op::Command, "command", Role::Observer, RunsOn::DeviceThread, false},
    OpInfo{Op::Subscribe, "subscribe", Role::Observer, RunsOn::DeviceThread, false},
    OpInfo{Op::Unsubscribe, "unsubscribe", Role::Observer, RunsOn::Session, false},
    OpInfo{Op::Info, "info", Role::Observer, RunsOn::DeviceThread, false},
    OpInfo{Op::List, "list", Role::Observer, RunsOn::DeviceThread, false},
    OpInfo{Op::Ping, "ping", Role::None, RunsOn::IoThread, true},
    OpInfo{Op::Stats, "stats", Role::Observer, RunsOn::Session, false},
    OpInfo{Op::State, "state", Role::Observer, RunsOn::DeviceThread, true},
    OpInfo{Op::Status, "status", Role::Observer, RunsOn::DeviceThread, true},
    OpInfo{Op::Select, "select", Role::Observer, RunsOn::Session, true},
    OpInfo{Op::Help, "help", Role::None, RunsOn::IoThread, true},
    OpInfo{Op::Quit, "quit", Role::None, RunsOn::Session, true},
    OpInfo{Op::Login, "login", Role::None, RunsOn::Session, true},
    OpInfo{Op::Lock, "lock", Role::Operator, RunsOn::Session, false},
    OpInfo{Op::Unlock, "unlock", Role::Operator, RunsOn::Session, false},
    OpInfo{Op::Wait, "wait", Role::Observer, RunsOn::Session, false},
};

constexpr bool ops_in_declaration_order() {
  for (std::size_t i = 0; i < kOps.size(); ++i)
    if (static_cast<std::size_t>(kOps[i].op) != i) return false;
  return true;
}
static_assert(ops_in_declaration_order(), "kOps: one row per Op, in the order of the enum");
static_assert(static_cast<std::size_t>(kOps.back().op) + 1 == kOps.size(), "kOps: a row for every Op");

constexpr const OpInfo& op_info(Op op) { return kOps[static_cast<std::size_t>(op)]; }

// The JSON spelling of an op ("read", "unsubscribe", ...).
const char* to_string(Op op);
std::optional<Op> op_from_string(std::string_view name);
// Every op's JSON name, in declaration order.
const std::vector<std::string>& op_names();
// The refusal's text for an op no row names: `unknown op "fly" (ops: read, write, ...)`.
std::string unknown_op_message(std::string_view name);

}  // namespace hexapod::protocol
