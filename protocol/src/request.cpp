#include "hexapod/protocol/request.hpp"

#include <utility>

#include "hexapod/protocol/json_codec.hpp"
#include "hexapod/protocol/text_console.hpp"

namespace hexapod::protocol {

const char* to_string(EventKind kind) { return kind == EventKind::Change ? "change" : "periodic"; }

Reply ok_reply(const Request& request) {
  Reply reply;
  reply.id = request.id;
  return reply;
}

Reply error_reply(const Request& request, dev::Error error) {
  Reply reply;
  reply.id = request.id;
  reply.error = std::move(error);
  return reply;
}

Decoded decode_line(std::string_view line, const std::vector<dev::CommandInfo>& commands) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  const auto first = line.find_first_not_of(" \t");
  if (first != std::string_view::npos && line[first] == '{') return decode_json(line);
  return parse_text(line, commands);
}

std::string encode_reply(const Request& request, const Reply& reply) {
  std::string out = request.form == Form::Json ? encode_json_reply(reply) : format_text_reply(request, reply);
  out.push_back('\n');
  return out;
}

std::string encode_event(Form form, const Event& event) {
  std::string out = form == Form::Json ? encode_json_event(event) : format_text_event(event);
  out.push_back('\n');
  return out;
}

}  // namespace hexapod::protocol
