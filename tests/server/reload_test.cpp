// Server::reload_access (SIGHUP in hexapodd): new rules and tokens for new
// connections and logins, open connections kept, a bad policy refused whole.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "hexapod/server/access.hpp"
#include "test_support.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;
using server::Role;

constexpr const char* kAliceToken = "alice-0123456789abcdef0123456789abcdef";
constexpr const char* kBobToken = "bob-fedcba9876543210fedcba9876543210";

std::string login(const char* token) { return std::string(R"({"id":2,"op":"login","token":")") + token + "\"}"; }

// An owner-only tokens file with the given lines.
std::string write_tokens(const std::string& name, const std::string& lines) {
  const auto dir = std::filesystem::temp_directory_path() / ("hexapod-reload-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string file = (dir / name).string();
  std::ofstream(file) << lines;
  ::chmod(file.c_str(), 0600);
  return file;
}

server::ServerOptions observers_with_tokens(const std::string& tokens) {
  server::ServerOptions options;
  options.access.rules = {{"127.0.0.1", Role::Observer}};
  options.access.tokens_file = tokens;
  return options;
}

TEST(ReloadAccess, ANewTokenLogsInAndOpenConnectionsKeepTheirRole) {
  const std::string tokens = write_tokens("new-token", server::token_line({"alice", Role::Operator}, kAliceToken) + "\n");
  ServerFixture f(observers_with_tokens(tokens));
  LineClient alice(f.port());
  ASSERT_TRUE(alice.request(login(kAliceToken))["ok"].get<bool>());
  EXPECT_FALSE(LineClient(f.port()).request(login(kBobToken))["ok"].get<bool>());

  // bob added, alice removed: the file a reload reads.
  write_tokens("new-token", server::token_line({"bob", Role::Operator}, kBobToken) + "\n");
  const auto before = f.server->access_policy();
  ASSERT_TRUE(f.server->reload_access(observers_with_tokens(tokens).access).ok());
  EXPECT_NE(f.server->access_policy(), before);
  ASSERT_EQ(f.server->access_policy()->users().size(), 1u);
  EXPECT_EQ(f.server->access_policy()->users()[0].first.name, "bob");

  LineClient bob(f.port());
  const Json in = bob.request(login(kBobToken));
  ASSERT_TRUE(in["ok"].get<bool>()) << in.dump();
  EXPECT_EQ(in["role"], "operator");
  EXPECT_TRUE(bob.request(R"({"id":3,"op":"write","attr":"z","value":1})")["ok"].get<bool>());
  // alice's connection is the one it was, with its role; her token no longer logs in.
  EXPECT_TRUE(alice.request(R"({"id":4,"op":"write","attr":"z","value":2})")["ok"].get<bool>());
  EXPECT_EQ(f.device().value("z"), 2.0);
  EXPECT_FALSE(LineClient(f.port()).request(login(kAliceToken))["ok"].get<bool>());
}

TEST(ReloadAccess, ABadTokensFileOrRuleIsRefusedAndTheOldPolicyStays) {
  const std::string tokens = write_tokens("bad-file", server::token_line({"alice", Role::Operator}, kAliceToken) + "\n");
  ServerFixture f(observers_with_tokens(tokens));
  const auto before = f.server->access_policy();

  write_tokens("bad-file", server::token_line({"alice", Role::Operator}, kAliceToken) + "\nbob wizard 1234\n");
  const auto malformed = f.server->reload_access(observers_with_tokens(tokens).access);
  ASSERT_FALSE(malformed.ok());
  EXPECT_THAT(malformed.error().desc, HasSubstr("line 2"));

  auto bad_rule = observers_with_tokens(tokens).access;
  bad_rule.rules.push_back({"10.0.0.0/99", Role::Operator});
  EXPECT_FALSE(f.server->reload_access(bad_rule).ok());

  server::AccessOptions missing;
  missing.tokens_file = tokens + ".gone";
  EXPECT_FALSE(f.server->reload_access(missing).ok());

  EXPECT_EQ(f.server->access_policy(), before);
  LineClient alice(f.port());
  EXPECT_TRUE(alice.request(login(kAliceToken))["ok"].get<bool>());
}

TEST(ReloadAccess, RulesThatNoLongerAllowTheBindAddressAreRefused) {
  // Never bound: reload_access checks the options' bind address as bind() does.
  dev::Registry registry;
  server::ServerOptions options;
  options.bind_address = "0.0.0.0";
  options.access.rules = {{"127.0.0.1", Role::Operator}};
  server::Server server(registry, options);
  const auto refused = server.reload_access(server::AccessOptions{});
  ASSERT_FALSE(refused.ok());
  EXPECT_THAT(refused.error().desc, HasSubstr("needs an access list"));
  EXPECT_TRUE(server.reload_access(options.access).ok());
  EXPECT_TRUE(server.access_policy()->has_rules());
}

TEST(ReloadAccess, ANewRuleLetsANewAddressIn) {
  server::ServerOptions options;
  options.access.rules = {{"127.0.0.2", Role::Operator}};
  ServerFixture f(options);
  LineClient outsider(f.port(), 0, "127.0.0.1");
  EXPECT_THAT(outsider.read_line().value_or(""), HasSubstr("not in this server's access list"));
  auto widened = options.access;
  widened.rules.push_back({"127.0.0.0/8", Role::Observer});
  ASSERT_TRUE(f.server->reload_access(widened).ok());
  LineClient insider(f.port(), 0, "127.0.0.1");
  EXPECT_TRUE(insider.request(R"({"id":1,"op":"read","attrs":["z"]})")["ok"].get<bool>());
}

}  // namespace
}  // namespace hexapod::test
