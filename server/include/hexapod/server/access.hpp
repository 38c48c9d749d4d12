#pragma once
// Who may do what (docs/security.md). Two roles, as in Tango's access control and
// EPICS access security: observers read, subscribe and ask; operators also write
// and run the commands that move the platform or change its configuration.
//
// A connection takes its role from the most specific rule matching its address;
// an address no rule matches is refused at once. A token presented with `login`
// gives the role stored with it, when that is more than the address gives.
// Without rules (the default) the server listens on loopback only and every local
// client is an operator, as a console on the beamline computer expects.
//
// Tokens are random strings handed to people and scripts; the tokens file holds
// their SHA-256 hashes only, one per line ("name role sha256-hex"), and must be
// readable by the daemon's user only.
#include <boost/asio/ip/address.hpp>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "hexapod/devices/error.hpp"
#include "hexapod/devices/registry.hpp"
#include "hexapod/protocol/request.hpp"

namespace hexapod::server {

// The roles are the protocol's (hexapod/protocol/role.hpp): its op table names the
// least role of every op.
using Role = protocol::Role;
const char* to_string(Role role);  // "none", "observer", "operator"
std::optional<Role> role_from_string(std::string_view name);

struct AccessRule {
  std::string network;          // "10.2.0.0/16", "192.168.1.7" (one host), "::1/128"
  Role role = Role::Observer;
};

struct AccessOptions {
  std::vector<AccessRule> rules;  // empty: loopback clients are operators, nothing else connects
  std::string tokens_file;        // empty: no logins
};

struct TokenUser {
  std::string name;  // "alice", "scan-robot"
  Role role = Role::Observer;
};

class AccessPolicy {
 public:
  // The default: loopback clients are operators, nothing else is let in.
  AccessPolicy();
  // Checks every rule's network and reads the tokens file. Refuses (naming the
  // rule, or the file and line) a bad network, an unknown role, a malformed token
  // line, or a tokens file that its group or others may read.
  static dev::Result<AccessPolicy> load(const AccessOptions& options);

  // The role of a client at `address`; nothing when no rule lets it in.
  std::optional<Role> role_of(const boost::asio::ip::address& address) const;
  // The user a token belongs to; nothing for an unknown token.
  std::optional<TokenUser> login(std::string_view token) const;
  bool has_rules() const { return !rules_.empty(); }
  std::size_t token_count() const { return tokens_.size(); }
  // The token users, in file order, each with the SHA-256 of its token (what a
  // reload compares to say which tokens changed).
  std::vector<std::pair<TokenUser, std::string>> users() const;

 private:
  struct Network {
    boost::asio::ip::address_v6 base;  // v4 networks as v4-mapped
    int prefix = 0;                 // bits of the v6 form
    Role role = Role::Observer;
  };
  struct Token {
    TokenUser user;
    std::string sha256_hex;
  };
  std::vector<Network> rules_;
  std::vector<Token> tokens_;
};

// The policy in force, replaced whole by a reload (SIGHUP) while sessions read it:
// readers take a snapshot, so a login or an accept sees the old rules or the new,
// never a mixture.
class SharedAccessPolicy {
 public:
  SharedAccessPolicy() : policy_(std::make_shared<const AccessPolicy>()) {}
  std::shared_ptr<const AccessPolicy> get() const {
    std::lock_guard lock(mutex_);
    return policy_;
  }
  void set(AccessPolicy policy) {
    auto next = std::make_shared<const AccessPolicy>(std::move(policy));
    std::lock_guard lock(mutex_);
    policy_.swap(next);
  }

 private:
  mutable std::mutex mutex_;
  std::shared_ptr<const AccessPolicy> policy_;
};

// The address a bind string means: "", "*" -> 0.0.0.0; "localhost" -> 127.0.0.1.
std::string bind_host(const std::string& bind_address);
// Whether the server may listen on `bind_address` with these options: anything but
// loopback needs access rules. The error says what to add.
dev::Status check_bind(const std::string& bind_address, const AccessOptions& options);

// What a request needs, from one look at the device's CommandInfo.
struct RequestNeeds {
  Role role = Role::Observer;  // the least role that may send it
  bool lock = false;           // it writes or moves: refused while another holds the lock
  bool stops = false;          // it stops motion: any operator, lock or not
  std::string device;          // the device's full name; empty when it names none or an unknown one
};
RequestNeeds needs_of(const protocol::Request& request, const dev::Registry& registry);
// The same for `request` as if it named `device` (a session's selected device for a
// request that names none), without a copy of the request.
RequestNeeds needs_of(const protocol::Request& request, const std::string& device, const dev::Registry& registry);

// needs_of, one field at a time. The least role is the op's row in protocol::kOps (none
// for ping, help, quit and login; observer to read and ask; operator to write and lock),
// and operator for a command that moves, configures or stops (the device's CommandInfo
// says which).
Role required_role(const protocol::Request& request, const dev::Registry& registry);
// Whether `request` is a command that stops motion (allowed to any operator, lock or not).
bool stops_motion(const protocol::Request& request, const dev::Registry& registry);
// Whether `request` writes or runs a moving or configuring command: what a lock reserves.
bool needs_lock(const protocol::Request& request, const dev::Registry& registry);

// Tokens file support (hexapod-token): SHA-256 as lowercase hex, a new random
// token (256 bits, hex), and the file line that stores it.
std::string sha256_hex(std::string_view text);
dev::Result<std::string> new_token();
std::string token_line(const TokenUser& user, std::string_view token);

}  // namespace hexapod::server
