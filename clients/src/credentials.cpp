#include "hexapod/clients/credentials.hpp"

#include <cstdlib>
#include <fmt/format.h>

namespace hexapod::clients {

Credentials credentials_from(const std::optional<std::string>& token_option) {
  if (token_option) return Credentials{*token_option, "--token"};
  if (const char* from_environment = std::getenv(kTokenVariable); from_environment != nullptr && *from_environment != '\0')
    return Credentials{from_environment, kTokenVariable};
  return Credentials{};
}

std::string without_secret(std::string text, const std::string& secret) {
  if (secret.empty()) return text;
  for (auto at = text.find(secret); at != std::string::npos; at = text.find(secret, at + 4)) text.replace(at, secret.size(), "****");
  return text;
}

Result<Identity> log_in(Connection& connection, const Credentials& credentials, double timeout_s) {
  auto reply = connection.login(credentials.token, timeout_s);
  if (!reply) {
    const Error& failure = reply.error();
    const bool refused = failure.reason != client_reason::kConnection && failure.reason != client_reason::kTimeout &&
                         failure.reason != client_reason::kProtocol;
    const std::string text =
        refused ? fmt::format("{}:{} refused the token of {}: {}: {}", connection.host(), connection.port(),
                              credentials.source, failure.reason, failure.desc)
                : fmt::format("login to {}:{} with the token of {} failed: {}: {}", connection.host(), connection.port(),
                              credentials.source, failure.reason, failure.desc);
    return Error{failure.reason, without_secret(text, credentials.token)};
  }
  return Identity{reply.value().value("user", std::string()), reply.value().value("role", std::string())};
}

}  // namespace hexapod::clients
