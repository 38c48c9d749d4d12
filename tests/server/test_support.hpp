#pragma once
// A fake hexapod device and a blocking line client over loopback, for the server
// tests. The fake keeps the contract's numbers: z in [-40, 40] mm, every reading
// stamped 1765000000.123 so replies can be compared byte for byte.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <deque>
#include <fmt/format.h>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "hexapod/devices/device.hpp"
#include "hexapod/devices/registry.hpp"
#include "hexapod/server/server.hpp"

namespace hexapod::test {

using Json = nlohmann::json;
inline constexpr double kFixedTime = 1765000000.123;

class FakeDevice : public dev::Device {
 public:
  explicit FakeDevice(std::string name = "sim/hexapod/m3") : name_(std::move(name)) {
    for (const char* axis : {"x", "y", "z", "theta", "phi", "psi"}) values_[axis] = Value{Json(0.0), Json(0.0), dev::Quality::VALID};
    values_["label"] = Value{Json("m3"), Json("m3"), dev::Quality::VALID};
  }

  const std::string& name() const override { return name_; }
  dev::DevState state() const override {
    std::lock_guard lock(mutex_);
    return state_;
  }
  std::string status() const override {
    std::lock_guard lock(mutex_);
    return fmt::format("The device is in {} state.", dev::to_string(state_));
  }

  std::vector<dev::AttributeInfo> attribute_infos() const override {
    std::vector<dev::AttributeInfo> infos;
    for (const char* axis : {"x", "y", "z"}) {
      dev::AttributeInfo info;
      info.name = axis;
      info.type = "double";
      info.writable = true;
      info.unit = "mm";
      info.format = "%.6f";
      info.description = fmt::format("platform translation along {}", axis);
      info.min_value = -40;
      info.max_value = 40;
      infos.push_back(info);
    }
    for (const char* axis : {"theta", "phi", "psi"}) {
      dev::AttributeInfo info;
      info.name = axis;
      info.type = "double";
      info.writable = true;
      info.unit = "deg";
      info.format = "%.4f";
      info.min_value = -5;
      info.max_value = 5;
      infos.push_back(info);
    }
    dev::AttributeInfo position;
    position.name = "position";
    position.type = "double[6]";
    position.unit = "mm, deg";
    position.format = "%.6f";
    infos.push_back(position);
    dev::AttributeInfo label;
    label.name = "label";
    label.type = "string";
    label.writable = true;
    infos.push_back(label);
    dev::AttributeInfo state;
    state.name = "State";
    state.type = "state";
    infos.push_back(state);
    return infos;
  }

  std::vector<dev::CommandInfo> command_infos() const override {
    std::vector<dev::CommandInfo> infos;
    // The verbs of the text console, as a hexapod declares them.
    const std::pair<const char*, const char*> commands[] = {
        {"MoveTo", "move"}, {"MoveRelative", "mvr"}, {"CheckMove", "check"}, {"Stop", "stop"}, {"Abort", "abort"},
        {"Home", "home"},   {"Init", "init"},        {"On", "on"},           {"Off", "off"},   {"Throw", ""}};
    for (const auto& [name, verb] : commands) {
      const std::string n = name;
      const bool stops = n == "Stop" || n == "Abort";
      const bool axes = n == "MoveTo" || n == "MoveRelative" || n == "CheckMove";
      infos.push_back(dev::CommandInfo{.name = name,
                                       .in_type = "{axis: value...}",
                                       .out_type = "void",
                                       .description = std::string("fake ") + name,
                                       .moves = !stops && n != "CheckMove",
                                       .stops = stops,
                                       .arg = axes ? dev::ArgType::AxisValues : dev::ArgType::Void,
                                       .verb = verb});
    }
    return infos;
  }

  dev::Result<dev::AttributeReading> read(const std::string& attr) override {
    std::lock_guard lock(mutex_);
    ++reads_;
    if (attr == "position") {
      Json six = Json::array();
      for (const char* axis : {"x", "y", "z", "theta", "phi", "psi"}) six.push_back(values_.at(axis).value);
      return dev::AttributeReading{six, Json(), dev::Quality::VALID, kFixedTime};
    }
    if (attr == "State") return dev::AttributeReading{Json(dev::to_string(state_)), Json(), dev::Quality::VALID, kFixedTime};
    if (broken_.count(attr)) return dev::Error{dev::reason::kDriveError, "the drive does not answer"};
    const auto it = values_.find(attr);
    if (it == values_.end()) return unknown_attribute(attr);
    return dev::AttributeReading{it->second.value, it->second.w_value, it->second.quality, kFixedTime};
  }

  dev::Status write(const std::string& attr, const Json& value) override {
    std::function<void()> listener;
    {
      std::lock_guard lock(mutex_);
      if (attr == "position" || attr == "State") return dev::Error{dev::reason::kReadOnly, fmt::format("{} is read-only", attr)};
      const auto it = values_.find(attr);
      if (it == values_.end()) return unknown_attribute(attr);
      if (attr == "label") {
        if (!value.is_string()) return dev::Error{dev::reason::kInvalidValue, "label must be a string"};
      } else if (auto error = check_axis(attr, value)) {
        return *error;
      }
      it->second.value = value;
      it->second.w_value = value;
      listener = listener_;
    }
    if (listener) listener();
    return dev::ok_status();
  }

  dev::Result<Json> command(const std::string& name, const Json& arg) override {
    std::function<void()> listener;
    {
      std::lock_guard lock(mutex_);
      commands_.emplace_back(name, arg);
      if (name == "Throw") throw std::runtime_error("the fake device threw");
      if (name == "CheckMove" || name == "MoveTo" || name == "MoveRelative") {
        if (!arg.is_object()) return dev::Error{dev::reason::kInvalidValue, fmt::format("{} takes {{axis: value...}}", name)};
        std::vector<std::string> reasons;
        std::vector<dev::Error> errors;
        for (const auto& [axis, value] : arg.items()) {
          Json target = value;
          if (name == "MoveRelative" && value.is_number() && values_.contains(axis))
            target = values_.at(axis).value.get<double>() + value.get<double>();
          if (auto error = check_axis(axis, target)) {
            reasons.push_back(error->desc);
            errors.push_back(*error);
          }
        }
        if (name == "CheckMove") return Json{{"reachable", reasons.empty()}, {"reasons", reasons}};
        if (!errors.empty()) return errors.front();
        for (const auto& [axis, value] : arg.items()) {
          const double target = name == "MoveRelative" ? values_.at(axis).value.get<double>() + value.get<double>() : value.get<double>();
          values_.at(axis).value = target;
          values_.at(axis).w_value = target;
        }
        listener = listener_;
      } else if (name == "Stop" || name == "Abort" || name == "Home" || name == "Init" || name == "On" || name == "Off") {
        if (name == "Off") state_ = dev::DevState::OFF;
        if (name == "On") state_ = dev::DevState::ON;
        listener = listener_;
      } else {
        return dev::Error{dev::reason::kUnknownCommand, fmt::format("no command named '{}' on {}", name, name_)};
      }
    }
    if (listener) listener();
    return Json();
  }

  void set_update_listener(std::function<void()> listener) override {
    std::lock_guard lock(mutex_);
    listener_ = std::move(listener);
  }

  // ---- for the tests ----
  // What the device's worker does: change a reading, then tell the listener.
  void set(const std::string& attr, Json value, dev::Quality quality = dev::Quality::VALID) {
    std::function<void()> listener;
    {
      std::lock_guard lock(mutex_);
      values_[attr].value = std::move(value);
      values_[attr].quality = quality;
      listener = listener_;
    }
    if (listener) listener();
  }
  // A move starting or ending, as the device's worker reports it.
  void set_state(dev::DevState state) {
    std::function<void()> listener;
    {
      std::lock_guard lock(mutex_);
      state_ = state;
      listener = listener_;
    }
    if (listener) listener();
  }
  void set_broken(const std::string& attr, bool broken) {
    std::function<void()> listener;
    {
      std::lock_guard lock(mutex_);
      if (broken) {
        broken_.insert(attr);
      } else {
        broken_.erase(attr);
      }
      listener = listener_;
    }
    if (listener) listener();
  }
  void fire() {
    std::function<void()> listener;
    {
      std::lock_guard lock(mutex_);
      listener = listener_;
    }
    if (listener) listener();
  }
  Json value(const std::string& attr) const {
    std::lock_guard lock(mutex_);
    return values_.at(attr).value;
  }
  std::vector<std::pair<std::string, Json>> commands() const {
    std::lock_guard lock(mutex_);
    return commands_;
  }
  bool has_listener() const {
    std::lock_guard lock(mutex_);
    return static_cast<bool>(listener_);
  }
  std::size_t reads() const {
    std::lock_guard lock(mutex_);
    return reads_;
  }

 private:
  struct Value {
    Json value;
    Json w_value;
    dev::Quality quality = dev::Quality::VALID;
  };

  dev::Error unknown_attribute(const std::string& attr) const {
    return dev::Error{dev::reason::kUnknownAttribute, fmt::format("no attribute named '{}' on {}", attr, name_)};
  }

  std::optional<dev::Error> check_axis(const std::string& axis, const Json& value) const {
    const bool angle = axis == "theta" || axis == "phi" || axis == "psi";
    if (!angle && axis != "x" && axis != "y" && axis != "z") return unknown_attribute(axis);
    if (!value.is_number())
      return dev::Error{dev::reason::kInvalidValue, fmt::format("{} must be a number, not {}", axis, value.dump())};
    const double v = value.get<double>();
    const double limit = angle ? 5 : 40;
    const char* unit = angle ? "deg" : "mm";
    if (!std::isfinite(v)) return dev::Error{dev::reason::kInvalidValue, fmt::format("{} must be finite", axis)};
    if (v > limit) return dev::Error{dev::reason::kOutOfRange, fmt::format("{} = {} {} is above the maximum {} {}", axis, v, unit, limit, unit)};
    if (v < -limit) return dev::Error{dev::reason::kOutOfRange, fmt::format("{} = {} {} is below the minimum {} {}", axis, v, unit, -limit, unit)};
    return std::nullopt;
  }

  const std::string name_;
  mutable std::mutex mutex_;
  dev::DevState state_ = dev::DevState::ON;
  std::map<std::string, Value> values_;
  std::function<void()> listener_;
  std::vector<std::pair<std::string, Json>> commands_;
  std::set<std::string> broken_;
  std::size_t reads_ = 0;
};

// A blocking client with bounded waits; every wait has a timeout.
class LineClient {
 public:
  // `source`: the loopback address to connect from ("127.0.0.2"), for access rules by address.
  explicit LineClient(std::uint16_t port, int receive_buffer = 0, const char* source = nullptr) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    if (receive_buffer > 0) ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
    if (source) {
      sockaddr_in from{};
      from.sin_family = AF_INET;
      ::inet_pton(AF_INET, source, &from.sin_addr);
      ::bind(fd_, reinterpret_cast<sockaddr*>(&from), sizeof from);
    }
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(port);
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0;
  }
  ~LineClient() {
    if (fd_ >= 0) ::close(fd_);
  }
  LineClient(const LineClient&) = delete;
  LineClient& operator=(const LineClient&) = delete;

  bool connected() const { return connected_; }

  bool send(std::string_view bytes) {
    while (!bytes.empty()) {
      const ssize_t n = ::send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL);
      if (n <= 0) return false;
      bytes.remove_prefix(static_cast<std::size_t>(n));
    }
    return true;
  }
  bool send_line(std::string_view line) { return send(std::string(line) + "\n"); }
  void end_input() { ::shutdown(fd_, SHUT_WR); }

  // The next line without its '\n', or nothing after the timeout or at the end.
  std::optional<std::string> read_line(double timeout_s = 10) {
    const auto deadline = deadline_after(timeout_s);
    for (;;) {
      const auto newline = buffer_.find('\n');
      if (newline != std::string::npos) {
        std::string line = buffer_.substr(0, newline);
        buffer_.erase(0, newline + 1);
        return line;
      }
      if (closed_ || !fill(deadline)) return std::nullopt;
    }
  }

  // True when the server closed the connection (reading and dropping what comes first).
  bool wait_closed(double timeout_s = 10) {
    const auto deadline = deadline_after(timeout_s);
    while (!closed_) {
      buffer_.clear();
      if (!fill(deadline) && !closed_) return false;
    }
    return true;
  }

  // A JSON request: the reply, with the events that came before it kept for next_event().
  Json request(const std::string& line, double timeout_s = 10) {
    send_line(line);
    return next_reply(timeout_s);
  }
  Json next_reply(double timeout_s = 10) {
    for (;;) {
      auto text = read_line(timeout_s);
      if (!text) return Json{{"timeout", true}};
      Json message = Json::parse(*text, nullptr, false);
      if (message.is_object() && message.contains("event")) {
        events_.push_back(std::move(message));
        continue;
      }
      return message;
    }
  }
  Json next_event(double timeout_s = 10) {
    if (!events_.empty()) {
      Json event = std::move(events_.front());
      events_.pop_front();
      return event;
    }
    for (;;) {
      auto text = read_line(timeout_s);
      if (!text) return Json{{"timeout", true}};
      Json message = Json::parse(*text, nullptr, false);
      if (message.is_object() && message.contains("event")) return message;
      replies_.push_back(std::move(message));
    }
  }
  std::deque<Json>& pending_events() { return events_; }
  std::deque<Json>& stray_replies() { return replies_; }

  // A text request answered with one line.
  std::string text(const std::string& line, double timeout_s = 10) {
    send_line(line);
    return read_line(timeout_s).value_or("<timeout>");
  }

 private:
  static std::chrono::steady_clock::time_point deadline_after(double seconds) {
    return std::chrono::steady_clock::now() +
           std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds));
  }
  bool fill(std::chrono::steady_clock::time_point deadline) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) return false;
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left)) <= 0) return false;
    char chunk[65536];
    const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
    if (n <= 0) {
      closed_ = true;
      return false;
    }
    buffer_.append(chunk, static_cast<std::size_t>(n));
    return true;
  }

  int fd_ = -1;
  bool connected_ = false;
  bool closed_ = false;
  std::string buffer_;
  std::deque<Json> events_;
  std::deque<Json> replies_;
};

// A started server on an ephemeral loopback port around one or more fake devices.
struct ServerFixture {
  explicit ServerFixture(server::ServerOptions options = {}, std::vector<std::string> names = {"sim/hexapod/m3"}) {
    for (const auto& name : names) {
      devices.push_back(std::make_shared<FakeDevice>(name));
      registry.add(devices.back());
    }
    options.bind_address = "127.0.0.1";
    options.port = 0;
    // HEXAPOD_TEST_IO_THREADS=2 runs the suite with two io threads (strands under load).
    if (const char* threads = std::getenv("HEXAPOD_TEST_IO_THREADS")) options.io_threads = std::max(1, std::atoi(threads));
    server = std::make_unique<server::Server>(registry, options);
    auto started = server->start();
    if (!started) throw std::runtime_error(started.error().desc);
  }
  ~ServerFixture() {
    server->stop();
    server->wait();
  }
  FakeDevice& device(std::size_t i = 0) { return *devices.at(i); }
  std::uint16_t port() const { return server->port(); }

  std::vector<std::shared_ptr<FakeDevice>> devices;
  dev::Registry registry;
  std::unique_ptr<server::Server> server;
};

// Polls `condition` every millisecond for at most `timeout_s`.
template <class Condition>
bool eventually(Condition condition, double timeout_s = 10) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (condition()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return condition();
}

}  // namespace hexapod::test
