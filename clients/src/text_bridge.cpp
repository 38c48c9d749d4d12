#include "hexapod/clients/text_bridge.hpp"

#include <fmt/format.h>

#include "hexapod/protocol/text_console.hpp"

namespace hexapod::clients {

namespace {

dev::Quality quality_from_string(const std::string& name) {
  for (auto q : {dev::Quality::VALID, dev::Quality::INVALID, dev::Quality::ALARM, dev::Quality::WARNING,
                 dev::Quality::CHANGING})
    if (name == dev::to_string(q)) return q;
  return dev::Quality::INVALID;
}

const AttributeDisplay* display_of(const AttributeDisplays& displays, const std::string& attr) {
  const auto it = displays.find(attr);
  return it == displays.end() ? nullptr : &it->second;
}

}  // namespace

AttributeDisplays displays_from_info(const Json& info_reply) {
  AttributeDisplays displays;
  const auto attributes = info_reply.find("attributes");
  if (attributes == info_reply.end() || !attributes->is_array()) return displays;
  for (const auto& info : *attributes) {
    if (!info.is_object() || !info.contains("name") || !info["name"].is_string()) continue;
    displays[info["name"].get<std::string>()] =
        AttributeDisplay{info.value("unit", std::string()), info.value("format", std::string())};
  }
  return displays;
}

Json request_to_json(const protocol::Request& request) {
  using protocol::Op;
  Json out = Json::object();
  out["op"] = protocol::to_string(request.op);
  if (!request.device.empty()) out["device"] = request.device;
  switch (request.op) {
    case Op::Read:
    case Op::Info:
      if (!request.attrs.empty()) out["attrs"] = request.attrs;
      break;
    case Op::Write:
      out["attr"] = request.attr;
      out["value"] = Json(request.value);
      break;
    case Op::Command:
      out["name"] = request.name;
      if (!request.arg.is_null()) out["arg"] = Json(request.arg);
      break;
    case Op::Subscribe: {
      const auto& params = request.subscription;
      out["attrs"] = request.attrs;
      out["event"] = protocol::to_string(params.kind);
      if (params.kind == protocol::EventKind::Periodic) out["period"] = params.period;
      if (params.abs_change) out["abs_change"] = *params.abs_change;
      if (params.rel_change) out["rel_change"] = *params.rel_change;
      break;
    }
    case Op::Login:
      out["token"] = request.token;
      break;
    case Op::Unsubscribe:
      if (request.all) out["all"] = true;
      if (request.sub != 0) out["sub"] = request.sub;
      break;
    default:
      break;
  }
  return out;
}

protocol::Reply reply_from_json(const protocol::Request& request, const Result<Json>& answer,
                                const AttributeDisplays& displays) {
  if (!answer) return protocol::error_reply(request, answer.error());
  protocol::Reply reply = protocol::ok_reply(request);
  for (const auto& [key, value] : answer.value().items())
    if (key != "id" && key != "ok") reply.body[key] = value;
  if (request.op == protocol::Op::Read) {
    reply.text_meta = protocol::Json::object();
    for (const auto& [name, display] : displays)
      reply.text_meta[name] = {{"unit", display.unit}, {"format", display.format}};
  }
  return reply;
}

std::string format_console_reply(const protocol::Request& request, const protocol::Reply& reply) {
  return protocol::format_text_reply(request, reply);
}

std::string format_console_event(const Json& event, const AttributeDisplays& displays) {
  protocol::Event e;
  e.kind = event.value("event", std::string()) == "change" ? protocol::EventKind::Change : protocol::EventKind::Periodic;
  e.sub = event.value("sub", std::uint64_t{0});
  e.device = event.value("device", std::string());
  e.attr = event.value("attr", std::string());
  if (event.contains("error")) {
    const Json& error = event["error"];
    e.error = Error{error.value("reason", std::string()), error.value("desc", std::string())};
  } else {
    dev::AttributeReading reading;
    reading.value = event.contains("value") ? protocol::Json(event["value"]) : protocol::Json();
    reading.w_value = event.contains("w_value") ? protocol::Json(event["w_value"]) : protocol::Json();
    reading.quality = quality_from_string(event.value("quality", std::string()));
    reading.time = event.contains("time") && event["time"].is_number() ? event["time"].get<double>() : 0.0;
    e.reading = std::move(reading);
  }
  if (const auto* display = display_of(displays, e.attr)) {
    e.unit = display->unit;
    e.format = display->format;
  }
  return protocol::format_text_event(e);
}

std::string format_attribute_value(const Json& value, const std::string& attr, const AttributeDisplays& displays) {
  const auto* display = display_of(displays, attr);
  const std::string format =
      protocol::format_for_unit(display && !display->format.empty() ? display->format : "%.6f", display ? display->unit : "");
  if (value.is_number()) return protocol::format_number(value.get<double>(), format);
  if (value.is_string()) return value.get<std::string>();
  if (value.is_null()) return "-";
  if (value.is_array()) {
    std::string out;
    for (const auto& item : value) out += (out.empty() ? "" : " ") + format_attribute_value(item, attr, displays);
    return out;
  }
  return protocol::text_json(value);
}

}  // namespace hexapod::clients
