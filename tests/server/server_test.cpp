// Request/reply round trips over loopback in both protocol forms, against a fake device.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "test_support.hpp"

namespace hexapod::test {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

TEST(ServerJson, TheContractExchangesByteForByte) {
  ServerFixture f;
  LineClient c(f.port());
  ASSERT_TRUE(c.connected());
  c.send_line(R"({"id":1,"op":"read","device":"sim/hexapod/m3","attrs":["z"]})");
  EXPECT_EQ(c.read_line(), R"({"id":1,"ok":true,"values":{"z":{"value":0.0,"w_value":0.0,"quality":"VALID","time":1765000000.123}}})");
  c.send_line(R"({"id":2,"op":"write","attr":"z","value":0.2})");
  EXPECT_EQ(c.read_line(), R"({"id":2,"ok":true})");
  EXPECT_EQ(f.device().value("z"), Json(0.2));
  c.send_line(R"({"id":3,"op":"command","name":"CheckMove","arg":{"z":100}})");
  EXPECT_EQ(c.read_line(), R"({"id":3,"ok":true,"result":{"reachable":false,"reasons":["z = 100 mm is above the maximum 40 mm"]}})");
  c.send_line(R"({"id":3,"op":"command","name":"MoveTo","arg":{"z":100}})");
  EXPECT_EQ(c.read_line(), R"({"id":3,"ok":false,"error":{"reason":"OUT_OF_RANGE","desc":"z = 100 mm is above the maximum 40 mm"}})");
  EXPECT_EQ(f.device().value("z"), Json(0.2));  // the refused move changed nothing
}

TEST(ServerJson, ReadSeveralAndAll) {
  ServerFixture f;
  LineClient c(f.port());
  const Json some = c.request(R"({"id":"a","op":"read","attrs":["x","position","label"]})");
  ASSERT_EQ(some["ok"], true) << some;
  EXPECT_EQ(some["id"], "a");
  EXPECT_EQ(some["values"]["position"]["value"], (Json{0.0, 0.0, 0.0, 0.0, 0.0, 0.0}));
  EXPECT_EQ(some["values"]["label"]["value"], "m3");
  const Json all = c.request(R"({"id":2,"op":"read"})");
  ASSERT_EQ(all["ok"], true);
  EXPECT_EQ(all["values"].size(), 9u);  // every attribute the fake describes
  EXPECT_EQ(all["values"]["State"]["value"], "ON");
}

TEST(ServerJson, CommandsReachTheDeviceWithTheirArguments) {
  ServerFixture f;
  LineClient c(f.port());
  EXPECT_EQ(c.request(R"({"id":1,"op":"command","name":"MoveTo","arg":{"x":1,"z":-2}})"), (Json{{"id", 1}, {"ok", true}}));
  EXPECT_EQ(c.request(R"({"id":2,"op":"command","name":"MoveRelative","arg":{"z":0.5}})")["ok"], true);
  EXPECT_EQ(c.request(R"({"id":3,"op":"command","name":"Stop"})")["ok"], true);
  const auto commands = f.device().commands();
  ASSERT_EQ(commands.size(), 3u);
  EXPECT_EQ(commands[0], (std::pair<std::string, Json>{"MoveTo", Json{{"x", 1}, {"z", -2}}}));
  EXPECT_EQ(commands[2], (std::pair<std::string, Json>{"Stop", Json()}));
  EXPECT_EQ(f.device().value("z"), Json(-1.5));
}

TEST(ServerJson, InfoListStatePingHelp) {
  ServerFixture f;
  LineClient c(f.port());
  const Json info = c.request(R"({"id":1,"op":"info","attrs":["z","MoveTo"]})");
  ASSERT_EQ(info["ok"], true) << info;
  EXPECT_EQ(info["device"], "sim/hexapod/m3");
  ASSERT_EQ(info["attributes"].size(), 1u);
  EXPECT_EQ(info["attributes"][0]["unit"], "mm");
  EXPECT_EQ(info["attributes"][0]["max_value"], 40.0);
  ASSERT_EQ(info["commands"].size(), 1u);
  EXPECT_EQ(info["commands"][0]["name"], "MoveTo");
  EXPECT_EQ(c.request(R"({"id":2,"op":"info"})")["commands"].size(), 10u);
  const Json list = c.request(R"({"id":3,"op":"list"})");
  ASSERT_EQ(list["devices"].size(), 1u);
  EXPECT_EQ(list["devices"][0]["name"], "sim/hexapod/m3");
  EXPECT_EQ(list["devices"][0]["state"], "ON");
  EXPECT_EQ(list["devices"][0]["attributes"][2], "z");
  const Json state = c.request(R"({"id":4,"op":"state"})");
  EXPECT_EQ(state["state"], "ON");
  EXPECT_EQ(state["status"], "The device is in ON state.");
  const Json ping = c.request(R"({"id":5,"op":"ping"})");
  EXPECT_EQ(ping["pong"], true);
  EXPECT_GT(ping["time"].get<double>(), 1.6e9);
  EXPECT_EQ(c.request(R"({"id":6,"op":"help"})")["ops"].size(), 18u);  // the ops of docs/protocol.md
}

TEST(ServerJson, BadJsonIsAnsweredAndTheConnectionGoesOn) {
  ServerFixture f;
  LineClient c(f.port());
  const Json bad = c.request(R"({"id":1,"op":"read",)");
  EXPECT_EQ(bad["id"], nullptr);
  EXPECT_EQ(bad["ok"], false);
  EXPECT_EQ(bad["error"]["reason"], "BAD_REQUEST");
  EXPECT_THAT(bad["error"]["desc"].get<std::string>(), StartsWith("bad JSON"));
  const Json missing_op = c.request(R"({"id":9,"attrs":["z"]})");
  EXPECT_EQ(missing_op["id"], 9);
  EXPECT_EQ(missing_op["error"]["desc"], "\"op\" is required");
  EXPECT_EQ(c.request(R"({"id":10,"op":"read","attrs":"z"})")["error"]["reason"], "BAD_REQUEST");
  EXPECT_EQ(c.request(R"({"id":11,"op":"teleport"})")["error"]["reason"], "BAD_REQUEST");
  EXPECT_EQ(c.request(R"({"id":12,"op":"ping"})")["ok"], true);
}

TEST(ServerJson, UnknownNames) {
  ServerFixture f;
  LineClient c(f.port());
  const Json device = c.request(R"({"id":1,"op":"read","device":"sim/hexapod/m9","attrs":["z"]})");
  EXPECT_EQ(device["error"]["reason"], "UNKNOWN_DEVICE");
  EXPECT_THAT(device["error"]["desc"].get<std::string>(), HasSubstr("sim/hexapod/m9"));
  EXPECT_EQ(c.request(R"({"id":2,"op":"read","attrs":["zz"]})")["error"]["reason"], "UNKNOWN_ATTRIBUTE");
  EXPECT_EQ(c.request(R"({"id":3,"op":"write","attr":"zz","value":1})")["error"]["reason"], "UNKNOWN_ATTRIBUTE");
  EXPECT_EQ(c.request(R"({"id":4,"op":"command","name":"Fly"})")["error"]["reason"], "UNKNOWN_COMMAND");
  EXPECT_EQ(c.request(R"({"id":5,"op":"info","attrs":["nothing"]})")["error"]["reason"], "UNKNOWN_ATTRIBUTE");
  EXPECT_EQ(c.request(R"({"id":6,"op":"subscribe","attr":"zz"})")["error"]["reason"], "UNKNOWN_ATTRIBUTE");
  EXPECT_EQ(c.request(R"({"id":7,"op":"write","attr":"position","value":[0,0,0,0,0,0]})")["error"]["reason"], "READ_ONLY");
}

TEST(ServerJson, NonNumbersNeverReachTheDeviceAsNumbers) {
  ServerFixture f;
  LineClient c(f.port());
  // NaN is not JSON: the line is refused before any device call.
  EXPECT_EQ(c.request(R"({"id":1,"op":"write","attr":"z","value":NaN})")["error"]["reason"], "BAD_REQUEST");
  EXPECT_EQ(c.request(R"({"id":2,"op":"write","attr":"z","value":Infinity})")["error"]["reason"], "BAD_REQUEST");
  EXPECT_EQ(c.request(R"({"id":3,"op":"write","attr":"z","value":1e999})")["error"]["reason"], "BAD_REQUEST");
  // A string or null that a client means as a number is the device's INVALID_VALUE.
  EXPECT_EQ(c.request(R"({"id":4,"op":"write","attr":"z","value":"nan"})")["error"]["reason"], "INVALID_VALUE");
  EXPECT_EQ(c.request(R"({"id":5,"op":"write","attr":"z","value":null})")["error"]["reason"], "INVALID_VALUE");
  EXPECT_EQ(c.request(R"({"id":6,"op":"command","name":"MoveTo","arg":{"z":"1"}})")["error"]["reason"], "INVALID_VALUE");
  EXPECT_EQ(f.device().value("z"), Json(0.0));
}

TEST(ServerJson, ADeviceThatThrowsGivesInternalAndTheServerLives) {
  ServerFixture f;
  LineClient c(f.port());
  const Json reply = c.request(R"({"id":1,"op":"command","name":"Throw"})");
  EXPECT_EQ(reply["error"]["reason"], "INTERNAL");
  EXPECT_THAT(reply["error"]["desc"].get<std::string>(), HasSubstr("the fake device threw"));
  EXPECT_EQ(c.request(R"({"id":2,"op":"ping"})")["ok"], true);
}

TEST(ServerJson, StatsCountThisSessionAndTheServer) {
  ServerFixture f;
  LineClient c(f.port());
  c.request(R"({"id":1,"op":"ping"})");
  c.request(R"({"id":2,"op":"read","attrs":["nope"]})");
  const Json stats = c.request(R"({"id":3,"op":"stats"})");
  ASSERT_EQ(stats["ok"], true) << stats;
  EXPECT_EQ(stats["session"]["requests"], 2);  // the stats request counts once it is answered
  EXPECT_EQ(stats["session"]["errors"], 1);
  EXPECT_EQ(stats["server"]["sessions_active"], 1);
  EXPECT_EQ(stats["server"]["sessions_accepted"], 1);
  EXPECT_FALSE(stats["server"].contains("sessions"));
  const auto overall = f.server->stats();
  EXPECT_EQ(overall.requests, 3u);
  ASSERT_EQ(overall.sessions.size(), 1u);
  EXPECT_THAT(overall.sessions[0].peer, StartsWith("127.0.0.1:"));
}

TEST(ServerText, ReadWriteMoveCheckAndErrors) {
  ServerFixture f;
  LineClient c(f.port());
  EXPECT_EQ(c.text("read z"), "z = 0.000000 mm VALID");
  EXPECT_EQ(c.text("write z 0.2"), "OK");
  EXPECT_EQ(c.text("read z"), "z = 0.200000 mm VALID");
  EXPECT_EQ(c.text("move x=1 z=-2"), "OK");
  EXPECT_EQ(f.device().commands().back(), (std::pair<std::string, Json>{"MoveTo", Json{{"x", 1}, {"z", -2}}}));
  EXPECT_EQ(c.text("mvr z=0.5"), "OK");
  EXPECT_EQ(f.device().value("z"), Json(-1.5));
  EXPECT_EQ(c.text("check z=100"), "unreachable");
  EXPECT_EQ(c.read_line(), "  z = 100 mm is above the maximum 40 mm");
  EXPECT_EQ(c.text("check z=1"), "reachable");
  EXPECT_EQ(c.text("write z 100"), "ERROR OUT_OF_RANGE: z = 100 mm is above the maximum 40 mm");
  EXPECT_EQ(c.text("move z=-100"), "ERROR OUT_OF_RANGE: z = -100 mm is below the minimum -40 mm");
  EXPECT_EQ(c.text("read theta"), "theta = 0.0000 deg VALID");
  EXPECT_EQ(c.text("read nothing"), "ERROR UNKNOWN_ATTRIBUTE: no attribute named 'nothing' on sim/hexapod/m3");
  EXPECT_EQ(c.text("cmd Fly"), "ERROR UNKNOWN_COMMAND: no command named 'Fly' on sim/hexapod/m3");
  EXPECT_EQ(c.text("fly away"), "ERROR BAD_REQUEST: unknown command 'fly'; type help");
}

TEST(ServerText, NaNAndNonNumbers) {
  ServerFixture f;
  LineClient c(f.port());
  EXPECT_EQ(c.text("write z nan"), "ERROR INVALID_VALUE: z = 'nan' is not a finite number");
  EXPECT_EQ(c.text("write z -inf"), "ERROR INVALID_VALUE: z = '-inf' is not a finite number");
  EXPECT_EQ(c.text("move z=NaN"), "ERROR INVALID_VALUE: z = 'NaN' is not a finite number");
  EXPECT_THAT(c.text("write z 1e400"), StartsWith("ERROR INVALID_VALUE: z = '1e400' is out of the range"));
  EXPECT_EQ(c.text("write z abc"), "ERROR INVALID_VALUE: z must be a number, not \"abc\"");
  EXPECT_EQ(f.device().value("z"), Json(0.0));
  EXPECT_TRUE(f.device().commands().empty());
}

TEST(ServerText, MotorVerbsStateStatusAndMore) {
  ServerFixture f;
  LineClient c(f.port());
  for (const char* verb : {"stop", "abort", "home", "init"}) EXPECT_EQ(c.text(verb), "OK") << verb;
  EXPECT_EQ(c.text("state"), "ON");
  EXPECT_EQ(c.text("off"), "OK");
  EXPECT_EQ(c.text("state"), "OFF");
  EXPECT_EQ(c.text("status"), "The device is in OFF state.");
  EXPECT_EQ(c.text("ping"), "pong");
  EXPECT_EQ(c.text("device"), "device sim/hexapod/m3");
  EXPECT_EQ(c.text(R"(cmd MoveTo {"y": 2})"), "OK");
  EXPECT_EQ(f.device().value("y"), Json(2));
  EXPECT_EQ(c.text("list"), "sim/hexapod/m3 OFF");
  EXPECT_EQ(c.read_line(), "  attributes: x y z theta phi psi position label State");
  EXPECT_EQ(c.read_line(), "  commands: MoveTo MoveRelative CheckMove Stop Abort Home Init On Off Throw");
  EXPECT_EQ(c.text("info z"), "device sim/hexapod/m3");
  EXPECT_EQ(c.read_line(), "  z double rw mm min_value=-40 max_value=40  # platform translation along z");
}

TEST(ServerText, HelpListsTheVerbsAndQuitCloses) {
  ServerFixture f;
  LineClient c(f.port());
  c.send_line("help");
  EXPECT_THAT(c.read_line().value_or(""), StartsWith("commands"));
  std::string help;
  for (int i = 0; i < 64; ++i) {  // the device's verbs, then the console's, ending with quit
    const std::string line = c.read_line().value_or("");
    help += line + "\n";
    if (line.empty() || line.rfind("  quit", 0) == 0) break;
  }
  // The selected device's commands with their verbs, from its CommandInfo; one without a verb is not listed.
  EXPECT_THAT(help, HasSubstr("  move AXIS=VALUE..."));
  EXPECT_THAT(help, HasSubstr("MoveTo: fake MoveTo"));
  EXPECT_THAT(help, HasSubstr("  stop "));
  EXPECT_THAT(help, Not(HasSubstr("Throw")));
  EXPECT_THAT(help, HasSubstr("watch ATTR"));
  EXPECT_THAT(help, HasSubstr("login TOKEN"));
  EXPECT_THAT(help, HasSubstr("  quit "));
  EXPECT_EQ(c.text("quit"), "bye");
  EXPECT_TRUE(c.wait_closed());
}

TEST(ServerText, BothFormsOnOneConnection) {
  ServerFixture f;
  LineClient c(f.port());
  EXPECT_EQ(c.text("write z 1.5"), "OK");
  EXPECT_EQ(c.request(R"({"id":1,"op":"read","attrs":["z"]})")["values"]["z"]["value"], 1.5);
  EXPECT_EQ(c.text("read z"), "z = 1.500000 mm VALID");
  c.send_line("  \t {\"id\":2,\"op\":\"ping\"}\r");
  EXPECT_THAT(c.read_line().value_or(""), StartsWith(R"({"id":2,"ok":true,"pong":true,"time":)"));
}

TEST(ServerText, TelnetLineEndingsAndBlankLines) {
  ServerFixture f;
  LineClient c(f.port());
  c.send("\r\n\n   \r\nread z\r\n");
  EXPECT_EQ(c.read_line(), "z = 0.000000 mm VALID");  // blank lines get no answer
  EXPECT_EQ(c.text("PING\r"), "pong");
}

TEST(ServerDevices, SeveralDevicesNeedANameOrASelection) {
  ServerFixture f({}, {"sim/hexapod/m1", "sim/hexapod/m2"});
  LineClient c(f.port());
  EXPECT_THAT(c.text("read z"), StartsWith("ERROR UNKNOWN_DEVICE: this daemon hosts 2 devices"));
  EXPECT_EQ(c.request(R"({"id":1,"op":"write","device":"sim/hexapod/m2","attr":"z","value":3})")["ok"], true);
  EXPECT_EQ(f.device(1).value("z"), Json(3));
  EXPECT_EQ(f.device(0).value("z"), Json(0.0));
  EXPECT_EQ(c.text("device sim/hexapod/m9"), "ERROR UNKNOWN_DEVICE: no device named 'sim/hexapod/m9' (hosted: sim/hexapod/m1, sim/hexapod/m2)");
  EXPECT_EQ(c.text("device sim/hexapod/m2"), "device sim/hexapod/m2");
  EXPECT_EQ(c.text("read z"), "z = 3.000000 mm VALID");
  // An explicit device still wins over the selection.
  EXPECT_EQ(c.request(R"({"id":2,"op":"read","device":"sim/hexapod/m1","attrs":["z"]})")["values"]["z"]["value"], 0.0);
  EXPECT_EQ(c.request(R"({"id":3,"op":"list"})")["devices"].size(), 2u);
  // The selection belongs to the connection.
  LineClient other(f.port());
  EXPECT_THAT(other.text("read z"), StartsWith("ERROR UNKNOWN_DEVICE"));
}

TEST(ServerClients, FiftyClientsAtOnce) {
  server::ServerOptions options;
  options.max_sessions_per_address = 64;  // all fifty come from one address, 127.0.0.1
  ServerFixture f(options);
  constexpr int kClients = 50;
  constexpr int kRequests = 20;
  std::vector<std::unique_ptr<LineClient>> clients;
  for (int i = 0; i < kClients; ++i) {
    clients.push_back(std::make_unique<LineClient>(f.port()));
    ASSERT_TRUE(clients.back()->connected());
  }
  std::atomic<int> good{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < kClients; ++i) {
    threads.emplace_back([&, i] {
      LineClient& c = *clients[i];
      for (int k = 0; k < kRequests; ++k) {
        const int id = i * 1000 + k;
        if (k % 2 == 0) {
          const Json reply = c.request(fmt::format(R"({{"id":{},"op":"read","attrs":["x"]}})", id));
          if (reply["id"] == id && reply["ok"] == true) ++good;
        } else {
          if (c.text("read y") == "y = 0.000000 mm VALID") ++good;
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(good.load(), kClients * kRequests);
  EXPECT_EQ(f.server->stats().sessions_active, static_cast<std::uint64_t>(kClients));
}

TEST(ServerClients, PipelinedRequestsAreAnsweredInOrder) {
  ServerFixture f;
  LineClient c(f.port());
  std::string burst;
  for (int i = 0; i < 500; ++i) burst += fmt::format(R"({{"id":{},"op":"read","attrs":["z"]}})", i) + "\n";
  ASSERT_TRUE(c.send(burst));
  for (int i = 0; i < 500; ++i) {
    const Json reply = c.next_reply();
    ASSERT_EQ(reply["id"], i) << reply;
  }
}

TEST(ServerClients, InputEndedStillGetsItsAnswers) {
  ServerFixture f;
  LineClient c(f.port());
  c.send("read z\nping");  // the last line has no newline: the end of input ends it
  c.end_input();
  EXPECT_EQ(c.read_line(), "z = 0.000000 mm VALID");
  EXPECT_EQ(c.read_line(), "pong");
  EXPECT_TRUE(c.wait_closed());
}

}  // namespace
}  // namespace hexapod::test
