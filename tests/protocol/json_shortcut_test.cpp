// decode_json's shortcut for the commonest requests, and encode_json_reply's field by
// field writing, against the general paths they stand in for: the same Request and the
// same error for every line, the same bytes for every reply.
#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "hexapod/protocol/json_codec.hpp"

namespace hexapod::protocol {
namespace {

// Every field of two decodings, for a message that says which differ.
std::string difference(const Decoded& a, const Decoded& b) {
  const Request& x = a.request;
  const Request& y = b.request;
  std::string out;
  const auto field = [&out](bool same, const char* name) {
    if (!same) out += std::string(out.empty() ? "" : ", ") + name;
  };
  field(a.ok() == b.ok(), "ok");
  field(!a.error || !b.error || (a.error->reason == b.error->reason && a.error->desc == b.error->desc), "error");
  field(x.id == y.id && x.id.type() == y.id.type() && x.id.dump() == y.id.dump(), "id");
  field(x.form == y.form, "form");
  field(x.verb == y.verb, "verb");
  field(x.op == y.op, "op");
  field(x.device == y.device, "device");
  field(x.attrs == y.attrs, "attrs");
  field(x.attr == y.attr && x.value == y.value && x.name == y.name && x.arg == y.arg, "write/command fields");
  field(x.sub == y.sub && x.all == y.all && x.watch == y.watch && x.token == y.token && x.timeout == y.timeout,
        "other fields");
  return out;
}

void expect_same_as_parser(const std::string& line) {
  const Decoded fast = decode_json(line);
  const Decoded parsed = decode_json_parsed(line);
  EXPECT_EQ(difference(fast, parsed), "") << line;
}

TEST(JsonShortcut, AgreesWithTheParserOnTheCommonRequestsAndTheirCorners) {
  for (const std::string line : {
           R"({"id":1,"op":"read","attrs":["z"]})",
           R"({"id":1,"op":"read","device":"sim/hexapod/m3","attrs":["x","y","z"]})",
           R"(  { "op" : "read" , "attr" : "z" , "attrs" : [ "x" ] , "id" : "a-b" }  )",
           "{\t\"op\":\"ping\",\r\n\"id\":7}",
           R"({"op":"ping"})", R"({"op":"state","device":""})", R"({"op":"status","id":-3})",
           R"({"op":"info","attrs":[]})", R"({"op":"list"})", R"({"op":"read"})",
           R"({"id":-0,"op":"ping"})", R"({"id":0,"op":"ping"})", R"({"id":999999999999999999,"op":"ping"})",
           R"({"id":9999999999999999999,"op":"ping"})", R"({"id":99999999999999999999,"op":"ping"})",
           R"({"id":01,"op":"ping"})", R"({"id":1.5,"op":"ping"})", R"({"id":1e3,"op":"ping"})", R"({"id":-,"op":"ping"})",
           R"({"id":null,"op":"ping"})", R"({"id":true,"op":"ping"})", R"({"id":{"a":1},"op":"ping"})",
           R"({"id":"\u00e9","op":"ping"})", "{\"id\":\"\xc3\xa9\",\"op\":\"ping\"}", "{\"id\":\"\xff\",\"op\":\"ping\"}",
           R"({"op":"read","attrs":["z",""]})", R"({"op":"read","attr":""})", R"({"op":"read","attrs":"z"})",
           R"({"op":"read","attrs":[1]})", R"({"op":"ping","attrs":[1]})", R"({"op":"ping","attrs":["z"]})",
           R"({"op":"read","op":"ping"})", R"({"op":"read","attrs":["z"],"attrs":["x"]})", R"({"op":""})",
           R"({"op":"fly"})", R"({"op":"write","attr":"z","value":1})", R"({"op":"subscribe","attr":"z"})",
           R"({"op":"read","attrs":["z"],"extra":1})", R"({"op":"read","device":null})", R"({"op":"ping",})",
           R"({"op":"ping"}x)", R"({"op":"ping"} {})", R"({"op":"ping")", R"({"op" "ping"})", R"({})", R"({"id":1})",
           R"({"op":"read","attrs":["z"]])", R"({"op":"read","attrs":["z",]})", R"({"op":"Read"})", "{\"op\":\"ping\x01\"}",
       })
    expect_same_as_parser(line);
}

// Lines assembled at random from the pieces of the common requests, right and wrong.
TEST(JsonShortcut, AgreesWithTheParserOnGeneratedLines) {
  const std::vector<std::string> pieces = {
      R"("id":1)", R"("id":-12)", R"("id":"x")", R"("id":007)", R"("id":2.0)", R"("op":"read")", R"("op":"ping")",
      R"("op":"state")", R"("op":"info")", R"("op":"list")", R"("op":"write")", R"("device":"sim/hexapod/m3")",
      R"("device":"")", R"("attr":"z")", R"("attr":"")", R"("attrs":["z"])", R"("attrs":["x","y"])", R"("attrs":[])",
      R"("attrs":[""])", R"("attrs":"z")", R"("value":1)", R"("other":[1,{}])", " ", ",", ":", "\"", "[", "]", "{", "}"};
  std::mt19937 rng(25);
  std::uniform_int_distribution<std::size_t> pick(0, pieces.size() - 1), count(0, 5), noise(0, 9);
  for (int n = 0; n < 20000; ++n) {
    std::string line = "{";
    const std::size_t fields = count(rng);
    for (std::size_t k = 0; k < fields; ++k) {
      if (k > 0) line += noise(rng) == 0 ? "" : ",";
      line += pieces[pick(rng)];
    }
    line += noise(rng) == 0 ? "" : "}";
    expect_same_as_parser(line);
  }
}

// What encode_json_reply wrote before it wrote field by field: one object, dumped.
std::string dumped_as_one_object(const Reply& reply) {
  OrderedJson out = OrderedJson::object();
  out["id"] = OrderedJson(reply.id);
  out["ok"] = !reply.error.has_value();
  if (reply.error) {
    out["error"] = OrderedJson{{"reason", reply.error->reason}, {"desc", reply.error->desc}};
  } else if (reply.body.is_object()) {
    for (const auto& [key, value] : reply.body.items()) out[key] = value;
  }
  return dump_json(out);
}

TEST(JsonShortcut, RepliesWrittenFieldByFieldAreTheBytesOfTheWholeObject) {
  std::vector<Reply> replies(9);
  replies[0].id = 1;
  replies[0].body["values"] = {{"z", {{"value", 0.1 + 0.2}, {"w_value", 0.0}, {"quality", "VALID"}, {"time", 1765000000.123}}}};
  replies[1].id = "text \"quoted\" \xc3\xa9";
  replies[1].body["pong"] = true;
  replies[1].body["time"] = 1765000000.5;
  replies[2].id = Json{{"b", 1}, {"a", {1, 2}}};
  replies[3].body["nan"] = std::nan("");
  replies[3].body["bad utf8"] = std::string("\xff\xfe");
  replies[4].body["id"] = "a body that names id";
  replies[5].body["ok"] = false;
  replies[6].body["k\"ey"] = 1;
  replies[6].body["\xc3\xa9"] = 2;
  replies[7].id = -5;
  replies[7].error = dev::Error{"BAD_REQUEST", "an error"};
  replies[8].body = OrderedJson::array({1, 2});  // not an object: only the id and ok
  for (const Reply& reply : replies) EXPECT_EQ(encode_json_reply(reply), dumped_as_one_object(reply));
}

}  // namespace
}  // namespace hexapod::protocol
