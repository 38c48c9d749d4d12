#include "hexapod/protocol/text_console.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <ctime>
#include <limits>
#include <fmt/format.h>
#include <string>
#include <utility>

#include "hexapod/protocol/json_codec.hpp"
#include "bad_request.hpp"

namespace hexapod::protocol {

namespace {

using dev::Error;
namespace reason = dev::reason;

constexpr std::string_view kBlanks = " \t\r\n";

std::string_view trim(std::string_view text) {
  const auto first = text.find_first_not_of(kBlanks);
  if (first == std::string_view::npos) return {};
  const auto last = text.find_last_not_of(kBlanks);
  return text.substr(first, last - first + 1);
}

// Splits off the first blank-separated word; `rest` keeps what follows, trimmed.
std::string_view next_word(std::string_view& rest) {
  rest = trim(rest);
  const auto end = rest.find_first_of(kBlanks);
  const std::string_view word = rest.substr(0, end);
  rest = end == std::string_view::npos ? std::string_view{} : trim(rest.substr(end));
  return word;
}

std::vector<std::string_view> words(std::string_view rest) {
  std::vector<std::string_view> all;
  while (!trim(rest).empty()) all.push_back(next_word(rest));
  return all;
}

std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

bool is_non_finite_word(std::string_view text) {
  std::string word = lower(text);
  if (!word.empty() && (word[0] == '+' || word[0] == '-')) word.erase(0, 1);
  return word == "nan" || word == "inf" || word == "infinity";
}

enum class NumberParse { NotANumber, Finite, OutOfRange };

NumberParse parse_number(std::string_view text, double& out) {
  if (!text.empty() && text[0] == '+') text.remove_prefix(1);
  if (text.empty() || is_non_finite_word(text)) return NumberParse::NotANumber;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  if (end != text.data() + text.size()) return NumberParse::NotANumber;
  if (ec == std::errc::result_out_of_range) return NumberParse::OutOfRange;
  if (ec != std::errc()) return NumberParse::NotANumber;
  return std::isfinite(out) ? NumberParse::Finite : NumberParse::OutOfRange;
}

Decoded fail(Decoded decoded, Error error) {
  decoded.error = std::move(error);
  return decoded;
}

// "x=1 z=-2" into {"x":1,"z":-2}.
dev::Result<Json> parse_pairs(const std::vector<std::string_view>& tokens, std::string_view usage) {
  Json object = Json::object();
  for (std::string_view token : tokens) {
    while (!token.empty() && token.back() == ',') token.remove_suffix(1);
    if (token.empty()) continue;
    const auto equals = token.find('=');
    if (equals == std::string_view::npos || equals == 0 || equals + 1 == token.size())
      return Error{reason::kBadRequest, fmt::format("'{}' is not NAME=VALUE; usage: {}", token, usage)};
    const std::string key(token.substr(0, equals));
    if (object.contains(key)) return Error{reason::kBadRequest, fmt::format("'{}' is given twice", key)};
    auto value = parse_text_value(token.substr(equals + 1));
    if (!value) return Error{value.error().reason, key + " = " + value.error().desc};
    object[key] = std::move(value.value());
  }
  return object;
}

// The console's own verbs, for `help` and completion; the device's commands add theirs
// (CommandInfo::verb). parse_text below decodes each of these.
struct ConsoleVerb {
  const char* verb;
  const char* usage;
  const char* description;
};
constexpr ConsoleVerb kConsoleVerbs[] = {
    {"read", "read [ATTR...]", "read attributes (all without names)"},
    {"write", "write ATTR VALUE", "write an attribute (a position write is a move)"},
    {"state", "state", "the device's state"},
    {"status", "status", "the device's status text"},
    {"wait", "wait [TIMEOUT_S]", "until the device stops moving (default 300 s): its state and status"},
    {"watch", "watch ATTR... [PERIOD]", "print values every PERIOD s (default 1) until the next line"},
    {"watch", "watch ATTR change [abs=N] [rel=PERCENT]", "print values when they change"},
    {"unwatch", "unwatch", "stop watching"},
    {"frame", "frame [user|object X Y Z THETA PHI PSI]", "the user and object frames, or set one (docs/frames.md)"},
    {"limits", "limits [{\"z\": [MIN, MAX]} | none]", "the user limits (user frame), or set them"},
    {"positions", "positions", "the stored positions"},
    {"cmd", "cmd NAME [ARG]", "any command; ARG is JSON, a value or NAME=VALUE..."},
    {"info", "info [NAME...]", "attribute and command descriptions"},
    {"list", "list", "devices, their attributes and commands"},
    {"device", "device [NAME]", "select the device the next lines talk to"},
    {"login", "login TOKEN", "take the role the token gives (docs/security.md)"},
    {"lock", "lock [DEVICE]", "only this connection may move the device until unlock or quit"},
    {"unlock", "unlock [DEVICE]", "end this connection's lock"},
    {"ping", "ping", "is the daemon there"},
    {"stats", "stats", "this connection's and the server's counters"},
    {"help", "help", "this list"},
    {"quit", "quit", "close the connection"},
};

// How a device command's verb is typed, from what the command takes.
std::string command_usage(const dev::CommandInfo& command) {
  switch (command.arg) {
    case dev::ArgType::Void: return command.verb;
    case dev::ArgType::AxisValues: return command.verb + " AXIS=VALUE...";
    case dev::ArgType::Doubles: {
      std::string usage = command.verb;
      for (int i = 1; i <= command.arg_count; ++i) usage += fmt::format(" V{}", i);
      return usage;
    }
    case dev::ArgType::Object: return command.verb + " NAME=VALUE... | JSON";
    case dev::ArgType::NameAndAxisValues: return command.verb + " NAME [AXIS=VALUE...] | JSON";
  }
  return command.verb;
}

// A command's argument as `cmd` and the Object verbs take it: NAME=VALUE pairs, else one value.
dev::Result<Json> parse_free_argument(std::string_view rest, std::string_view usage) {
  const auto tokens = words(rest);
  const bool pairs = rest.front() != '{' && rest.front() != '[' && rest.front() != '"' &&
                     std::all_of(tokens.begin(), tokens.end(), [](std::string_view t) { return t.find('=') != std::string_view::npos; });
  return pairs ? parse_pairs(tokens, usage) : parse_text_value(rest);
}

// "NAME [AXIS=VALUE...]" (or "name=NAME AXIS=VALUE...") into "NAME" or {name, pose: {axis:
// value}}; JSON passes as it is. Every word is taken: none is dropped.
dev::Result<Json> parse_name_and_axis_values(std::string_view rest, std::string_view usage) {
  if (rest.empty()) return bad_request(fmt::format("usage: {}", usage));
  if (rest.front() == '{' || rest.front() == '"') return parse_text_value(rest);
  const auto tokens = words(rest);
  const bool named_first = tokens.front().find('=') == std::string_view::npos;
  auto pose = parse_pairs(std::vector<std::string_view>(tokens.begin() + (named_first ? 1 : 0), tokens.end()), usage);
  if (!pose) return pose.error();
  Json name = named_first ? Json(std::string(tokens.front())) : Json();
  if (!named_first) {
    if (pose.value().contains("name")) name = pose.value()["name"];
    pose.value().erase("name");
  }
  if (!name.is_string()) return bad_request(fmt::format("the name comes first; usage: {}", usage));
  if (pose.value().empty()) return name;
  return Json{{"name", name}, {"pose", pose.value()}};
}

// A device command's verb and what follows it, decoded by what the command takes.
Decoded parse_command_verb(Decoded decoded, const dev::CommandInfo& command, std::string_view rest) {
  Request& request = decoded.request;
  request.op = Op::Command;
  request.name = command.name;
  const std::string& verb = request.verb;
  switch (command.arg) {
    case dev::ArgType::Void:
      if (!rest.empty()) return fail(std::move(decoded), bad_request(fmt::format("{} takes no arguments", verb)));
      return decoded;
    case dev::ArgType::AxisValues: {
      const std::string usage = fmt::format("{} AXIS=VALUE... (axes x y z theta phi psi)", verb);
      const auto tokens = words(rest);
      if (tokens.empty()) return fail(std::move(decoded), bad_request("usage: " + usage));
      auto arg = parse_pairs(tokens, usage);
      if (!arg) return fail(std::move(decoded), arg.error());
      request.arg = std::move(arg.value());
      return decoded;
    }
    case dev::ArgType::Doubles: {
      if (rest.empty()) return fail(std::move(decoded), bad_request("usage: " + command_usage(command)));
      auto arg = parse_text_value(rest);
      if (!arg) return fail(std::move(decoded), arg.error());
      request.arg = std::move(arg.value());
      return decoded;
    }
    case dev::ArgType::Object: {
      if (rest.empty()) return decoded;
      auto arg = parse_free_argument(rest, command_usage(command));
      if (!arg) return fail(std::move(decoded), arg.error());
      request.arg = std::move(arg.value());
      return decoded;
    }
    case dev::ArgType::NameAndAxisValues: {
      auto arg = parse_name_and_axis_values(rest, command_usage(command));
      if (!arg) return fail(std::move(decoded), arg.error());
      request.arg = std::move(arg.value());
      return decoded;
    }
  }
  return decoded;
}

Decoded parse_watch(Decoded decoded, std::string_view rest) {
  Request& request = decoded.request;
  request.op = Op::Subscribe;
  request.watch = true;
  SubscriptionParams& params = request.subscription;
  params.kind = EventKind::Periodic;
  constexpr std::string_view usage = "watch ATTR... [PERIOD_S] [change] [abs=N] [rel=PERCENT]";
  for (std::string_view word : words(rest)) {
    double number = 0;
    const std::string low = lower(word);
    if (low == "change") {
      params.kind = EventKind::Change;
    } else if (low.rfind("abs=", 0) == 0 || low.rfind("rel=", 0) == 0) {
      const auto parsed = parse_number(word.substr(4), number);
      if (parsed != NumberParse::Finite || number < 0)
        return fail(std::move(decoded), Error{reason::kInvalidValue, fmt::format("'{}': the threshold must be a finite number >= 0", word)});
      (low[0] == 'a' ? params.abs_change : params.rel_change) = number;
      params.kind = EventKind::Change;
    } else if (parse_number(word, number) != NumberParse::NotANumber || is_non_finite_word(word)) {
      if (!std::isfinite(number) || is_non_finite_word(word) || number < 0.001 || number > 3600)
        return fail(std::move(decoded), Error{reason::kInvalidValue, fmt::format("period '{}' s is outside [0.001, 3600] s", word)});
      params.period = number;
    } else {
      request.attrs.emplace_back(word);
    }
  }
  if (request.attrs.empty()) return fail(std::move(decoded), bad_request(fmt::format("usage: {}", usage)));
  return decoded;
}

}  // namespace

dev::Result<Json> parse_text_value(std::string_view text) {
  text = trim(text);
  if (text.empty()) return Error{reason::kBadRequest, "a value is missing"};
  if (is_non_finite_word(text))
    return Error{reason::kInvalidValue, fmt::format("'{}' is not a finite number", text)};
  if (json_nesting_exceeds(text))
    return Error{reason::kInvalidValue, fmt::format("the value is nested deeper than {} levels", kMaxJsonDepth)};
  double number = 0;
  switch (parse_number(text, number)) {
    case NumberParse::Finite: {
      // Integers stay integers so that commands taking counts get exact values.
      Json parsed = Json::parse(text[0] == '+' ? text.substr(1) : text, nullptr, false);
      if (!parsed.is_discarded() && parsed.is_number()) return parsed;
      return Json(number);
    }
    case NumberParse::OutOfRange:
      return Error{reason::kInvalidValue, fmt::format("'{}' is out of the range of a finite number", text)};
    case NumberParse::NotANumber:
      break;
  }
  Json parsed = Json::parse(text, nullptr, false);
  if (!parsed.is_discarded()) return parsed;
  const auto parts = words(text);
  if (parts.size() > 1) {
    Json array = Json::array();
    for (std::string_view part : parts) {
      if (is_non_finite_word(part)) return Error{reason::kInvalidValue, fmt::format("'{}' is not a finite number", part)};
      const auto kind = parse_number(part, number);
      if (kind == NumberParse::OutOfRange)
        return Error{reason::kInvalidValue, fmt::format("'{}' is out of the range of a finite number", part)};
      if (kind != NumberParse::Finite) return Json(std::string(text));
      array.push_back(number);
    }
    return array;
  }
  return Json(std::string(text));
}

Decoded parse_text(std::string_view line, const std::vector<dev::CommandInfo>& commands) {
  Decoded decoded;
  Request& request = decoded.request;
  request.form = Form::Text;
  std::string_view rest = trim(line);
  if (rest.empty()) return fail(std::move(decoded), Error{"", ""});
  const std::string verb = lower(next_word(rest));
  request.verb = verb;

  for (const auto& command : commands)
    if (!command.verb.empty() && verb == command.verb) return parse_command_verb(std::move(decoded), command, rest);

  if (verb == "help" || verb == "?") {
    request.op = Op::Help;
  } else if (verb == "read" || verb == "r") {
    request.op = Op::Read;
    for (std::string_view word : words(rest)) request.attrs.emplace_back(word);
  } else if (verb == "write" || verb == "w") {
    request.op = Op::Write;
    request.attr = std::string(next_word(rest));
    if (request.attr.empty() || rest.empty()) return fail(std::move(decoded), bad_request("usage: write ATTR VALUE"));
    auto value = parse_text_value(rest);
    if (!value) return fail(std::move(decoded), Error{value.error().reason, request.attr + " = " + value.error().desc});
    request.value = std::move(value.value());
  } else if (verb == "cmd" || verb == "command") {
    request.op = Op::Command;
    request.name = std::string(next_word(rest));
    if (request.name.empty()) return fail(std::move(decoded), bad_request("usage: cmd NAME [ARG]   (ARG: JSON, a value or NAME=VALUE...)"));
    if (!rest.empty()) {
      auto arg = parse_free_argument(rest, "cmd NAME NAME=VALUE...");
      if (!arg) return fail(std::move(decoded), arg.error());
      request.arg = std::move(arg.value());
    }
  } else if (verb == "frame") {
    const std::string which = lower(next_word(rest));
    if (which.empty()) {
      request.op = Op::Read;
      request.attrs = {"user_frame", "object_frame"};
      return decoded;
    }
    const std::string usage = "usage: frame [user|object X Y Z THETA PHI PSI]   (mm, deg)";
    if ((which != "user" && which != "object") || words(rest).size() != 6)
      return fail(std::move(decoded), bad_request(usage));
    auto value = parse_text_value(rest);
    if (!value) return fail(std::move(decoded), value.error());
    if (!value.value().is_array()) return fail(std::move(decoded), bad_request(usage));
    request.op = Op::Write;
    request.attr = which + "_frame";
    request.value = std::move(value.value());
  } else if (verb == "limits") {
    if (rest.empty()) {
      request.op = Op::Read;
      request.attrs = {"user_limits"};
      return decoded;
    }
    request.op = Op::Write;
    request.attr = "user_limits";
    if (lower(rest) == "none") {
      request.value = Json::object();
      return decoded;
    }
    auto value = parse_text_value(rest);
    if (!value) return fail(std::move(decoded), value.error());
    if (!value.value().is_object())
      return fail(std::move(decoded), bad_request("usage: limits {\"z\": [-1, 1], ...} | none   (user frame, mm, deg)"));
    request.value = std::move(value.value());
  } else if (verb == "positions") {
    if (!rest.empty()) return fail(std::move(decoded), bad_request("positions takes no arguments"));
    request.op = Op::Read;
    request.attrs = {"positions"};
  } else if (verb == "state") {
    request.op = Op::State;
  } else if (verb == "status") {
    request.op = Op::Status;
  } else if (verb == "watch") {
    return parse_watch(std::move(decoded), rest);
  } else if (verb == "unwatch") {
    request.op = Op::Unsubscribe;
    request.all = true;
    request.watch = true;
  } else if (verb == "info") {
    request.op = Op::Info;
    for (std::string_view word : words(rest)) request.attrs.emplace_back(word);
  } else if (verb == "list" || verb == "ls") {
    request.op = Op::List;
  } else if (verb == "device") {
    request.op = Op::Select;
    request.device = std::string(next_word(rest));
    if (!rest.empty()) return fail(std::move(decoded), bad_request("usage: device [NAME]"));
  } else if (verb == "ping") {
    request.op = Op::Ping;
  } else if (verb == "stats") {
    request.op = Op::Stats;
  } else if (verb == "quit" || verb == "exit" || verb == "bye") {
    request.op = Op::Quit;
  } else if (verb == "wait") {
    request.op = Op::Wait;
    const std::string_view word = next_word(rest);
    const std::string usage = fmt::format("usage: wait [TIMEOUT_S]   (default {} s)", kDefaultWaitTimeout);
    if (!rest.empty()) return fail(std::move(decoded), bad_request(usage));
    if (!word.empty()) {
      double timeout = 0;
      const auto parsed = parse_number(word, timeout);
      if (parsed == NumberParse::NotANumber && !is_non_finite_word(word))
        return fail(std::move(decoded), bad_request(fmt::format("'{}' is not a number of seconds; {}", word, usage)));
      if (parsed != NumberParse::Finite) timeout = std::numeric_limits<double>::infinity();
      if (auto error = check_wait_timeout(timeout)) {
        error->desc = fmt::format("wait timeout '{}' s is outside (0, {}] s", word, kMaxWaitTimeout);
        return fail(std::move(decoded), *error);
      }
      request.timeout = timeout;
    }
  } else if (verb == "login") {
    request.op = Op::Login;
    request.token = std::string(next_word(rest));
    if (request.token.empty() || !rest.empty()) return fail(std::move(decoded), bad_request("usage: login TOKEN"));
  } else if (verb == "lock" || verb == "unlock") {
    request.op = verb == "lock" ? Op::Lock : Op::Unlock;
    request.device = std::string(next_word(rest));
    if (!rest.empty()) return fail(std::move(decoded), bad_request(fmt::format("usage: {} [DEVICE]", verb)));
  } else {
    return fail(std::move(decoded), bad_request(fmt::format("unknown command '{}'; type help", verb)));
  }
  return decoded;
}

std::string format_number(double value, std::string_view printf_format) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  // Only %[.N](f|e|g): a device's format string never reaches a printf.
  if (printf_format.size() >= 2 && printf_format[0] == '%') {
    std::string_view spec = printf_format.substr(1);
    int precision = 6;
    if (!spec.empty() && spec[0] == '.') {
      spec.remove_prefix(1);
      const auto [end, ec] = std::from_chars(spec.data(), spec.data() + spec.size(), precision);
      if (ec != std::errc() || precision < 0 || precision > 17) return fmt::format("{}", value);
      spec.remove_prefix(static_cast<std::size_t>(end - spec.data()));
    }
    if (spec == "f" || spec == "lf") {
      std::string text = fmt::format("{:.{}f}", value, precision);
      // -0.0004 at 3 decimals is 0.000: a sign on zero digits is noise too.
      if (text[0] == '-' && text.find_first_not_of("-0.") == std::string::npos) text.erase(0, 1);
      return text;
    }
    if (spec == "e") return fmt::format("{:.{}e}", value, precision);
    if (spec == "g") return fmt::format("{:.{}g}", value, precision);
  }
  return text_number(value);
}

std::string text_number(double value) {
  if (!std::isfinite(value)) return format_number(value, "%f");
  if (std::abs(value) >= 1e15) return fmt::format("{}", value);
  std::string text = fmt::format("{:.7f}", value);
  text.erase(text.find_last_not_of('0') + 1);
  if (text.back() == '.') text.pop_back();
  return text == "-0" ? "0" : text;
}

namespace {
template <class J>
std::string json_for_people(const J& value) {
  if (value.is_number_float()) return text_number(value.template get<double>());
  if (value.is_array()) {
    std::string out = "[";
    for (std::size_t i = 0; i < value.size(); ++i) out += (i ? "," : "") + json_for_people(value[i]);
    return out + "]";
  }
  if (value.is_object()) {
    std::string out = "{";
    for (const auto& [key, item] : value.items())
      out += (out.size() > 1 ? "," : "") + dump_json(Json(key)) + ":" + json_for_people(item);
    return out + "}";
  }
  return dump_json(value);
}
}  // namespace

std::string text_json(const Json& value) { return json_for_people(value); }
std::string text_json(const OrderedJson& value) { return json_for_people(value); }

std::string format_for_unit(const std::string& printf_format, const std::string& unit) {
  if (unit == "um" && printf_format == "%.6f") return "%.3f";
  return printf_format;
}

namespace {

std::string format_value(const Json& value, std::string_view printf_format) {
  if (value.is_number_float() || (value.is_number() && !printf_format.empty()))
    return format_number(value.get<double>(), printf_format);
  if (value.is_number()) return dump_json(value);
  if (value.is_string()) return value.get<std::string>();
  if (value.is_array()) {
    std::string out = "[";
    for (std::size_t i = 0; i < value.size(); ++i) out += (i ? ", " : "") + format_value(value[i], printf_format);
    return out + "]";
  }
  return text_json(value);
}

std::string meta_string(const Json& meta, const std::string& attr, const char* key) {
  if (!meta.is_object()) return {};
  const auto entry = meta.find(attr);
  if (entry == meta.end() || !entry->is_object()) return {};
  const auto field = entry->find(key);
  return field != entry->end() && field->is_string() ? field->get<std::string>() : std::string{};
}

std::string with_unit(std::string text, const std::string& unit) {
  if (!unit.empty()) text += " " + unit;
  return text;
}

std::string clock_time(double epoch_seconds) {
  if (!std::isfinite(epoch_seconds) || epoch_seconds <= 0) return "--:--:--.---";
  const long long total_ms = std::llround(epoch_seconds * 1000.0);
  const auto whole = static_cast<std::time_t>(total_ms / 1000);
  const int millis = static_cast<int>(total_ms % 1000);
  std::tm utc{};
  gmtime_r(&whole, &utc);
  return fmt::format("{:02}:{:02}:{:02}.{:03}", utc.tm_hour, utc.tm_min, utc.tm_sec, millis);
}

std::string format_reading_line(const std::string& attr, const OrderedJson& reading, const std::string& unit,
                                const std::string& printf_format) {
  const Json value = reading.contains("value") ? Json(reading["value"]) : Json();
  std::string quality = reading.contains("quality") && reading["quality"].is_string() ? reading["quality"].get<std::string>() : "";
  return fmt::format("{} = {} {}", attr, with_unit(format_value(value, format_for_unit(printf_format, unit)), unit), quality);
}

std::string optional_number(const OrderedJson& info, const char* key) {
  const auto it = info.find(key);
  if (it == info.end() || !it->is_number()) return {};
  return fmt::format(" {}={}", key, format_value(Json(*it), ""));
}

std::string format_info(const OrderedJson& body) {
  std::string out;
  if (body.contains("device")) out += fmt::format("device {}\n", body["device"].get<std::string>());
  if (body.contains("attributes")) {
    for (const auto& info : body["attributes"]) {
      out += fmt::format("  {} {} {}", info.value("name", ""), info.value("type", ""), info.value("writable", false) ? "rw" : "ro");
      if (!info.value("unit", std::string{}).empty()) out += " " + info.value("unit", "");
      for (const char* key : {"min_value", "max_value", "min_warning", "max_warning", "min_alarm", "max_alarm",
                              "machine_min_value", "machine_max_value"})
        out += optional_number(info, key);
      if (!info.value("description", std::string{}).empty()) out += "  # " + info.value("description", "");
      out += "\n";
    }
  }
  if (body.contains("commands")) {
    for (const auto& info : body["commands"]) {
      out += fmt::format("  {}({}) -> {}", info.value("name", ""), info.value("in_type", ""), info.value("out_type", ""));
      if (!info.value("description", std::string{}).empty()) out += "  # " + info.value("description", "");
      out += "\n";
    }
  }
  if (!out.empty()) out.pop_back();
  return out;
}

std::string join_names(const OrderedJson& names) {
  std::string out;
  if (!names.is_array()) return out;
  for (const auto& name : names)
    if (name.is_string()) out += (out.empty() ? "" : " ") + name.get<std::string>();
  return out;
}

std::string format_list(const OrderedJson& body) {
  std::string out;
  for (const auto& device : body.value("devices", OrderedJson::array())) {
    out += fmt::format("{} {}\n", device.value("name", ""), device.value("state", ""));
    out += "  attributes: " + join_names(device.value("attributes", OrderedJson::array())) + "\n";
    out += "  commands: " + join_names(device.value("commands", OrderedJson::array())) + "\n";
  }
  if (!out.empty()) out.pop_back();
  return out;
}

void append_counters(std::string& out, const std::string& prefix, const OrderedJson& object) {
  for (const auto& [key, value] : object.items()) {
    if (value.is_object()) {
      append_counters(out, prefix + key + ".", value);
    } else if (value.is_array()) {
      for (std::size_t i = 0; i < value.size(); ++i)
        if (value[i].is_object()) append_counters(out, fmt::format("{}{}[{}].", prefix, key, i), value[i]);
    } else {
      out += fmt::format("{}{} = {}\n", prefix, key, format_value(Json(value), ""));
    }
  }
}

std::string format_command_result(const Request& request, const OrderedJson& body) {
  if (!body.contains("result") || body["result"].is_null()) return "OK";
  const OrderedJson& result = body["result"];
  if (request.name == "CheckMove" && result.is_object() && result.contains("reachable")) {
    if (result["reachable"] == true) {
      // What a person checks before moving: how long it takes, or why it cannot start.
      if (result.contains("duration_s") && result["duration_s"].is_number())
        return fmt::format("reachable, {:.2f} s", result["duration_s"].get<double>());
      if (result.value("can_start_now", true) == false && result.contains("refusal") && result["refusal"].is_string())
        return "reachable, but not now: " + result["refusal"].get<std::string>();
      return "reachable";
    }
    std::string out = "unreachable";
    if (result.contains("reasons") && result["reasons"].is_array())
      for (const auto& why : result["reasons"]) out += "\n  " + (why.is_string() ? why.get<std::string>() : text_json(why));
    return out;
  }
  if (result.is_string()) return result.get<std::string>();
  // A result that carries a sentence for people (MoveTo's "moving to ... in 2.4 s")
  // shows that; programs read the rest of it through JSON.
  // GotoPosition's `converted` says that the position was saved in other frames.
  if (result.is_object() && result.contains("message") && result["message"].is_string()) {
    std::string out = "OK " + result["message"].get<std::string>();
    if (result.contains("converted") && result["converted"].is_string()) out += "; " + result["converted"].get<std::string>();
    return out;
  }
  return text_json(result);
}

}  // namespace

std::string format_text_reply(const Request& request, const Reply& reply) {
  if (reply.error) return fmt::format("ERROR {}: {}", reply.error->reason, reply.error->desc);
  const OrderedJson& body = reply.body;
  switch (request.op) {
    case Op::Read: {
      std::string out;
      if (body.contains("values"))
        for (const auto& [attr, reading] : body["values"].items())
          out += format_reading_line(attr, reading, meta_string(reply.text_meta, attr, "unit"),
                                     meta_string(reply.text_meta, attr, "format")) + "\n";
      if (!out.empty()) out.pop_back();
      return out;
    }
    case Op::Write: return "OK";
    case Op::Command: return format_command_result(request, body);
    case Op::Subscribe: {
      std::string attrs;
      for (const auto& attr : request.attrs) attrs += (attrs.empty() ? "" : " ") + attr;
      const std::uint64_t sub = body.value("sub", std::uint64_t{0});
      const char* ends = request.watch ? "; any line stops it" : "";
      if (request.subscription.kind == EventKind::Periodic)
        return fmt::format("watching {} every {} s (sub {}){}", attrs, request.subscription.period, sub, ends);
      return fmt::format("watching {} on change (sub {}){}", attrs, sub, ends);
    }
    case Op::Unsubscribe:
      if (request.watch) return fmt::format("unwatched {}", body.value("removed", 0));
      return "OK";
    case Op::Info: return format_info(body);
    case Op::List: return format_list(body);
    case Op::Ping: return "pong";
    case Op::Stats: {
      std::string out;
      append_counters(out, "", body);
      if (!out.empty()) out.pop_back();
      return out;
    }
    case Op::State: return body.value("state", "UNKNOWN");
    case Op::Status: return body.value("status", "");
    case Op::Select: return fmt::format("device {}", body.value("device", ""));
    case Op::Help: {
      std::vector<dev::CommandInfo> commands;
      for (const auto& command : body.value("commands", OrderedJson::array()))
        commands.push_back(dev::CommandInfo::from_json(Json(command)));
      return text_help(commands);
    }
    case Op::Quit: return "bye";
    case Op::Login: return fmt::format("logged in as {} ({})", body.value("user", ""), body.value("role", ""));
    case Op::Lock: return fmt::format("locked {}", body.value("device", ""));
    case Op::Unlock: return fmt::format("unlocked {}", body.value("device", ""));
    case Op::Wait: return fmt::format("{} {}", body.value("state", "UNKNOWN"), body.value("status", ""));
  }
  return "OK";
}

std::string format_text_event(const Event& event) {
  if (!event.reading) {
    const Error error = event.error.value_or(Error{reason::kInternal, "no reading"});
    return fmt::format("ERROR {}: {}: {}", error.reason, event.attr, error.desc);
  }
  return fmt::format("{} {} = {} {}", clock_time(event.reading->time), event.attr,
                     with_unit(format_value(event.reading->value, format_for_unit(event.format, event.unit)), event.unit),
                     dev::to_string(event.reading->quality));
}

std::vector<std::string> text_verbs(const std::vector<dev::CommandInfo>& commands) {
  std::vector<std::string> verbs;
  auto add = [&](const std::string& verb) {
    if (!verb.empty() && std::find(verbs.begin(), verbs.end(), verb) == verbs.end()) verbs.push_back(verb);
  };
  for (const auto& command : commands) add(command.verb);
  for (const auto& console : kConsoleVerbs) add(console.verb);
  return verbs;
}

std::string text_help(const std::vector<dev::CommandInfo>& commands) {
  std::string help = "commands (one per line; JSON requests start with '{', see docs/protocol.md):\n";
  auto line = [&](std::string_view usage, std::string_view description) {
    help += fmt::format("  {:<40} {}\n", usage, description);
  };
  bool any = false;
  for (const auto& command : commands) {
    if (command.verb.empty()) continue;
    if (!any) help += "the device's (x y z in mm, theta phi psi in deg):\n";
    any = true;
    line(command_usage(command), fmt::format("{}: {}", command.name, command.description));
  }
  if (!any) help += "the device's: none known (select a device: device NAME)\n";
  help += "the console's:\n";
  for (const auto& console : kConsoleVerbs) line(console.usage, console.description);
  help.pop_back();
  return help;
}

}  // namespace hexapod::protocol
