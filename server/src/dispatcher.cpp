#include "hexapod/server/dispatcher.hpp"

#include <chrono>
#include <cmath>
#include <exception>
#include <fmt/format.h>

namespace hexapod::server {

namespace {

using protocol::Json;
using protocol::Op;
using protocol::OrderedJson;
using protocol::Reply;
using protocol::Request;
namespace reason = dev::reason;

// JSON cannot carry NaN, but a Request built in process can; devices get finite numbers only.
bool all_finite(const Json& value) {
  if (value.is_number_float()) return std::isfinite(value.get<double>());
  if (value.is_array() || value.is_object())
    for (const auto& item : value)
      if (!all_finite(item)) return false;
  return true;
}

// {"value", "w_value", "quality", "time"}, its four fields put in place one by one
// (an initializer list would build each pair as an array first: a read's hot path).
OrderedJson reading_json(const dev::AttributeReading& reading) {
  OrderedJson out(OrderedJson::value_t::object);
  auto& fields = *out.get_ptr<OrderedJson::object_t*>();
  fields.reserve(4);
  fields.emplace_back("value", OrderedJson(reading.value));
  fields.emplace_back("w_value", OrderedJson(reading.w_value));
  fields.emplace_back("quality", dev::to_string(reading.quality));
  fields.emplace_back("time", reading.time);
  return out;
}

OrderedJson names_of(const std::vector<dev::AttributeInfo>& infos) {
  OrderedJson names = OrderedJson::array();
  for (const auto& info : infos) names.push_back(info.name);
  return names;
}

OrderedJson names_of(const std::vector<dev::CommandInfo>& infos) {
  OrderedJson names = OrderedJson::array();
  for (const auto& info : infos) names.push_back(info.name);
  return names;
}

// A read's reply from `read_one(attr)` of each of `attrs`, in order: the first failure
// is the reply; nothing as soon as `read_one` gives nothing.
template <class ReadOne>
std::optional<Reply> values_reply(const Request& request, const std::vector<std::string>& attrs, ReadOne&& read_one) {
  Reply reply = protocol::ok_reply(request);
  OrderedJson values = OrderedJson::object();
  for (const auto& attr : attrs) {
    std::optional<dev::Result<dev::AttributeReading>> reading = read_one(attr);
    if (!reading) return std::nullopt;
    if (!*reading) return protocol::error_reply(request, reading->error());
    values[attr] = reading_json(reading->value());
  }
  reply.body["values"] = std::move(values);
  return reply;
}

Reply read(const Request& request, dev::Device& device) {
  std::vector<std::string> attrs = request.attrs;
  std::vector<dev::AttributeInfo> infos;
  if (attrs.empty() || request.form == protocol::Form::Text) infos = device.attribute_infos();
  if (attrs.empty())
    for (const auto& info : infos) attrs.push_back(info.name);
  Reply reply = *values_reply(request, attrs, [&device](const std::string& attr) {
    return std::optional<dev::Result<dev::AttributeReading>>(device.read(attr));
  });
  if (reply.error) return reply;
  if (request.form == protocol::Form::Text) {
    reply.text_meta = Json::object();
    for (const auto& info : infos) reply.text_meta[info.name] = {{"unit", info.unit}, {"format", info.format}};
  }
  return reply;
}

Reply info(const Request& request, dev::Device& device) {
  const auto attributes = device.attribute_infos();
  const auto commands = device.command_infos();
  OrderedJson attribute_list = OrderedJson::array();
  OrderedJson command_list = OrderedJson::array();
  if (request.attrs.empty()) {
    for (const auto& a : attributes) attribute_list.push_back(OrderedJson(a.to_json()));
    for (const auto& c : commands) command_list.push_back(OrderedJson(c.to_json()));
  }
  for (const auto& name : request.attrs) {
    bool found = false;
    for (const auto& a : attributes)
      if (a.name == name) {
        attribute_list.push_back(OrderedJson(a.to_json()));
        found = true;
      }
    for (const auto& c : commands)
      if (c.name == name) {
        command_list.push_back(OrderedJson(c.to_json()));
        found = true;
      }
    if (!found)
      return protocol::error_reply(
          request, {reason::kUnknownAttribute, fmt::format("no attribute or command named '{}' on {}", name, device.name())});
  }
  Reply reply = protocol::ok_reply(request);
  reply.body["device"] = device.name();
  reply.body["attributes"] = std::move(attribute_list);
  reply.body["commands"] = std::move(command_list);
  return reply;
}

Reply list(const Request& request, const dev::Registry& registry) {
  OrderedJson devices = OrderedJson::array();
  for (const auto& device : registry.devices()) {
    if (!request.device.empty() && device->name() != request.device) continue;
    devices.push_back(OrderedJson{{"name", device->name()},
                                  {"state", dev::to_string(device->state())},
                                  {"attributes", names_of(device->attribute_infos())},
                                  {"commands", names_of(device->command_infos())}});
  }
  if (!request.device.empty() && devices.empty()) {
    auto found = registry.find(request.device);
    return protocol::error_reply(request, found ? dev::Error{reason::kInternal, "device vanished"} : found.error());
  }
  Reply reply = protocol::ok_reply(request);
  reply.body["devices"] = std::move(devices);
  return reply;
}

Reply write_attribute(const Request& request, dev::Device& device, std::optional<std::uint64_t> stops_when_sent) {
  if (!all_finite(request.value))
    return protocol::error_reply(request, {reason::kInvalidValue, fmt::format("{}: the value must be finite", request.attr)});
  auto written = stops_when_sent ? device.write_fenced(request.attr, request.value, *stops_when_sent)
                                 : device.write(request.attr, request.value);
  return written ? protocol::ok_reply(request) : protocol::error_reply(request, written.error());
}

Reply run_command(const Request& request, dev::Device& device, std::optional<std::uint64_t> stops_when_sent) {
  if (!all_finite(request.arg))
    return protocol::error_reply(request, {reason::kInvalidValue, fmt::format("{}: the argument must be finite", request.name)});
  auto result = stops_when_sent ? device.command_fenced(request.name, request.arg, *stops_when_sent)
                                : device.command(request.name, request.arg);
  if (!result) return protocol::error_reply(request, result.error());
  Reply reply = protocol::ok_reply(request);
  if (!result.value().is_null()) reply.body["result"] = OrderedJson(result.value());
  return reply;
}

Reply state_and_status(const Request& request, dev::Device& device) {
  Reply reply = protocol::ok_reply(request);
  reply.body["device"] = device.name();
  reply.body["state"] = dev::to_string(device.state());
  reply.body["status"] = device.status();
  return reply;
}

Reply pong_reply(const Request& request) {
  Reply reply = protocol::ok_reply(request);
  reply.body["pong"] = true;
  reply.body["time"] = wall_time();
  return reply;
}

// The ops, and the commands of the device the request names (or the only one): the
// text console prints their verbs. A device's schema is fixed once it is made, so
// reading it touches none of the device's state.
Reply help_reply(const Request& request, const dev::Registry& registry) {
  Reply reply = protocol::ok_reply(request);
  reply.body["ops"] = protocol::op_names();
  OrderedJson commands = OrderedJson::array();
  if (auto device = registry.find(request.device))
    for (const auto& command : device.value()->command_infos()) commands.push_back(OrderedJson(command.to_json()));
  reply.body["commands"] = std::move(commands);
  return reply;
}

// The device the request names (or the only one), then `handler` on it.
template <class Handler>
Reply on_device(const Request& request, const dev::Registry& registry, Handler&& handler) {
  auto found = registry.find(request.device);
  if (!found) return protocol::error_reply(request, found.error());
  return handler(request, *found.value());
}

Reply not_the_dispatchers(const Request& request) {
  return protocol::error_reply(request, {reason::kInternal, fmt::format("op {} is not handled by the dispatcher", protocol::to_string(request.op))});
}

}  // namespace

double wall_time() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

Reply internal_error_reply(const Request& request, const std::exception* cause) {
  const char* op = protocol::to_string(request.op);
  return protocol::error_reply(request, {reason::kInternal, cause ? fmt::format("{} failed: {}", op, cause->what())
                                                                   : fmt::format("{} failed", op)});
}

Reply Dispatcher::dispatch(const Request& request) const {
  return answer_guarded(request, [&] { return answer(request); });
}

std::optional<Reply> Dispatcher::answer_at_once(const Request& request) const {
  // A text read also needs the attributes' formats, and a read of every attribute
  // their names: both ask the device for its attribute infos, which may wait.
  if (request.op != Op::Read || request.form != protocol::Form::Json || request.attrs.empty()) return std::nullopt;
  auto found = registry_.find(request.device);
  if (!found) return std::nullopt;  // the lane names what is unknown, as before
  dev::Device& device = *found.value();
  return values_reply(request, request.attrs, [&device](const std::string& attr) { return device.read_at_once(attr); });
}

Reply Dispatcher::answer(const Request& request, std::optional<std::uint64_t> stops_when_sent) const {
  const auto fenced = [stops_when_sent](Reply (*handler)(const Request&, dev::Device&, std::optional<std::uint64_t>)) {
    return [handler, stops_when_sent](const Request& r, dev::Device& d) { return handler(r, d, stops_when_sent); };
  };
  switch (request.op) {
    case Op::Ping: return pong_reply(request);
    case Op::Help: return help_reply(request, registry_);
    case Op::List: return list(request, registry_);
    case Op::Read: return on_device(request, registry_, read);
    case Op::Write: return on_device(request, registry_, fenced(write_attribute));
    case Op::Command: return on_device(request, registry_, fenced(run_command));
    case Op::Info: return on_device(request, registry_, info);
    case Op::State:
    case Op::Status: return on_device(request, registry_, state_and_status);
    case Op::Subscribe:
    case Op::Unsubscribe:
    case Op::Stats:
    case Op::Select:
    case Op::Quit:
    case Op::Login:
    case Op::Lock:
    case Op::Unlock:
    case Op::Wait: return not_the_dispatchers(request);
  }
  return not_the_dispatchers(request);  // not an Op at all: a Request built in process
}

}  // namespace hexapod::server
