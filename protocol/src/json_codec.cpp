#include "hexapod/protocol/json_codec.hpp"
#include "bad_request.hpp"
#include "json_request_shortcut.hpp"

#include <cmath>
#include <fmt/format.h>
#include <string>
#include <utility>

namespace hexapod::protocol {

namespace {

using dev::Error;
namespace reason = dev::reason;

const char* type_name(const Json& value) {
  switch (value.type()) {
    case Json::value_t::null: return "null";
    case Json::value_t::boolean: return "a boolean";
    case Json::value_t::string: return "a string";
    case Json::value_t::array: return "an array";
    case Json::value_t::object: return "an object";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
    case Json::value_t::number_float: return "a number";
    default: return "an unsupported value";
  }
}

// nlohmann's messages start with "[json.exception.parse_error.101] "; people need the rest.
std::string without_exception_tag(const std::string& what) {
  const auto close = what.find("] ");
  return what.rfind("[json.exception", 0) == 0 && close != std::string::npos ? what.substr(close + 2) : what;
}

// Each reader leaves `out` alone and returns an error when the field has the wrong type.
std::optional<Error> read_string(const Json& root, const char* key, std::string& out, bool required) {
  const auto it = root.find(key);
  if (it == root.end() || (it->is_null() && !required)) {
    if (required) return bad_request(fmt::format("\"{}\" is required", key));
    return std::nullopt;
  }
  if (!it->is_string()) return bad_request(fmt::format("\"{}\" must be a string (got {})", key, type_name(*it)));
  out = it->get<std::string>();
  if (required && out.empty()) return bad_request(fmt::format("\"{}\" must not be empty", key));
  return std::nullopt;
}

std::optional<Error> read_names(const Json& root, std::vector<std::string>& out) {
  const auto single = root.find("attr");
  const auto list = root.find("attrs");
  if (single != root.end() && !single->is_null()) {
    if (!single->is_string()) return bad_request(fmt::format("\"attr\" must be a string (got {})", type_name(*single)));
    out.push_back(single->get<std::string>());
  }
  if (list != root.end() && !list->is_null()) {
    if (!list->is_array()) return bad_request(fmt::format("\"attrs\" must be an array of strings (got {})", type_name(*list)));
    for (std::size_t i = 0; i < list->size(); ++i) {
      const Json& item = (*list)[i];
      if (!item.is_string())
        return bad_request(fmt::format("\"attrs\"[{}] must be a string (got {})", i, type_name(item)));
      out.push_back(item.get<std::string>());
    }
  }
  for (const auto& name : out)
    if (name.empty()) return bad_request("attribute names must not be empty");
  return std::nullopt;
}

std::optional<Error> read_number(const Json& root, const char* key, std::optional<double>& out) {
  const auto it = root.find(key);
  if (it == root.end() || it->is_null()) return std::nullopt;
  if (!it->is_number()) return bad_request(fmt::format("\"{}\" must be a number (got {})", key, type_name(*it)));
  const double value = it->get<double>();
  if (!std::isfinite(value) || value < 0)
    return Error{reason::kInvalidValue, fmt::format("\"{}\" = {} must be a finite number >= 0", key, value)};
  out = value;
  return std::nullopt;
}

std::optional<Error> decode_subscription(const Json& root, Request& request) {
  if (auto error = read_names(root, request.attrs)) return error;
  if (request.attrs.empty()) return bad_request("subscribe needs \"attr\" or \"attrs\"");
  SubscriptionParams& params = request.subscription;
  const bool has_period = root.contains("period") && !root["period"].is_null();
  params.kind = has_period ? EventKind::Periodic : EventKind::Change;
  std::string kind;
  if (auto error = read_string(root, "event", kind, false)) return error;
  if (kind == "change") {
    params.kind = EventKind::Change;
  } else if (kind == "periodic") {
    params.kind = EventKind::Periodic;
  } else if (!kind.empty()) {
    return bad_request(fmt::format("\"event\" must be \"change\" or \"periodic\" (got \"{}\")", kind));
  }
  if (auto error = read_number(root, "abs_change", params.abs_change)) return error;
  if (auto error = read_number(root, "rel_change", params.rel_change)) return error;
  std::optional<double> period;
  if (auto error = read_number(root, "period", period)) return error;
  if (period) {
    if (*period < 0.001 || *period > 3600)
      return Error{reason::kInvalidValue, fmt::format("\"period\" = {} s is outside [0.001, 3600] s", *period)};
    params.period = *period;
  }
  std::optional<double> min_interval;
  if (auto error = read_number(root, "min_interval", min_interval)) return error;
  if (min_interval) {
    if (*min_interval > 3600)
      return Error{reason::kInvalidValue, fmt::format("\"min_interval\" = {} s is outside [0, 3600] s", *min_interval)};
    params.min_interval = *min_interval;
  }
  return std::nullopt;
}

std::optional<Error> decode_fields(const Json& root, Request& request) {
  if (auto error = read_string(root, "device", request.device, false)) return error;
  switch (request.op) {
    case Op::Read:
    case Op::Info:
      return read_names(root, request.attrs);
    case Op::Write:
      if (auto error = read_string(root, "attr", request.attr, true)) return error;
      if (!root.contains("value")) return bad_request("write needs \"value\"");
      request.value = root["value"];
      return std::nullopt;
    case Op::Command: {
      if (auto error = read_string(root, "name", request.name, true)) return error;
      const auto arg = root.find("arg");
      if (arg != root.end()) request.arg = *arg;
      return std::nullopt;
    }
    case Op::Subscribe:
      return decode_subscription(root, request);
    case Op::Unsubscribe: {
      const auto all = root.find("all");
      if (all != root.end() && !all->is_null()) {
        if (!all->is_boolean()) return bad_request(fmt::format("\"all\" must be a boolean (got {})", type_name(*all)));
        request.all = all->get<bool>();
      }
      const auto sub = root.find("sub");
      if (sub != root.end() && !sub->is_null()) {
        if (!sub->is_number_integer() || sub->get<std::int64_t>() <= 0)
          return bad_request(fmt::format("\"sub\" must be a positive integer (got {})", dump_json(*sub)));
        request.sub = sub->get<std::uint64_t>();
      }
      if (!request.all && request.sub == 0) return bad_request("unsubscribe needs \"sub\" or \"all\":true");
      return std::nullopt;
    }
    case Op::Select:
      if (request.device.empty()) return bad_request("select needs \"device\"");
      return std::nullopt;
    case Op::Wait: {
      std::optional<double> timeout;
      if (auto error = read_number(root, "timeout", timeout)) return error;
      if (timeout) {
        if (auto error = check_wait_timeout(*timeout)) return error;
        request.timeout = *timeout;
      }
      return std::nullopt;
    }
    case Op::Login:
      if (auto error = read_string(root, "token", request.token, true)) return error;
      if (request.token.empty()) return bad_request("login needs a non-empty \"token\"");
      return std::nullopt;
    case Op::List:
    case Op::Ping:
    case Op::Stats:
    case Op::State:
    case Op::Status:
    case Op::Help:
    case Op::Quit:
    case Op::Lock:
    case Op::Unlock:
      return std::nullopt;  // `device` at most, read above
  }
  return std::nullopt;
}

}  // namespace

std::optional<Error> check_wait_timeout(double timeout_s) {
  if (std::isfinite(timeout_s) && timeout_s > 0 && timeout_s <= kMaxWaitTimeout) return std::nullopt;
  return Error{reason::kInvalidValue,
               fmt::format("wait timeout {} s is outside (0, {}] s", timeout_s, kMaxWaitTimeout)};
}

namespace {

OrderedJson error_json(const Error& error) { return OrderedJson{{"reason", error.reason}, {"desc", error.desc}}; }

}  // namespace

std::string dump_json(const OrderedJson& value) { return value.dump(-1, ' ', false, OrderedJson::error_handler_t::replace); }
std::string dump_json(const Json& value) { return value.dump(-1, ' ', false, Json::error_handler_t::replace); }

bool json_nesting_exceeds(std::string_view text, int max_depth) {
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (c == '\\') ++i;  // the escaped character cannot end the string
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > max_depth) return true;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return false;
}

Decoded decode_json(std::string_view line) {
  if (auto shortcut = decode_json_shortcut(line)) return std::move(*shortcut);
  return decode_json_parsed(line);
}

Decoded decode_json_parsed(std::string_view line) {
  Decoded decoded;
  Request& request = decoded.request;
  request.form = Form::Json;
  if (json_nesting_exceeds(line)) {
    decoded.error = bad_request(fmt::format("JSON nested deeper than {} levels", kMaxJsonDepth));
    return decoded;
  }
  Json root;
  try {
    root = Json::parse(line.begin(), line.end());
  } catch (const Json::exception& e) {
    decoded.error = bad_request("bad JSON: " + without_exception_tag(e.what()));
    return decoded;
  }
  if (!root.is_object()) {
    decoded.error = bad_request(fmt::format("a request must be a JSON object (got {})", type_name(root)));
    return decoded;
  }
  if (const auto id = root.find("id"); id != root.end()) request.id = *id;
  std::string op;
  if (auto error = read_string(root, "op", op, true)) {
    decoded.error = std::move(error);
    return decoded;
  }
  const auto parsed = op_from_string(op);
  if (!parsed) {
    decoded.error = bad_request(unknown_op_message(op));
    return decoded;
  }
  request.op = *parsed;
  request.verb = op;
  try {
    decoded.error = decode_fields(root, request);
  } catch (const Json::exception& e) {
    // The checks above come before every conversion; this is the last line of defence.
    decoded.error = bad_request(without_exception_tag(e.what()));
  }
  return decoded;
}

namespace {

// Writes values to the end of `out` as dump_json writes them, without a string of
// their own; `out` may be appended to between them (the writer keeps nothing back).
template <class AnyJson>
class JsonAppender {
 public:
  explicit JsonAppender(std::string& out)
      : writer_(nlohmann::detail::output_adapter<char>(out), ' ', AnyJson::error_handler_t::replace) {}
  void append(const AnyJson& value) { writer_.dump(value, false, false, 0); }

 private:
  nlohmann::detail::serializer<AnyJson> writer_;
};

// A key that dumps as itself between quotes: printable ASCII, no '"' nor '\\'.
bool plain_key(std::string_view key) {
  for (const char c : key)
    if (c < 0x20 || c > 0x7e || c == '"' || c == '\\') return false;
  return true;
}

// A success whose body's fields follow "id" and "ok" as they are, one after the other.
bool writes_field_by_field(const Reply& reply) {
  if (reply.error || !reply.body.is_object()) return false;
  for (const auto& [key, value] : reply.body.items())
    if (key == "id" || key == "ok" || !plain_key(key)) return false;
  return true;
}

}  // namespace

std::string encode_json_reply(const Reply& reply) {
  if (writes_field_by_field(reply)) {
    // The bytes dump_json writes for the object {"id", "ok", the body's fields...},
    // written field by field instead of building that object first.
    std::string out;
    out.reserve(160);
    out += "{\"id\":";
    JsonAppender<Json>(out).append(reply.id);
    out += ",\"ok\":true";
    JsonAppender<OrderedJson> body(out);
    for (const auto& [key, value] : reply.body.items()) {
      out += ",\"";
      out += key;
      out += "\":";
      body.append(value);
    }
    out += '}';
    return out;
  }
  OrderedJson out = OrderedJson::object();
  out["id"] = OrderedJson(reply.id);
  out["ok"] = !reply.error.has_value();
  if (reply.error) {
    out["error"] = error_json(*reply.error);
  } else if (reply.body.is_object()) {
    for (const auto& [key, value] : reply.body.items()) out[key] = value;
  }
  return dump_json(out);
}

std::string encode_json_event(const Event& event) {
  OrderedJson out = OrderedJson::object();
  out["event"] = to_string(event.kind);
  out["sub"] = event.sub;
  out["device"] = event.device;
  out["attr"] = event.attr;
  if (event.reading) {
    out["value"] = OrderedJson(event.reading->value);
    out["w_value"] = OrderedJson(event.reading->w_value);
    out["quality"] = dev::to_string(event.reading->quality);
    out["time"] = event.reading->time;
  } else {
    out["error"] = error_json(event.error.value_or(Error{reason::kInternal, "no reading"}));
  }
  return dump_json(out);
}

}  // namespace hexapod::protocol
