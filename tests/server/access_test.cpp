// Access control (docs/security.md): roles by address and by token, the loopback
// default, device locks, and the log of every refusal.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "hexapod/server/access.hpp"
#include "hexapod/server/device_locks.hpp"
#include "test_support.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;
using server::AccessOptions;
using server::AccessPolicy;
using server::Role;
namespace ip = boost::asio::ip;

constexpr const char* kAliceToken = "alice-0123456789abcdef0123456789abcdef";
constexpr const char* kBobToken = "bob-fedcba9876543210fedcba9876543210";

ip::address addr(const char* text) { return ip::make_address(text); }

AccessPolicy load(const AccessOptions& options) {
  auto policy = AccessPolicy::load(options);
  EXPECT_TRUE(policy.ok()) << policy.error().desc;
  return policy.ok() ? policy.value() : AccessPolicy();
}

// A tokens file as hexapod-token writes it: owner-only, hashes only.
std::string tokens_file(const std::string& name, mode_t mode = 0600,
                        const std::string& extra_line = "") {
  const auto dir = std::filesystem::temp_directory_path() / ("hexapod-access-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string file = (dir / name).string();
  std::ofstream(file) << "# name role sha256\n"
                      << server::token_line({"alice", Role::Operator}, kAliceToken) << "\n"
                      << server::token_line({"bob", Role::Observer}, kBobToken) << "\n"
                      << extra_line;
  ::chmod(file.c_str(), mode);
  return file;
}

// The log lines the server writes while the test runs.
struct LogCapture {
  std::ostringstream text;
  std::shared_ptr<spdlog::logger> previous = spdlog::default_logger();
  LogCapture() {
    auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(text);
    auto logger = std::make_shared<spdlog::logger>("capture", sink);
    logger->set_level(spdlog::level::info);
    logger->flush_on(spdlog::level::info);
    spdlog::set_default_logger(logger);
  }
  ~LogCapture() { spdlog::set_default_logger(previous); }
  std::string str() const { return text.str(); }
};

server::ServerOptions with_rules(std::vector<server::AccessRule> rules, std::string tokens = "") {
  server::ServerOptions options;
  options.access.rules = std::move(rules);
  options.access.tokens_file = std::move(tokens);
  return options;
}

// ---- the policy --------------------------------------------------------------------

TEST(AccessPolicy, WithoutRulesLoopbackOperatesAndNothingElseGetsIn) {
  const AccessPolicy policy;
  EXPECT_EQ(policy.role_of(addr("127.0.0.1")), Role::Operator);
  EXPECT_EQ(policy.role_of(addr("127.3.2.1")), Role::Operator);
  EXPECT_EQ(policy.role_of(addr("::1")), Role::Operator);
  EXPECT_EQ(policy.role_of(addr("::ffff:127.0.0.1")), Role::Operator);  // loopback on a dual-stack socket
  EXPECT_EQ(policy.role_of(addr("10.0.0.5")), std::nullopt);
  EXPECT_EQ(policy.role_of(addr("2001:db8::5")), std::nullopt);
}

TEST(AccessPolicy, TheMostSpecificRuleDecides) {
  const AccessPolicy policy = load(AccessOptions{{{"10.0.0.0/8", Role::Observer},
                                                 {"10.2.3.4", Role::Operator},
                                                 {"10.9.0.0/16", Role::None},
                                                 {"2001:db8::/32", Role::Operator}},
                                                ""});
  EXPECT_EQ(policy.role_of(addr("10.1.1.1")), Role::Observer);
  EXPECT_EQ(policy.role_of(addr("10.2.3.4")), Role::Operator);
  EXPECT_EQ(policy.role_of(addr("10.2.3.5")), Role::Observer);
  EXPECT_EQ(policy.role_of(addr("10.9.200.1")), Role::None);
  EXPECT_EQ(policy.role_of(addr("::ffff:10.2.3.4")), Role::Operator);  // a v4 client on a v6 socket
  EXPECT_EQ(policy.role_of(addr("2001:db8:1::7")), Role::Operator);
  EXPECT_EQ(policy.role_of(addr("2001:db9::7")), std::nullopt);
  EXPECT_EQ(policy.role_of(addr("11.0.0.1")), std::nullopt);
  // With rules, loopback is only what the rules say.
  EXPECT_EQ(policy.role_of(addr("127.0.0.1")), std::nullopt);
}

TEST(AccessPolicy, ABadRuleIsNamed) {
  auto prefix = AccessPolicy::load(AccessOptions{{{"10.0.0.0/8", Role::Observer}, {"10.0.0.0/33", Role::Operator}}, ""});
  ASSERT_FALSE(prefix.ok());
  EXPECT_THAT(prefix.error().desc, HasSubstr("access rule 2"));
  EXPECT_THAT(prefix.error().desc, HasSubstr("0 to 32"));
  auto name = AccessPolicy::load(AccessOptions{{{"beamline-pc", Role::Observer}}, ""});
  ASSERT_FALSE(name.ok());
  EXPECT_THAT(name.error().desc, HasSubstr("'beamline-pc' is not an IPv4 or IPv6 address"));
}

TEST(AccessPolicy, ListeningBeyondLoopbackNeedsRules) {
  for (const char* loopback : {"127.0.0.1", "localhost", "::1"})
    EXPECT_TRUE(server::check_bind(loopback, {}).ok()) << loopback;
  for (const char* open : {"0.0.0.0", "*", "", "::", "10.0.0.5"}) {
    const auto refused = server::check_bind(open, {});
    ASSERT_FALSE(refused.ok()) << open;
    EXPECT_EQ(refused.error().reason, dev::reason::kPermissionDenied);
    EXPECT_THAT(refused.error().desc, HasSubstr("needs an access list"));
    EXPECT_THAT(refused.error().desc, HasSubstr("\"access\""));
  }
  EXPECT_TRUE(server::check_bind("0.0.0.0", AccessOptions{{{"10.0.0.0/24", Role::Operator}}, ""}).ok());
}

TEST(Tokens, HashedWithSha256AndNeverStoredInClear) {
  // FIPS 180-2, appendix B.1: SHA-256("abc").
  EXPECT_EQ(server::sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  const std::string file = tokens_file("hashed");
  std::ifstream in(file);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find(kAliceToken), std::string::npos);
  EXPECT_NE(text.find(server::sha256_hex(kAliceToken)), std::string::npos);

  const AccessPolicy policy = load(AccessOptions{{}, file});
  EXPECT_EQ(policy.token_count(), 2u);
  const auto alice = policy.login(kAliceToken);
  ASSERT_TRUE(alice.has_value());
  EXPECT_EQ(alice->name, "alice");
  EXPECT_EQ(alice->role, Role::Operator);
  EXPECT_EQ(policy.login(kBobToken)->role, Role::Observer);
  EXPECT_FALSE(policy.login("alice-0123456789abcdef0123456789abcdee").has_value());
  EXPECT_FALSE(policy.login("").has_value());

  const auto fresh = server::new_token();
  ASSERT_TRUE(fresh.ok());
  EXPECT_EQ(fresh.value().size(), 64u);  // 256 bits as hex
  EXPECT_NE(fresh.value(), server::new_token().value());
}

TEST(Tokens, AFileOthersMayReadIsRefused) {
  const std::string file = tokens_file("open", 0644);
  auto refused = AccessPolicy::load(AccessOptions{{}, file});
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.error().reason, dev::reason::kPermissionDenied);
  EXPECT_THAT(refused.error().desc, HasSubstr("mode 0644"));
  EXPECT_THAT(refused.error().desc, HasSubstr("chmod 600 " + file));
}

TEST(Tokens, AMalformedLineIsNamedWithItsNumber) {
  auto role = AccessPolicy::load(AccessOptions{{}, tokens_file("badrole", 0600, "carol admin " + std::string(64, 'a') + "\n")});
  ASSERT_FALSE(role.ok());
  EXPECT_THAT(role.error().desc, HasSubstr("line 4"));
  EXPECT_THAT(role.error().desc, HasSubstr("role 'admin'"));
  auto hash = AccessPolicy::load(AccessOptions{{}, tokens_file("badhash", 0600, "carol operator plaintext-token\n")});
  ASSERT_FALSE(hash.ok());
  EXPECT_THAT(hash.error().desc, HasSubstr("line 4"));
  EXPECT_THAT(hash.error().desc, HasSubstr("SHA256-HEX"));
  auto missing = AccessPolicy::load(AccessOptions{{}, "/nonexistent/tokens"});
  ASSERT_FALSE(missing.ok());
  EXPECT_THAT(missing.error().desc, HasSubstr("/nonexistent/tokens"));
}

TEST(AccessPolicy, WhatEachRequestNeeds) {
  dev::Registry registry;
  registry.add(std::make_shared<FakeDevice>());
  auto request = [](protocol::Op op, std::string name = "") {
    protocol::Request r;
    r.op = op;
    r.name = std::move(name);
    return r;
  };
  using protocol::Op;
  for (Op op : {Op::Ping, Op::Help, Op::Quit, Op::Login})
    EXPECT_EQ(server::required_role(request(op), registry), Role::None) << protocol::to_string(op);
  for (Op op : {Op::Read, Op::Subscribe, Op::Unsubscribe, Op::Info, Op::List, Op::State, Op::Status, Op::Select, Op::Stats})
    EXPECT_EQ(server::required_role(request(op), registry), Role::Observer) << protocol::to_string(op);
  for (Op op : {Op::Write, Op::Lock, Op::Unlock})
    EXPECT_EQ(server::required_role(request(op), registry), Role::Operator) << protocol::to_string(op);
  for (const char* moving : {"MoveTo", "Home", "Init", "Off", "Stop", "Abort"})
    EXPECT_EQ(server::required_role(request(Op::Command, moving), registry), Role::Operator) << moving;
  EXPECT_EQ(server::required_role(request(Op::Command, "CheckMove"), registry), Role::Observer);
  EXPECT_EQ(server::required_role(request(Op::Command, "NoSuchCommand"), registry), Role::Observer);
  EXPECT_TRUE(server::stops_motion(request(Op::Command, "Abort"), registry));
  EXPECT_FALSE(server::needs_lock(request(Op::Command, "Stop"), registry));
  EXPECT_TRUE(server::needs_lock(request(Op::Command, "MoveTo"), registry));
  EXPECT_TRUE(server::needs_lock(request(Op::Write), registry));
}

TEST(AccessPolicy, EachOpNeedsTheRoleOfItsRowInTheOpTable) {
  dev::Registry registry;
  registry.add(std::make_shared<FakeDevice>());
  for (const protocol::OpInfo& row : protocol::kOps) {
    protocol::Request r;
    r.op = row.op;  // a command without a name: its row's least role (the CommandInfo may ask for more)
    EXPECT_EQ(server::required_role(r, registry), row.role) << row.name;
  }
}

TEST(DeviceLocks, HeldByOneReleasedByItOrItsDisconnect) {
  server::DeviceLocks locks;
  ASSERT_TRUE(locks.lock("m3", {1, "alice (operator) from 127.0.0.1:4000", 1765000000}).ok());
  EXPECT_TRUE(locks.lock("m3", {1, "alice again", 1765000001}).ok());  // again: no error
  const auto taken = locks.lock("m3", {2, "bob", 1765000002});
  ASSERT_FALSE(taken.ok());
  EXPECT_EQ(taken.error().reason, dev::reason::kLocked);
  EXPECT_THAT(taken.error().desc, HasSubstr("alice (operator) from 127.0.0.1:4000, connection 1, since 05:46:40 UTC"));
  EXPECT_FALSE(locks.refusal("m3", 1, "write z").has_value());
  ASSERT_TRUE(locks.refusal("m3", 2, "write z").has_value());
  EXPECT_THAT(locks.refusal("m3", 2, "write z")->desc, StartsWith("write z: m3 is locked by alice"));
  EXPECT_EQ(locks.unlock("m3", 2).error().reason, dev::reason::kLocked);
  EXPECT_EQ(locks.release_all(2), std::vector<std::string>{});
  EXPECT_EQ(locks.release_all(1), std::vector<std::string>{"m3"});
  EXPECT_FALSE(locks.holder("m3").has_value());
  EXPECT_EQ(locks.unlock("m3", 1).error().reason, dev::reason::kNotAllowed);
}

// ---- through the server ----------------------------------------------------------

TEST(Access, AnObserverReadsAndAsksButCannotWriteMoveOrStop) {
  LogCapture log;
  ServerFixture f(with_rules({{"127.0.0.1", Role::Observer}}));
  LineClient c(f.port());
  EXPECT_TRUE(c.request(R"({"id":1,"op":"read","attrs":["z"]})")["ok"].get<bool>());
  EXPECT_TRUE(c.request(R"({"id":2,"op":"command","name":"CheckMove","arg":{"z":1}})")["ok"].get<bool>());
  for (const char* refused : {R"({"id":3,"op":"write","attr":"z","value":1})",
                              R"({"id":4,"op":"command","name":"MoveTo","arg":{"z":1}})",
                              R"({"id":5,"op":"command","name":"Stop"})", R"({"id":6,"op":"lock"})"}) {
    const Json reply = c.request(refused);
    EXPECT_FALSE(reply["ok"].get<bool>()) << refused;
    EXPECT_EQ(reply["error"]["reason"], "PERMISSION_DENIED") << refused;
    EXPECT_THAT(reply["error"]["desc"].get<std::string>(), HasSubstr("needs the operator role"));
    EXPECT_THAT(reply["error"]["desc"].get<std::string>(), HasSubstr("this connection is observer"));
  }
  // Nothing reached the device but the question.
  ASSERT_EQ(f.device().commands().size(), 1u);
  EXPECT_EQ(f.device().commands()[0].first, "CheckMove");
  EXPECT_EQ(f.device().value("z"), 0.0);
  const Json stats = c.request(R"({"id":7,"op":"stats"})");
  EXPECT_EQ(stats["session"]["role"], "observer");
  // Each refusal is in the log with the client and the reason.
  const std::string text = log.str();
  EXPECT_THAT(text, HasSubstr("write z refused: PERMISSION_DENIED"));
  EXPECT_THAT(text, HasSubstr("command MoveTo refused: PERMISSION_DENIED"));
  EXPECT_THAT(text, HasSubstr("from 127.0.0.1:"));
}

TEST(Access, ATokenGivesItsRoleAndABadOneIsCountedThenTheConnectionCloses) {
  LogCapture log;
  server::ServerOptions options = with_rules({{"127.0.0.1", Role::Observer}}, tokens_file("login"));
  options.max_failed_logins = 3;
  ServerFixture f(options);
  LineClient c(f.port());
  EXPECT_EQ(c.request(R"({"id":1,"op":"write","attr":"z","value":2})")["error"]["reason"], "PERMISSION_DENIED");
  const Json in = c.request(std::string(R"({"id":2,"op":"login","token":")") + kAliceToken + "\"}");
  ASSERT_TRUE(in["ok"].get<bool>()) << in.dump();
  EXPECT_EQ(in["user"], "alice");
  EXPECT_EQ(in["role"], "operator");
  EXPECT_TRUE(c.request(R"({"id":3,"op":"write","attr":"z","value":2})")["ok"].get<bool>());
  EXPECT_EQ(f.device().value("z"), 2.0);
  EXPECT_EQ(c.request(R"({"id":4,"op":"stats"})")["session"]["user"], "alice");
  // An observer token never lowers what the address gives; the text console logs in too.
  LineClient t(f.port());
  EXPECT_EQ(t.text(std::string("login ") + kBobToken), "logged in as bob (observer)");
  EXPECT_THAT(t.text("write z 3"), StartsWith("ERROR PERMISSION_DENIED"));

  LineClient guesser(f.port());
  for (int i = 1; i <= 3; ++i) {
    const Json r = guesser.request(R"({"id":9,"op":"login","token":"guess"})");
    EXPECT_EQ(r["error"]["reason"], "PERMISSION_DENIED");
    EXPECT_THAT(r["error"]["desc"].get<std::string>(), HasSubstr(i < 3 ? "unknown token (try" : "closing the connection"));
  }
  EXPECT_TRUE(guesser.wait_closed());
  // Tokens never reach the log.
  EXPECT_EQ(log.str().find(kAliceToken), std::string::npos);
  EXPECT_EQ(log.str().find("guess"), std::string::npos);
  EXPECT_THAT(log.str(), HasSubstr("alice (operator) from 127.0.0.1"));
}

TEST(Access, AnAddressNoRuleNamesIsRefusedAtOnce) {
  LogCapture log;
  ServerFixture f(with_rules({{"127.0.0.2", Role::Operator}, {"127.0.0.3", Role::None}}));
  LineClient outsider(f.port(), 0, "127.0.0.1");
  EXPECT_EQ(outsider.read_line().value_or(""),
            "ERROR PERMISSION_DENIED: 127.0.0.1 is not in this server's access list; ask the beamline's control staff");
  EXPECT_TRUE(outsider.wait_closed());
  EXPECT_THAT(log.str(), HasSubstr("connection from 127.0.0.1 refused"));

  LineClient insider(f.port(), 0, "127.0.0.2");
  EXPECT_TRUE(insider.request(R"({"id":1,"op":"write","attr":"z","value":1})")["ok"].get<bool>());
  // Role none: it may connect and log in, nothing more.
  LineClient visitor(f.port(), 0, "127.0.0.3");
  EXPECT_TRUE(visitor.request(R"({"id":1,"op":"ping"})")["ok"].get<bool>());
  EXPECT_EQ(visitor.request(R"({"id":2,"op":"read","attrs":["z"]})")["error"]["reason"], "PERMISSION_DENIED");
  EXPECT_EQ(f.server->stats().sessions_refused, 1u);
}

TEST(Access, ALockHoldsOtherOperatorsBackButNeverAStop) {
  ServerFixture f;
  LineClient alice(f.port()), bob(f.port());
  const Json locked = alice.request(R"({"id":1,"op":"lock"})");
  ASSERT_TRUE(locked["ok"].get<bool>()) << locked.dump();
  EXPECT_EQ(locked["device"], "sim/hexapod/m3");

  for (const char* held : {R"({"id":2,"op":"write","attr":"z","value":1})",
                           R"({"id":3,"op":"command","name":"MoveTo","arg":{"z":1}})", R"({"id":4,"op":"lock"})",
                           R"({"id":5,"op":"unlock"})"}) {
    const Json reply = bob.request(held);
    EXPECT_EQ(reply["error"]["reason"], "LOCKED") << held;
    EXPECT_THAT(reply["error"]["desc"].get<std::string>(), HasSubstr("locked by anonymous (operator) from 127.0.0.1:"))
        << held;
  }
  EXPECT_EQ(f.device().value("z"), 0.0);
  // Anyone may stop the platform; questions and reads are not held back.
  EXPECT_TRUE(bob.request(R"({"id":6,"op":"command","name":"Stop"})")["ok"].get<bool>());
  EXPECT_TRUE(bob.request(R"({"id":7,"op":"command","name":"Abort"})")["ok"].get<bool>());
  EXPECT_TRUE(bob.request(R"({"id":8,"op":"command","name":"CheckMove","arg":{"z":1}})")["ok"].get<bool>());
  const Json state = bob.request(R"({"id":9,"op":"state"})");
  EXPECT_THAT(state["locked_by"].get<std::string>(), HasSubstr("connection 1"));
  // The holder goes on as before.
  EXPECT_TRUE(alice.request(R"({"id":10,"op":"write","attr":"z","value":3})")["ok"].get<bool>());
  EXPECT_EQ(f.device().value("z"), 3.0);
  // The lock ends with its holder's connection.
  alice.end_input();
  EXPECT_TRUE(alice.wait_closed());
  EXPECT_TRUE(eventually([&] { return bob.request(R"({"id":11,"op":"write","attr":"z","value":4})")["ok"] == true; }, 5));
  EXPECT_EQ(f.device().value("z"), 4.0);
  EXPECT_EQ(bob.text("lock"), "locked sim/hexapod/m3");
  EXPECT_EQ(bob.text("unlock"), "unlocked sim/hexapod/m3");
  EXPECT_THAT(bob.text("unlock"), StartsWith("ERROR NOT_ALLOWED: sim/hexapod/m3 is not locked"));
}

}  // namespace
}  // namespace hexapod::test
