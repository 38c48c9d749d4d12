// The text console: every verb, every error, the reply and event texts.
#include "hexapod/protocol/text_console.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <algorithm>
#include <limits>

namespace hexapod::protocol {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

// A device's commands as the parser sees them: one of each kind of argument. (Which
// verbs the hexapod declares is its schema's test: tests/devices/schema_test.cpp.)
const std::vector<dev::CommandInfo>& commands() {
  using dev::ArgType;
  static const std::vector<dev::CommandInfo> all = {
      {.name = "MoveTo", .description = "absolute move", .arg = ArgType::AxisValues, .verb = "move"},
      {.name = "MoveRelative", .description = "relative move", .arg = ArgType::AxisValues, .verb = "mvr"},
      {.name = "CheckMove", .description = "reachable?", .arg = ArgType::AxisValues, .verb = "check"},
      {.name = "Stop", .description = "stop", .stops = true, .verb = "stop"},
      {.name = "Abort", .description = "abort", .stops = true, .verb = "abort"},
      {.name = "Home", .description = "home", .verb = "home"},
      {.name = "Init", .description = "init", .verb = "init"},
      {.name = "On", .description = "on", .verb = "on"},
      {.name = "Off", .description = "off", .verb = "off"},
      {.name = "SetPivot", .description = "pivot", .arg = ArgType::Doubles, .arg_count = 3, .verb = "pivot"},
      {.name = "InjectFault", .description = "fault", .arg = ArgType::Object, .verb = "inject"},
      {.name = "SavePosition", .description = "store", .arg = ArgType::NameAndAxisValues, .verb = "save"},
      {.name = "AdoptPosition", .description = "no verb"},
  };
  return all;
}

Request parse_ok(std::string_view line) {
  Decoded decoded = parse_text(line, commands());
  EXPECT_TRUE(decoded.ok()) << line << " -> " << (decoded.error ? decoded.error->desc : "");
  EXPECT_EQ(decoded.request.form, Form::Text);
  return decoded.request;
}

dev::Error parse_error(std::string_view line) {
  Decoded decoded = parse_text(line, commands());
  EXPECT_FALSE(decoded.ok()) << line;
  return decoded.error.value_or(dev::Error{});
}

// ---- verbs ------------------------------------------------------------------------

TEST(TextParse, Read) {
  const Request one = parse_ok("read z");
  EXPECT_EQ(one.op, Op::Read);
  EXPECT_EQ(one.attrs, std::vector<std::string>{"z"});
  EXPECT_EQ(parse_ok("read x  y\tz").attrs, (std::vector<std::string>{"x", "y", "z"}));
  EXPECT_TRUE(parse_ok("read").attrs.empty());
  EXPECT_EQ(parse_ok("READ theta").attrs, std::vector<std::string>{"theta"});  // keywords ignore case, names do not
}

TEST(TextParse, WriteNumbersArraysAndWords) {
  const Request w = parse_ok("write z 0.2");
  EXPECT_EQ(w.op, Op::Write);
  EXPECT_EQ(w.attr, "z");
  EXPECT_EQ(w.value, Json(0.2));
  EXPECT_EQ(parse_ok("write z -3").value, Json(-3));
  EXPECT_EQ(parse_ok("write z +1.5").value, Json(1.5));
  EXPECT_EQ(parse_ok("write position 0 0 1 0 0 0").value, (Json{0.0, 0.0, 1.0, 0.0, 0.0, 0.0}));
  EXPECT_EQ(parse_ok("write position [0,0,1,0,0,0]").value, (Json{0, 0, 1, 0, 0, 0}));
  EXPECT_EQ(parse_ok("write enabled true").value, Json(true));
  EXPECT_EQ(parse_ok("write label hello world").value, Json("hello world"));
  EXPECT_EQ(parse_ok("write label \"quoted\"").value, Json("quoted"));
}

TEST(TextParse, WriteRefusesNonFiniteNumbers) {
  for (const char* line : {"write z nan", "write z NaN", "write z -nan", "write z inf", "write z -Infinity"}) {
    const dev::Error e = parse_error(line);
    EXPECT_EQ(e.reason, dev::reason::kInvalidValue) << line;
    EXPECT_THAT(e.desc, StartsWith("z = '")) << line;
    EXPECT_THAT(e.desc, HasSubstr("is not a finite number")) << line;
  }
  const dev::Error huge = parse_error("write z 1e999");
  EXPECT_EQ(huge.reason, dev::reason::kInvalidValue);
  EXPECT_THAT(huge.desc, HasSubstr("out of the range"));
  EXPECT_EQ(parse_error("write position 0 0 nan 0 0 0").reason, dev::reason::kInvalidValue);
}

TEST(TextParse, WriteUsage) {
  EXPECT_EQ(parse_error("write").desc, "usage: write ATTR VALUE");
  EXPECT_EQ(parse_error("write z").desc, "usage: write ATTR VALUE");
}

TEST(TextParse, MoveMvrCheck) {
  const Request move = parse_ok("move x=1 z=-2");
  EXPECT_EQ(move.op, Op::Command);
  EXPECT_EQ(move.name, "MoveTo");
  EXPECT_EQ(move.arg, (Json{{"x", 1}, {"z", -2}}));
  const Request mvr = parse_ok("mvr z=0.01");
  EXPECT_EQ(mvr.name, "MoveRelative");
  EXPECT_EQ(mvr.arg, (Json{{"z", 0.01}}));
  const Request check = parse_ok("check x=1, theta=0.5");
  EXPECT_EQ(check.name, "CheckMove");
  EXPECT_EQ(check.arg, (Json{{"x", 1}, {"theta", 0.5}}));
  // Without axes a check asks nothing: the usage, as `move` gives.
  EXPECT_EQ(parse_error("check").desc, "usage: check AXIS=VALUE... (axes x y z theta phi psi)");
  EXPECT_EQ(parse_ok("MOVE X=1").arg, (Json{{"X", 1}}));
}

TEST(TextParse, MoveErrors) {
  EXPECT_THAT(parse_error("move").desc, StartsWith("usage: move AXIS=VALUE"));
  EXPECT_THAT(parse_error("move x").desc, HasSubstr("'x' is not NAME=VALUE"));
  EXPECT_THAT(parse_error("move x=").desc, HasSubstr("is not NAME=VALUE"));
  EXPECT_THAT(parse_error("move =1").desc, HasSubstr("is not NAME=VALUE"));
  EXPECT_EQ(parse_error("move x=1 x=2").desc, "'x' is given twice");
  const dev::Error nan = parse_error("move z=nan");
  EXPECT_EQ(nan.reason, dev::reason::kInvalidValue);
  EXPECT_EQ(nan.desc, "z = 'nan' is not a finite number");
}

TEST(TextParse, MotorVerbsWithoutArguments) {
  const std::pair<const char*, const char*> verbs[] = {{"stop", "Stop"}, {"abort", "Abort"}, {"home", "Home"},
                                                       {"init", "Init"}, {"on", "On"},       {"off", "Off"}};
  for (const auto& [verb, command] : verbs) {
    const Request r = parse_ok(verb);
    EXPECT_EQ(r.op, Op::Command) << verb;
    EXPECT_EQ(r.name, command);
    EXPECT_TRUE(r.arg.is_null());
  }
  EXPECT_EQ(parse_error("stop now").desc, "stop takes no arguments");
}

TEST(TextParse, StateStatus) {
  EXPECT_EQ(parse_ok("state").op, Op::State);
  EXPECT_EQ(parse_ok("status").op, Op::Status);
}

TEST(TextParse, Watch) {
  const Request periodic = parse_ok("watch z");
  EXPECT_EQ(periodic.op, Op::Subscribe);
  EXPECT_TRUE(periodic.watch);
  EXPECT_EQ(periodic.subscription.kind, EventKind::Periodic);
  EXPECT_DOUBLE_EQ(periodic.subscription.period, 1.0);
  const Request fast = parse_ok("watch x z 0.2");
  EXPECT_EQ(fast.attrs, (std::vector<std::string>{"x", "z"}));
  EXPECT_DOUBLE_EQ(fast.subscription.period, 0.2);
  const Request change = parse_ok("watch z change abs=0.001 rel=5");
  EXPECT_EQ(change.subscription.kind, EventKind::Change);
  EXPECT_DOUBLE_EQ(change.subscription.abs_change.value(), 0.001);
  EXPECT_DOUBLE_EQ(change.subscription.rel_change.value(), 5.0);
  EXPECT_EQ(parse_ok("watch z abs=0.5").subscription.kind, EventKind::Change);
}

TEST(TextParse, WatchErrors) {
  EXPECT_THAT(parse_error("watch").desc, StartsWith("usage: watch ATTR"));
  EXPECT_THAT(parse_error("watch 0.5").desc, StartsWith("usage: watch ATTR"));
  EXPECT_EQ(parse_error("watch z 0").reason, dev::reason::kInvalidValue);
  EXPECT_EQ(parse_error("watch z nan").reason, dev::reason::kInvalidValue);
  EXPECT_EQ(parse_error("watch z 99999").reason, dev::reason::kInvalidValue);
  EXPECT_EQ(parse_error("watch z abs=-1").reason, dev::reason::kInvalidValue);
  EXPECT_EQ(parse_error("watch z abs=x").reason, dev::reason::kInvalidValue);
}

TEST(TextParse, Unwatch) {
  const Request r = parse_ok("unwatch");
  EXPECT_EQ(r.op, Op::Unsubscribe);
  EXPECT_TRUE(r.all);
  EXPECT_TRUE(r.watch);
}

TEST(TextParse, GenericCommand) {
  const Request json = parse_ok(R"(cmd SetPivot {"x":0,"y":0,"z":10})");
  EXPECT_EQ(json.op, Op::Command);
  EXPECT_EQ(json.name, "SetPivot");
  EXPECT_EQ(json.arg, (Json{{"x", 0}, {"y", 0}, {"z", 10}}));
  EXPECT_EQ(parse_ok("cmd SetPivot x=0 y=0 z=10").arg, (Json{{"x", 0}, {"y", 0}, {"z", 10}}));
  EXPECT_EQ(parse_ok("cmd Wait 2.5").arg, Json(2.5));
  EXPECT_TRUE(parse_ok("cmd Init").arg.is_null());
  EXPECT_THAT(parse_error("cmd").desc, StartsWith("usage: cmd NAME"));
  EXPECT_EQ(parse_error("cmd Wait nan").reason, dev::reason::kInvalidValue);
}

TEST(TextParse, InfoListDevicePingStatsHelpQuit) {
  EXPECT_EQ(parse_ok("info").op, Op::Info);
  EXPECT_EQ(parse_ok("info z MoveTo").attrs, (std::vector<std::string>{"z", "MoveTo"}));
  EXPECT_EQ(parse_ok("list").op, Op::List);
  const Request device = parse_ok("device sim/hexapod/m3");
  EXPECT_EQ(device.op, Op::Select);
  EXPECT_EQ(device.device, "sim/hexapod/m3");
  EXPECT_EQ(parse_ok("device").device, "");
  EXPECT_EQ(parse_error("device a b").desc, "usage: device [NAME]");
  EXPECT_EQ(parse_ok("ping").op, Op::Ping);
  EXPECT_EQ(parse_ok("stats").op, Op::Stats);
  EXPECT_EQ(parse_ok("help").op, Op::Help);
  EXPECT_EQ(parse_ok("?").op, Op::Help);
  EXPECT_EQ(parse_ok("quit").op, Op::Quit);
  EXPECT_EQ(parse_ok("exit").op, Op::Quit);
}

TEST(TextParse, UnknownVerbAndBlankLine) {
  const dev::Error unknown = parse_error("fly z=1");
  EXPECT_EQ(unknown.reason, dev::reason::kBadRequest);
  EXPECT_EQ(unknown.desc, "unknown command 'fly'; type help");
  // A blank line is not an error to answer: its reason is empty.
  EXPECT_EQ(parse_error("   ").reason, "");
  EXPECT_EQ(parse_error("").reason, "");
}

TEST(TextValue, Forms) {
  EXPECT_EQ(parse_text_value("42").value(), Json(42));
  EXPECT_TRUE(parse_text_value("42").value().is_number_integer());
  EXPECT_EQ(parse_text_value(" .5 ").value(), Json(0.5));
  EXPECT_EQ(parse_text_value("1e-3").value(), Json(0.001));
  EXPECT_EQ(parse_text_value("false").value(), Json(false));
  EXPECT_EQ(parse_text_value("abc").value(), Json("abc"));
  EXPECT_EQ(parse_text_value("1 2 x").value(), Json("1 2 x"));
  EXPECT_EQ(parse_text_value("").error().reason, dev::reason::kBadRequest);
}

// ---- replies and events -----------------------------------------------------------

TEST(TextFormat, ErrorLine) {
  const Request request = parse_ok("check z=100");
  const Reply reply = error_reply(request, {dev::reason::kOutOfRange, "z = 100 mm is above the maximum 40 mm"});
  EXPECT_EQ(format_text_reply(request, reply), "ERROR OUT_OF_RANGE: z = 100 mm is above the maximum 40 mm");
  EXPECT_EQ(encode_reply(request, reply), "ERROR OUT_OF_RANGE: z = 100 mm is above the maximum 40 mm\n");
}

TEST(TextFormat, ReadUsesUnitAndFormat) {
  const Request request = parse_ok("read z theta");
  Reply reply = ok_reply(request);
  reply.body["values"]["z"] = OrderedJson{{"value", 0.2}, {"w_value", 0.2}, {"quality", "VALID"}, {"time", 1.0}};
  reply.body["values"]["theta"] = OrderedJson{{"value", -0.0125}, {"w_value", 0.0}, {"quality", "CHANGING"}, {"time", 1.0}};
  reply.text_meta = {{"z", {{"unit", "mm"}, {"format", "%.4f"}}}, {"theta", {{"unit", "deg"}, {"format", "%.3e"}}}};
  EXPECT_EQ(format_text_reply(request, reply), "z = 0.2000 mm VALID\ntheta = -1.250e-02 deg CHANGING");
}

TEST(TextFormat, ReadArraysAndWords) {
  const Request request = parse_ok("read position State");
  Reply reply = ok_reply(request);
  reply.body["values"]["position"] = OrderedJson{{"value", {0.0, 1.5}}, {"w_value", nullptr}, {"quality", "VALID"}, {"time", 1.0}};
  reply.body["values"]["State"] = OrderedJson{{"value", "ON"}, {"w_value", nullptr}, {"quality", "VALID"}, {"time", 1.0}};
  reply.text_meta = {{"position", {{"unit", "mm"}, {"format", "%.1f"}}}};
  EXPECT_EQ(format_text_reply(request, reply), "position = [0.0, 1.5] mm VALID\nState = ON VALID");
}

TEST(TextFormat, CommandResults) {
  const Request move = parse_ok("move z=1");
  EXPECT_EQ(format_text_reply(move, ok_reply(move)), "OK");
  const Request check = parse_ok("check z=100");
  Reply unreachable = ok_reply(check);
  unreachable.body["result"] = OrderedJson{{"reachable", false}, {"reasons", {"z = 100 mm is above the maximum 40 mm", "leg 3 too long"}}};
  EXPECT_EQ(format_text_reply(check, unreachable), "unreachable\n  z = 100 mm is above the maximum 40 mm\n  leg 3 too long");
  Reply reachable = ok_reply(check);
  reachable.body["result"] = OrderedJson{{"reachable", true}, {"reasons", OrderedJson::array()}};
  EXPECT_EQ(format_text_reply(check, reachable), "reachable");
  Reply timed = ok_reply(check);
  timed.body["result"] = OrderedJson{{"reachable", true}, {"reasons", OrderedJson::array()}, {"can_start_now", true},
                                     {"duration_s", 4.7212}};
  EXPECT_EQ(format_text_reply(check, timed), "reachable, 4.72 s");
  Reply busy = ok_reply(check);
  busy.body["result"] = OrderedJson{{"reachable", true}, {"reasons", OrderedJson::array()}, {"can_start_now", false},
                                    {"refusal", "a move is in progress"}};
  EXPECT_EQ(format_text_reply(check, busy), "reachable, but not now: a move is in progress");
  const Request cmd = parse_ok("cmd Version");
  Reply version = ok_reply(cmd);
  version.body["result"] = "1.2";
  EXPECT_EQ(format_text_reply(cmd, version), "1.2");
}

TEST(TextFormat, StateStatusSelectPingQuitWrite) {
  Reply reply;
  reply.body = OrderedJson{{"device", "sim/hexapod/m3"}, {"state", "MOVING"}, {"status", "moving to z = 1 mm"}};
  EXPECT_EQ(format_text_reply(parse_ok("state"), reply), "MOVING");
  EXPECT_EQ(format_text_reply(parse_ok("status"), reply), "moving to z = 1 mm");
  EXPECT_EQ(format_text_reply(parse_ok("device sim/hexapod/m3"), reply), "device sim/hexapod/m3");
  EXPECT_EQ(format_text_reply(parse_ok("ping"), Reply{}), "pong");
  EXPECT_EQ(format_text_reply(parse_ok("quit"), Reply{}), "bye");
  EXPECT_EQ(format_text_reply(parse_ok("write z 1"), Reply{}), "OK");
}

TEST(TextFormat, WatchReplyAndEvent) {
  const Request watch = parse_ok("watch z 0.5");
  Reply reply = ok_reply(watch);
  reply.body["sub"] = 3;
  EXPECT_EQ(format_text_reply(watch, reply), "watching z every 0.5 s (sub 3); any line stops it");
  Event event{.kind = EventKind::Periodic,
              .sub = 3,
              .device = "d/f/m",
              .attr = "z",
              .reading = dev::AttributeReading{Json(0.25), Json(0.2), dev::Quality::CHANGING, 1765000000.123},
              .error = std::nullopt,
              .unit = "mm",
              .format = "%.3f"};
  // 1765000000 s after the epoch is 05:46:40 UTC.
  EXPECT_EQ(format_text_event(event), "05:46:40.123 z = 0.250 mm CHANGING");
  event.reading.reset();
  event.error = dev::Error{dev::reason::kDriveError, "no answer"};
  EXPECT_EQ(encode_event(Form::Text, event), "ERROR DRIVE_ERROR: z: no answer\n");
}

TEST(TextParse, Wait) {
  const Request plain = parse_ok("wait");
  EXPECT_EQ(plain.op, Op::Wait);
  EXPECT_EQ(plain.timeout, kDefaultWaitTimeout);
  EXPECT_EQ(parse_ok("WAIT 12.5").timeout, 12.5);
  EXPECT_EQ(parse_error("wait soon").desc, "'soon' is not a number of seconds; usage: wait [TIMEOUT_S]   (default 300 s)");
  EXPECT_EQ(parse_error("wait 1 2").reason, dev::reason::kBadRequest);
  for (const char* bad : {"0", "-1", "nan", "inf", "1e999", "86401"}) {
    const dev::Error e = parse_error(fmt::format("wait {}", bad));
    EXPECT_EQ(e.reason, dev::reason::kInvalidValue) << bad;
    EXPECT_EQ(e.desc, fmt::format("wait timeout '{}' s is outside (0, 86400] s", bad));
  }
}

TEST(TextFormat, WaitShowsStateAndStatus) {
  const Request wait = parse_ok("wait 10");
  Reply done = ok_reply(wait);
  done.body["device"] = "sim/hexapod/m3";
  done.body["state"] = "ON";
  done.body["status"] = "move complete in 4.8 s";
  done.body["waited_s"] = 4.8;
  EXPECT_EQ(format_text_reply(wait, done), "ON move complete in 4.8 s");
  const Reply late = error_reply(wait, {dev::reason::kTimeout, "sim/hexapod/m3 still MOVING after 10 s"});
  EXPECT_EQ(format_text_reply(wait, late), "ERROR TIMEOUT: sim/hexapod/m3 still MOVING after 10 s");
}

TEST(TextFormat, Numbers) {
  EXPECT_EQ(format_number(0.2, "%.6f"), "0.200000");
  EXPECT_EQ(format_number(1234.5, "%.2e"), "1.23e+03");
  EXPECT_EQ(format_number(0.5, "%g"), "0.5");
  EXPECT_EQ(format_number(0.1, ""), "0.1");
  EXPECT_EQ(format_number(0.1, "%s%s%n"), "0.1");  // never handed to printf
  EXPECT_EQ(format_number(std::numeric_limits<double>::quiet_NaN(), "%.3f"), "nan");
}

TEST(TextFormat, GotoPositionSaysWhenItWasConverted) {
  const Request go = parse_ok("cmd GotoPosition in-beam");
  Reply reply = ok_reply(go);
  reply.body["result"] = OrderedJson{{"message", "moving to (0.0000, 0.0000, -27.0000 mm, 0, 0, 0 deg) in 1.2 s"},
                                     {"duration_s", 1.2},
                                     {"converted", "saved in other frames: the same place of the platform, now "
                                                   "[0.0,0.0,-27.0,0.0,0.0,0.0] in the present frames"}};
  EXPECT_EQ(format_text_reply(go, reply),
            "OK moving to (0.0000, 0.0000, -27.0000 mm, 0, 0, 0 deg) in 1.2 s; saved in other frames: the same place "
            "of the platform, now [0.0,0.0,-27.0,0.0,0.0,0.0] in the present frames");
  reply.body["result"].erase("converted");  // saved in the present frames: nothing to say
  EXPECT_EQ(format_text_reply(go, reply), "OK moving to (0.0000, 0.0000, -27.0000 mm, 0, 0, 0 deg) in 1.2 s");
}

// What a person reads has no binary noise: 30 deg through radians is 29.999999999999996,
// a set point 0.2 mm below -1.6 is -1.8000000000000003 (JSON replies keep every digit).
TEST(TextFormat, NumbersForPeopleCarryNoFloatNoise) {
  EXPECT_EQ(text_number(29.999999999999996), "30");
  EXPECT_EQ(text_number(-1.8000000000000003), "-1.8");
  EXPECT_EQ(text_number(0.000649), "0.000649");
  EXPECT_EQ(text_number(1797185209.8531234), "1797185209.8531234");
  EXPECT_EQ(text_number(-1e-13), "0");
  EXPECT_EQ(text_number(2e20), "2e+20");
  EXPECT_EQ(format_number(29.999999999999996, ""), "30");
  // A JSON attribute read at the console, and a command's object result (Reach).
  const Request read = parse_ok("read positions");
  Reply reply = ok_reply(read);
  reply.body["values"]["positions"] =
      OrderedJson{{"value", {{"b", {{"pose", {0.0, -1.8000000000000003, 0.0, 0.0, 0.0, 29.999999999999996}}}}}},
                  {"w_value", nullptr}, {"quality", "VALID"}, {"time", 1.0}};
  reply.text_meta = {{"positions", {{"unit", ""}, {"format", "%.6f"}}}};
  EXPECT_EQ(format_text_reply(read, reply), "positions = {\"b\":{\"pose\":[0,-1.8,0,0,0,30]}} VALID");
  const Request reach = parse_ok("cmd Reach");
  Reply reached = ok_reply(reach);
  reached.body["result"] = OrderedJson{{"z", {-1.8000000000000003, 40.0}}, {"psi", {-31.999999000000003, -28.0}}};
  EXPECT_EQ(format_text_reply(reach, reached), "{\"z\":[-1.8,40],\"psi\":[-31.999999,-28]}");
}

TEST(TextFormat, LegErrorsInMicrometresAtOneNanometre) {
  const Request read = parse_ok("read leg_errors");
  Reply reply = ok_reply(read);
  reply.body["values"]["leg_errors"] =
      OrderedJson{{"value", {-0.003632743692105587, 0.0, 12.3456789, 0.0, 0.0, -0.0004}}, {"w_value", nullptr},
                  {"quality", "VALID"}, {"time", 1.0}};
  reply.text_meta = {{"leg_errors", {{"unit", "um"}, {"format", "%.6f"}}}};
  EXPECT_EQ(format_text_reply(read, reply), "leg_errors = [-0.004, 0.000, 12.346, 0.000, 0.000, 0.000] um VALID");
  Event event{.kind = EventKind::Change, .sub = 1, .device = "d/f/m", .attr = "leg_errors",
              .reading = dev::AttributeReading{Json({0.0123456, 0, 0, 0, 0, 0}), Json(), dev::Quality::VALID, 1765000000.0},
              .error = std::nullopt, .unit = "um", .format = "%.6f"};
  EXPECT_EQ(format_text_event(event), "05:46:40.000 leg_errors = [0.012, 0.000, 0.000, 0.000, 0.000, 0.000] um VALID");
}

// The verbs each help line starts with ("  move AXIS=VALUE...   MoveTo: ...").
std::vector<std::string> verbs_in_help(const std::string& help) {
  std::vector<std::string> verbs;
  std::size_t start = 0;
  while (start < help.size()) {
    std::size_t end = help.find('\n', start);
    if (end == std::string::npos) end = help.size();
    const std::string line = help.substr(start, end - start);
    start = end + 1;
    if (line.rfind("  ", 0) != 0) continue;
    const std::string verb = line.substr(2, line.find(' ', 2) - 2);
    if (std::find(verbs.begin(), verbs.end(), verb) == verbs.end()) verbs.push_back(verb);
  }
  return verbs;
}

TEST(TextFormat, HelpListsExactlyTheVerbsThatDecode) {
  const std::vector<std::string> verbs = text_verbs(commands());
  EXPECT_EQ(verbs_in_help(text_help(commands())), verbs);
  // The device's verbs come first, in its order; a command without a verb has none.
  for (std::size_t i = 0; i < 11; ++i) EXPECT_EQ(verbs[i], commands()[i].verb);
  EXPECT_THAT(text_help(commands()), HasSubstr("MoveTo: absolute move"));
  EXPECT_THAT(text_help(commands()), Not(HasSubstr("AdoptPosition")));
  // Every verb listed decodes as something other than an unknown command.
  for (const auto& verb : verbs) {
    const Decoded decoded = parse_text(verb, commands());
    if (!decoded.ok()) {
      EXPECT_THAT(decoded.error->desc, Not(HasSubstr("unknown command"))) << verb;
    }
  }
  // Without a device, only the console's own verbs: a device verb is unknown.
  EXPECT_EQ(verbs_in_help(text_help({})), text_verbs({}));
  EXPECT_THAT(text_help({}), HasSubstr("select a device"));
  EXPECT_EQ(parse_text("move x=1", {}).error->desc, "unknown command 'move'; type help");
}

TEST(TextParse, FramesLimitsAndPositions) {
  EXPECT_EQ(parse_ok("frame").attrs, (std::vector<std::string>{"user_frame", "object_frame"}));
  const Request user = parse_ok("frame user 0 0 25 0 0.11459 0");
  EXPECT_EQ(user.op, Op::Write);
  EXPECT_EQ(user.attr, "user_frame");
  EXPECT_EQ(user.value, (Json{0, 0, 25, 0, 0.11459, 0}));
  EXPECT_EQ(parse_ok("frame OBJECT 1 2 3 4 5 6").attr, "object_frame");
  EXPECT_THAT(parse_error("frame tool 1 2 3 4 5 6").desc, StartsWith("usage: frame"));
  EXPECT_THAT(parse_error("frame user 1 2 3").desc, StartsWith("usage: frame"));
  EXPECT_EQ(parse_ok("limits").attrs, std::vector<std::string>{"user_limits"});
  const Request limits = parse_ok(R"(limits {"z": [-1, 1]})");
  EXPECT_EQ(limits.attr, "user_limits");
  EXPECT_EQ(limits.value, (Json{{"z", {-1, 1}}}));
  EXPECT_EQ(parse_ok("limits none").value, Json::object());
  EXPECT_THAT(parse_error("limits 3").desc, StartsWith("usage: limits"));
  EXPECT_EQ(parse_ok("positions").attrs, std::vector<std::string>{"positions"});
}

TEST(TextParse, EachKindOfCommandArgument) {
  const Request pivot = parse_ok("pivot 0 0 10");
  EXPECT_EQ(pivot.name, "SetPivot");
  EXPECT_EQ(pivot.arg, (Json{0, 0, 10}));
  EXPECT_EQ(parse_error("pivot").desc, "usage: pivot V1 V2 V3");
  const Request inject = parse_ok("inject leg=2 fault=stall");
  EXPECT_EQ(inject.name, "InjectFault");
  EXPECT_EQ(inject.arg, (Json{{"leg", 2}, {"fault", "stall"}}));
  EXPECT_EQ(parse_ok(R"(inject {"fault":"clear"})").arg, (Json{{"fault", "clear"}}));
  EXPECT_TRUE(parse_ok("inject").arg.is_null());
}

// Issue 24 item 15: what help shows is what is parsed, and every word typed is taken.
TEST(TextParse, ANameAndAxisValuesTakeEveryWordTyped) {
  EXPECT_THAT(text_help(commands()), HasSubstr("save NAME [AXIS=VALUE...] | JSON"));
  const Request named = parse_ok("save in-beam");
  EXPECT_EQ(named.name, "SavePosition");
  EXPECT_EQ(named.arg, Json("in-beam"));
  const Json with_pose = {{"name", "b"}, {"pose", {{"x", -0.5}, {"z", 2}}}};
  EXPECT_EQ(parse_ok("save b x=-0.5 z=2").arg, with_pose);
  EXPECT_EQ(parse_ok("save name=b x=-0.5 z=2").arg, with_pose);
  EXPECT_EQ(parse_ok("save z=2 name=b").arg, (Json{{"name", "b"}, {"pose", {{"z", 2}}}}));
  EXPECT_EQ(parse_ok(R"(save {"name":"q","pose":{"z":5}})").arg, (Json{{"name", "q"}, {"pose", {{"z", 5}}}}));
  EXPECT_THAT(parse_error("save").desc, StartsWith("usage: save NAME [AXIS=VALUE...]"));
  EXPECT_THAT(parse_error("save z=2").desc, StartsWith("the name comes first"));
  EXPECT_THAT(parse_error("save b z=2 x").desc, HasSubstr("'x' is not NAME=VALUE"));
  EXPECT_EQ(parse_error("save b z=nan").reason, dev::reason::kInvalidValue);
}

}  // namespace
}  // namespace hexapod::protocol
