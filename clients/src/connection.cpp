#include "hexapod/clients/connection.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <string_view>
#include <fmt/format.h>

namespace hexapod::clients {

namespace {

using Clock = std::chrono::steady_clock;

Clock::time_point deadline_after(double seconds) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(std::max(0.0, seconds)));
}

int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left > 0 ? static_cast<int>(std::min<long long>(left, 1 << 30)) : 0;
}

Error connection_error(std::string desc) { return Error{client_reason::kConnection, std::move(desc)}; }

// Connects one address without blocking longer than `deadline`.
int connect_address(const addrinfo& address, Clock::time_point deadline, std::string& why) {
  const int fd = ::socket(address.ai_family, address.ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, address.ai_protocol);
  if (fd < 0) {
    why = std::strerror(errno);
    return -1;
  }
  if (::connect(fd, address.ai_addr, address.ai_addrlen) != 0) {
    if (errno != EINPROGRESS) {
      why = std::strerror(errno);
      ::close(fd);
      return -1;
    }
    for (;;) {
      pollfd p{fd, POLLOUT, 0};
      const int ready = ::poll(&p, 1, remaining_ms(deadline));
      if (ready < 0 && errno == EINTR) continue;
      if (ready <= 0) {
        why = ready == 0 ? "timed out" : std::strerror(errno);
        ::close(fd);
        return -1;
      }
      break;
    }
    int error = 0;
    socklen_t size = sizeof error;
    ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &size);
    if (error != 0) {
      why = std::strerror(error);
      ::close(fd);
      return -1;
    }
  }
  const int flags = ::fcntl(fd, F_GETFL);
  ::fcntl(fd, F_SETFL, flags & ~O_NONBLOCK);
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return fd;
}

// "ERROR PERMISSION_DENIED: 10.2.0.7 is not in the access list": the daemon's one
// text line before it closes a connection it does not let in.
std::optional<Error> daemon_text_refusal(const std::string& line) {
  constexpr std::string_view kPrefix = "ERROR ";
  if (line.rfind(kPrefix, 0) != 0) return std::nullopt;
  const auto colon = line.find(':', kPrefix.size());
  if (colon == std::string::npos) return Error{client_reason::kConnection, line};
  std::string desc = line.substr(colon + 1);
  if (!desc.empty() && desc.front() == ' ') desc.erase(0, 1);
  return Error{line.substr(kPrefix.size(), colon - kPrefix.size()), desc};
}

}  // namespace

Connection::~Connection() { close(); }

Status Connection::connect(const std::string& host, int port, double timeout_s) {
  close();
  host_ = host;
  port_ = port;
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  const int rc = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &found);
  if (rc != 0) return connection_error(fmt::format("cannot resolve {}: {}", host, ::gai_strerror(rc)));
  const auto deadline = deadline_after(timeout_s);
  std::string why = "no address";
  for (const addrinfo* a = found; a != nullptr && fd_ < 0; a = a->ai_next) fd_ = connect_address(*a, deadline, why);
  ::freeaddrinfo(found);
  if (fd_ < 0) return connection_error(fmt::format("cannot connect to {}:{}: {}", host, port, why));
  buffer_.clear();
  events_.clear();
  return dev::ok_status();
}

void Connection::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  buffer_.clear();
}

void Connection::handle_closed() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool Connection::send_line(const std::string& line, double timeout_s) {
  if (fd_ < 0) return false;
  std::string bytes = line + "\n";
  const auto deadline = deadline_after(timeout_s);
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    pollfd p{fd_, POLLOUT, 0};
    const int ready = ::poll(&p, 1, remaining_ms(deadline));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) return false;
    const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      handle_closed();
      return false;
    }
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

Connection::ReadStatus Connection::read_line(std::string& line, double timeout_s) {
  const auto deadline = deadline_after(timeout_s);
  for (;;) {
    const auto newline = buffer_.find('\n');
    if (newline != std::string::npos) {
      line = buffer_.substr(0, newline);
      buffer_.erase(0, newline + 1);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      return ReadStatus::line;
    }
    if (fd_ < 0) return ReadStatus::closed;
    pollfd p{fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, remaining_ms(deadline));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) {
      handle_closed();
      return ReadStatus::closed;
    }
    if (ready == 0) return ReadStatus::timeout;
    char chunk[8192];
    const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      handle_closed();
      return ReadStatus::closed;
    }
    buffer_.append(chunk, static_cast<std::size_t>(n));
  }
}

bool Connection::poll_input() {
  while (fd_ >= 0) {
    pollfd p{fd_, POLLIN, 0};
    const int ready = ::poll(&p, 1, 0);
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) break;
    char chunk[8192];
    const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      handle_closed();
      break;
    }
    buffer_.append(chunk, static_cast<std::size_t>(n));
  }
  // Whole lines become events; a reply cannot be pending here (requests wait for theirs).
  for (auto newline = buffer_.find('\n'); newline != std::string::npos; newline = buffer_.find('\n')) {
    std::string line = buffer_.substr(0, newline);
    buffer_.erase(0, newline + 1);
    Json parsed = Json::parse(line, nullptr, false);
    if (!parsed.is_discarded() && parsed.is_object() && parsed.contains("event")) events_.push_back(std::move(parsed));
  }
  return fd_ >= 0 || !events_.empty();
}

void Connection::drop_events(std::uint64_t sub) {
  std::erase_if(events_, [sub](const Json& event) {
    const auto it = event.find("sub");
    return it != event.end() && it->is_number_unsigned() && it->get<std::uint64_t>() == sub;
  });
}

Result<Json> Connection::request(Json request, double timeout_s) {
  if (fd_ < 0) return connection_error(fmt::format("not connected to {}:{}", host_, port_));
  const std::int64_t id = next_id_++;
  Json out = Json::object();
  out["id"] = id;
  for (auto& [key, value] : request.items())
    if (key != "id") out[key] = value;
  const std::string op = out.value("op", "");
  const bool names_device = op == "read" || op == "write" || op == "command" || op == "subscribe" || op == "info" ||
                            op == "state" || op == "status" || op == "lock" || op == "unlock";
  if (names_device && !device_.empty() && !out.contains("device")) out["device"] = device_;
  if (!send_line(out.dump(-1, ' ', false, Json::error_handler_t::replace), timeout_s))
    return connection_error(fmt::format("cannot send to {}:{}: the connection has ended", host_, port_));
  const auto deadline = deadline_after(timeout_s);
  for (;;) {
    std::string line;
    const double left = std::chrono::duration<double>(deadline - Clock::now()).count();
    switch (read_line(line, left)) {
      case ReadStatus::timeout:
        return Error{client_reason::kTimeout,
                     fmt::format("no reply from {}:{} within {} s to {}", host_, port_, timeout_s, out.value("op", ""))};
      case ReadStatus::closed:
        return connection_error(fmt::format("{}:{} closed the connection", host_, port_));
      case ReadStatus::line:
        break;
    }
    if (auto refusal = daemon_text_refusal(line)) {
      handle_closed();
      return *refusal;
    }
    Json reply = Json::parse(line, nullptr, false);
    if (reply.is_discarded() || !reply.is_object())
      return Error{client_reason::kProtocol, fmt::format("not a JSON reply: {}", line.substr(0, 200))};
    if (reply.contains("event")) {
      if (reply["event"] == "closing" && reply.contains("error")) {
        handle_closed();
        return Error{reply["error"].value("reason", std::string(client_reason::kConnection)),
                     reply["error"].value("desc", std::string("the daemon closed the connection"))};
      }
      events_.push_back(std::move(reply));
      continue;
    }
    const auto reply_id = reply.find("id");
    if (reply_id == reply.end() || !reply_id->is_number_integer() || reply_id->get<std::int64_t>() != id) continue;
    if (reply.value("ok", false)) return reply;
    const Json error = reply.value("error", Json::object());
    return Error{error.value("reason", std::string("UNKNOWN")), error.value("desc", std::string())};
  }
}

Result<Json> Connection::read(const std::vector<std::string>& attrs, double timeout_s) {
  auto reply = request(Json{{"op", "read"}, {"attrs", attrs}}, timeout_s);
  if (!reply) return reply.error();
  return reply.value().value("values", Json::object());
}

Result<Json> Connection::read_value(const std::string& attr, double timeout_s) {
  auto values = read({attr}, timeout_s);
  if (!values) return values.error();
  const Json& reading = values.value()[attr];
  return reading.contains("value") ? reading["value"] : Json();
}

Status Connection::write(const std::string& attr, const Json& value, double timeout_s) {
  auto reply = request(Json{{"op", "write"}, {"attr", attr}, {"value", value}}, timeout_s);
  if (!reply) return reply.error();
  return dev::ok_status();
}

Result<Json> Connection::command(const std::string& name, const Json& arg, double timeout_s) {
  Json request_json{{"op", "command"}, {"name", name}};
  if (!arg.is_null()) request_json["arg"] = arg;
  auto reply = request(std::move(request_json), timeout_s);
  if (!reply) return reply.error();
  return reply.value().contains("result") ? reply.value()["result"] : Json();
}

Result<std::string> Connection::state(double timeout_s) {
  auto reply = request(Json{{"op", "state"}}, timeout_s);
  if (!reply) return reply.error();
  return reply.value().value("state", std::string("UNKNOWN"));
}

Result<std::uint64_t> Connection::subscribe(const std::vector<std::string>& attrs, std::optional<double> period_s,
                                            std::optional<double> abs_change, double timeout_s) {
  Json request_json{{"op", "subscribe"}, {"attrs", attrs}};
  if (period_s) {
    request_json["event"] = "periodic";
    request_json["period"] = *period_s;
  } else {
    request_json["event"] = "change";
    if (abs_change) request_json["abs_change"] = *abs_change;
  }
  auto reply = request(std::move(request_json), timeout_s);
  if (!reply) return reply.error();
  const auto sub = reply.value().find("sub");
  if (sub == reply.value().end() || !sub->is_number_unsigned())
    return Error{client_reason::kProtocol, "the subscribe reply has no \"sub\""};
  return sub->get<std::uint64_t>();
}

Status Connection::unsubscribe(std::uint64_t sub, double timeout_s) {
  auto reply = request(Json{{"op", "unsubscribe"}, {"sub", sub}}, timeout_s);
  drop_events(sub);
  if (!reply) return reply.error();
  return dev::ok_status();
}

Result<Json> Connection::login(const std::string& token, double timeout_s) {
  return request(Json{{"op", "login"}, {"token", token}}, timeout_s);
}

Result<std::string> Connection::lock(const std::string& device, double timeout_s) {
  Json request_json{{"op", "lock"}};
  if (!device.empty()) request_json["device"] = device;
  auto reply = request(std::move(request_json), timeout_s);
  if (!reply) return reply.error();
  return reply.value().value("device", device);
}

Result<std::string> Connection::unlock(const std::string& device, double timeout_s) {
  Json request_json{{"op", "unlock"}};
  if (!device.empty()) request_json["device"] = device;
  auto reply = request(std::move(request_json), timeout_s);
  if (!reply) return reply.error();
  return reply.value().value("device", device);
}

std::optional<Json> Connection::next_event(double timeout_s) {
  const auto deadline = deadline_after(timeout_s);
  for (;;) {
    if (!events_.empty()) {
      Json event = std::move(events_.front());
      events_.pop_front();
      return event;
    }
    std::string line;
    const double left = std::chrono::duration<double>(deadline - Clock::now()).count();
    if (read_line(line, left) != ReadStatus::line) return std::nullopt;
    Json parsed = Json::parse(line, nullptr, false);
    if (!parsed.is_discarded() && parsed.is_object() && parsed.contains("event")) events_.push_back(std::move(parsed));
  }
}

}  // namespace hexapod::clients
