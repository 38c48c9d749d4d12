#pragma once
// The token a command-line client logs in with (docs/security.md, docs/clients.md):
// --token, else the environment variable HEXAPOD_TOKEN. A token is a password: it
// is sent once per connection in `login` and never printed, logged or written to
// a file; messages name where it came from instead.
#include <optional>
#include <string>

#include "hexapod/clients/connection.hpp"

namespace hexapod::clients {

inline constexpr const char* kTokenVariable = "HEXAPOD_TOKEN";

struct Credentials {
  std::string token;   // empty: no login (the role of the client's address)
  std::string source;  // "--token" or "HEXAPOD_TOKEN", for messages
  bool given() const { return !token.empty(); }
};

// --token when given (even empty: that is an error for the caller to report),
// else HEXAPOD_TOKEN when set and not empty, else none.
Credentials credentials_from(const std::optional<std::string>& token_option);

// Who the daemon says this connection is after `login`.
struct Identity {
  std::string user;  // "alice"
  std::string role;  // "operator"
};

// Logs `connection` in. A refusal keeps the daemon's reason (PERMISSION_DENIED) and
// says which daemon refused the token from where, with the daemon's words; the
// token itself never appears (also not if the daemon's text were to quote it).
Result<Identity> log_in(Connection& connection, const Credentials& credentials, double timeout_s);

// `text` with every occurrence of `secret` replaced by "****".
std::string without_secret(std::string text, const std::string& secret);

}  // namespace hexapod::clients
