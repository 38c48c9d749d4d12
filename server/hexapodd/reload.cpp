#include "reload.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <map>
#include <set>
#include <vector>

#include "daemon_config.hpp"

namespace hexapod::daemon {

namespace {

std::string rule_text(const server::AccessRule& r) { return fmt::format("{} {}", r.network, server::to_string(r.role)); }

std::string joined(const std::vector<std::string>& parts) {
  std::string out;
  for (const auto& p : parts) out += (out.empty() ? "" : ", ") + p;
  return out;
}

std::string rules_change(const server::AccessOptions& before, const server::AccessOptions& after) {
  std::vector<std::string> old_rules, new_rules;
  for (const auto& r : before.rules) old_rules.push_back(rule_text(r));
  for (const auto& r : after.rules) new_rules.push_back(rule_text(r));
  if (old_rules == new_rules) return "rules unchanged";
  const std::multiset<std::string> was(old_rules.begin(), old_rules.end()), is(new_rules.begin(), new_rules.end());
  std::vector<std::string> parts;
  for (const auto& r : new_rules)
    if (!was.contains(r)) parts.push_back("+" + r);
  for (const auto& r : old_rules)
    if (!is.contains(r)) parts.push_back("-" + r);
  if (parts.empty()) parts.push_back("reordered");
  return "rules: " + joined(parts);
}

std::string tokens_change(const server::AccessPolicy& before, const server::AccessPolicy& after) {
  std::map<std::string, std::pair<server::Role, std::string>> was, is;
  for (const auto& [user, hash] : before.users()) was[user.name] = {user.role, hash};
  for (const auto& [user, hash] : after.users()) is[user.name] = {user.role, hash};
  std::vector<std::string> parts;
  for (const auto& [name, entry] : is) {
    const auto old = was.find(name);
    if (old == was.end()) {
      parts.push_back(fmt::format("+{} ({})", name, server::to_string(entry.first)));
    } else if (old->second.first != entry.first) {
      parts.push_back(fmt::format("{} {} -> {}", name, server::to_string(old->second.first),
                                  server::to_string(entry.first)));
    } else if (old->second.second != entry.second) {
      parts.push_back(fmt::format("{} has a new token", name));
    }
  }
  for (const auto& [name, entry] : was)
    if (!is.contains(name)) parts.push_back("-" + name);
  return parts.empty() ? "tokens unchanged" : "tokens: " + joined(parts);
}

// What a reload does not apply, by name, so that nobody waits for a change that
// needs a restart.
std::vector<std::string> not_applied(const DaemonConfig& next, const server::ServerOptions& started) {
  std::vector<std::string> out;
  const auto& s = next.server;
  if (s.port != started.port) out.push_back("server.port");
  if (s.bind_address != started.bind_address) out.push_back("server.bind");
  if (s.max_failed_logins != started.max_failed_logins) out.push_back("server.access.max_failed_logins");
  if (s.max_sessions != started.max_sessions || s.max_sessions_per_address != started.max_sessions_per_address ||
      s.reserved_sessions != started.reserved_sessions)
    out.push_back("server connection limits");
  return out;
}

}  // namespace

dev::Result<std::string> reload_access(AccessSource& source, server::Server& server) {
  const std::string file = source.config_file.string();
  auto loaded = load_daemon_config(source.config_file, source.state_dir);
  if (!loaded.config) {
    const std::string why = "reload refused, the access rules in force stay: " + loaded.error;
    spdlog::error("{}", why);
    return dev::Error{dev::reason::kInvalidValue, why};
  }
  const server::AccessOptions& next = loaded.config->server.access;
  const auto before = server.access_policy();
  if (auto done = server.reload_access(next); !done) {
    const std::string why = fmt::format("reload refused, the access rules in force stay: {}: {}", file, done.error().desc);
    spdlog::error("{}", why);
    return dev::Error{done.error().reason, why};
  }
  const auto after = server.access_policy();
  const std::string change = fmt::format("{}; {}", rules_change(source.in_force, next), tokens_change(*before, *after));
  source.in_force = next;
  spdlog::info("reloaded the access rules and tokens of {}: {} ({} token{} in force; open connections keep their role)",
               file, change, after->token_count(), after->token_count() == 1 ? "" : "s");
  // The bind address in force may come from --bind, the port from --port: only a
  // change in the file itself is reported.
  if (const auto pending = not_applied(*loaded.config, source.started_with); !pending.empty())
    spdlog::warn("{}: changed but not reloaded (a restart applies it): {}", file, joined(pending));
  return change;
}

}  // namespace hexapod::daemon
