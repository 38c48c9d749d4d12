// hexapodd as a process on the simulator: a client holding hundreds of idle
// connections cannot keep another from stopping a move, and `wait` answers when a
// move ends.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <fstream>
#include <iterator>

#include "daemon_fixture.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// A connection from `source` (any 127/8 address works on Linux loopback); -1 on failure.
int connect_from(const char* source, int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in from{};
  from.sin_family = AF_INET;
  ::inet_pton(AF_INET, source, &from.sin_addr);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<std::uint16_t>(port));
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::bind(fd, reinterpret_cast<sockaddr*>(&from), sizeof from) != 0 ||
      ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

TEST(StopAlwaysServed, ThreeHundredIdleConnectionsFromOneAddressDoNotHoldBackAStop) {
  Daemon daemon("stop_always_served", {}, 1.0);  // real time: the move lasts seconds
  ASSERT_GT(daemon.port, 0);
  std::vector<int> idle;
  for (int i = 0; i < 300; ++i) {
    const int fd = connect_from("127.0.0.2", daemon.port);
    ASSERT_GE(fd, 0) << "connection " << i;
    idle.push_back(fd);
  }
  LineClient c = daemon.client();
  // Every connection of 127.0.0.2 is in (served, reserved or refused) before the move starts.
  const auto settled_by = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  json stats;
  for (;;) {
    stats = ask(c, {{"id", 1}, {"op", "stats"}});
    ASSERT_TRUE(stats.value("ok", false)) << "127.0.0.1 is refused: " << stats.dump();
    const json& server = stats["server"];
    if (server["sessions_accepted"].get<int>() + server["sessions_refused"].get<int>() >= 301) break;
    ASSERT_LT(std::chrono::steady_clock::now(), settled_by) << stats.dump();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  // The defaults: 64 ordinary slots for one address, 8 reserved ones.
  EXPECT_LE(stats["server"]["sessions_active"].get<int>(), 64 + 8 + 1) << stats.dump();

  ASSERT_TRUE(ask(c, {{"id", 2}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 3}}}}).value("ok", false));
  EXPECT_EQ(state_of(c), "MOVING");
  const json stopped = ask(c, {{"id", 3}, {"op", "command"}, {"name", "Stop"}});
  EXPECT_TRUE(stopped.value("ok", false)) << stopped.dump();
  EXPECT_EQ(wait_not_moving(c, std::chrono::milliseconds(10000)), "ON");
  EXPECT_LT(read_value(c, "z"), 2.5);  // stopped on the way, not at the end
  const json status = ask(c, {{"id", 4}, {"op", "status"}});
  EXPECT_THAT(status.value("status", ""), HasSubstr("stop")) << status.dump();
  for (const int fd : idle) ::close(fd);
}

TEST(StopAlwaysServed, TheLimitsComeFromTheServerSection) {
  const std::string dir = scratch_dir("limits_config");
  std::ifstream in(source_path("config/hexapodd.json"));
  json config = json::parse(in);
  config["devices"][0]["hexapod"] = source_path("config/m3.json");
  config["server"]["max_sessions_per_address"] = 1;
  config["server"]["reserved_sessions"] = 0;
  std::ofstream(dir + "/hexapodd.json") << config.dump(2);
  Daemon daemon("limits_config_daemon", {"--config", dir + "/hexapodd.json"});
  ASSERT_GT(daemon.port, 0);
  const int first = connect_from("127.0.0.2", daemon.port);
  const int second = connect_from("127.0.0.2", daemon.port);
  ASSERT_GE(first, 0);
  ASSERT_GE(second, 0);
  char line[512] = {};
  const ssize_t n = ::recv(second, line, sizeof line - 1, 0);  // the refusal, then the close
  EXPECT_THAT(std::string(line, n > 0 ? static_cast<std::size_t>(n) : 0),
              StartsWith("ERROR NOT_ALLOWED: 127.0.0.2 already has 1 connection open, the most one address may hold "
                         "(max_sessions_per_address = 1); try again later"));
  ::close(first);
  ::close(second);

  config["server"]["max_sessions_per_address"] = 0;
  std::ofstream(dir + "/bad.json") << config.dump(2);
  ChildProcess bad(hexapodd_path(), {"--config", dir + "/bad.json", "--port", "0", "--state-dir", dir},
                   dir + "/bad.log");
  EXPECT_EQ(bad.wait(std::chrono::milliseconds(10000)), 2);
  std::ifstream log(dir + "/bad.log");
  const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("server.max_sessions_per_address"));
}

TEST(StopAlwaysServed, WaitAnswersWhenTheMoveEnds) {
  Daemon daemon("wait_for_move");  // the simulator at 20 times real time
  ASSERT_GT(daemon.port, 0);
  LineClient c = daemon.client();
  ASSERT_TRUE(ask(c, {{"id", 1}, {"op", "command"}, {"name", "MoveTo"}, {"arg", {{"z", 1}}}}).value("ok", false));
  const json done = ask(c, {{"id", 2}, {"op", "wait", }, {"timeout", 30}}, std::chrono::milliseconds(35000));
  EXPECT_EQ(done.value("ok", false), true) << done.dump();
  EXPECT_EQ(done.value("state", ""), "ON");
  EXPECT_THAT(done.value("status", ""), StartsWith("move complete")) << done.dump();
  EXPECT_NEAR(read_value(c, "z"), 1.0, 0.01);
  // The console form, and a timeout that comes first.
  ASSERT_TRUE(c.send_line("move z=4"));
  EXPECT_THAT(c.read_line().value_or(""), StartsWith("OK moving to"));
  ASSERT_TRUE(c.send_line("wait 0.05"));
  EXPECT_THAT(c.read_line().value_or(""), StartsWith("ERROR TIMEOUT: sim/hexapod/m3 still MOVING after 0.05 s"));
  ASSERT_TRUE(c.send_line("wait"));
  EXPECT_THAT(c.read_line(std::chrono::milliseconds(30000)).value_or(""), StartsWith("ON move complete"));
}

}  // namespace
}  // namespace hexapod::test
