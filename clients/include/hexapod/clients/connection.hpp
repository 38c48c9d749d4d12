#pragma once
// A blocking JSON-lines connection to hexapodd, for the command-line clients.
// Each request gets the next id and waits (bounded) for the reply with that id;
// events that arrive meanwhile are kept, in order, for next_event(). Replies are
// parsed with their keys in the daemon's order, so that what a client prints
// follows what the daemon sent. docs/clients.md and docs/protocol.md describe the
// protocol.
#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hexapod/devices/error.hpp"

namespace hexapod::clients {

using Json = nlohmann::ordered_json;
using dev::Error;
using dev::Result;
using dev::Status;

// Reasons of errors that the client itself reports (the daemon's are in dev::reason).
namespace client_reason {
inline constexpr const char* kConnection = "CONNECTION";  // cannot connect, or the connection ended
inline constexpr const char* kTimeout = "TIMEOUT";        // no reply within the timeout
inline constexpr const char* kProtocol = "PROTOCOL";      // the daemon sent something that is not a reply
}  // namespace client_reason

class Connection {
 public:
  Connection() = default;
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // Connects to `host` (a name or an address) on `port` within `timeout_s`.
  Status connect(const std::string& host, int port, double timeout_s = 5.0);
  void close();
  bool connected() const { return fd_ >= 0; }
  const std::string& host() const { return host_; }
  int port() const { return port_; }

  // The device named in every request that names none itself (empty: the
  // daemon's only device, or the one selected on this connection).
  void set_device(std::string device) { device_ = std::move(device); }
  const std::string& device() const { return device_; }

  // Sends `request` with a fresh "id" and returns the whole reply object when it
  // says "ok":true. A refusal returns the daemon's {reason, desc}; no reply within
  // `timeout_s` returns TIMEOUT, a closed connection CONNECTION. A daemon that
  // turns the connection away (an address its access list does not name) sends one
  // text line "ERROR REASON: desc" and closes: that is returned as {REASON, desc}.
  Result<Json> request(Json request, double timeout_s = 10.0);

  // Shorthands over request(). Values are in the protocol's units (mm, deg).
  Result<Json> read(const std::vector<std::string>& attrs, double timeout_s = 10.0);  // the "values" object
  Result<Json> read_value(const std::string& attr, double timeout_s = 10.0);          // values[attr].value
  Status write(const std::string& attr, const Json& value, double timeout_s = 10.0);
  Result<Json> command(const std::string& name, const Json& arg = nullptr, double timeout_s = 10.0);  // "result" or null
  Result<std::string> state(double timeout_s = 10.0);
  // A subscription's id. `period_s` set: periodic events, else change events.
  Result<std::uint64_t> subscribe(const std::vector<std::string>& attrs, std::optional<double> period_s,
                                  std::optional<double> abs_change = std::nullopt, double timeout_s = 10.0);
  Status unsubscribe(std::uint64_t sub, double timeout_s = 10.0);
  // `login`: the reply's {"user", "role"} (docs/security.md). The token is sent, never kept.
  Result<Json> login(const std::string& token, double timeout_s = 10.0);
  // `lock`, `unlock` of `device` (empty: the connection's device): the device's name.
  Result<std::string> lock(const std::string& device = "", double timeout_s = 10.0);
  Result<std::string> unlock(const std::string& device = "", double timeout_s = 10.0);

  // The next event line ({"event":...}), waiting at most `timeout_s`; nothing on
  // timeout or when the connection ended.
  std::optional<Json> next_event(double timeout_s);
  // Events already received, without waiting.
  bool has_event() const { return !events_.empty(); }
  // Reads what the socket holds without blocking (events are queued). False when
  // the connection has ended.
  bool poll_input();
  // Drops queued events of a subscription that has ended.
  void drop_events(std::uint64_t sub);

  // The socket, for a caller that waits on it together with other files.
  int fd() const { return fd_; }

 private:
  bool send_line(const std::string& line, double timeout_s);
  // One complete line from the buffer or the socket within `timeout_s`.
  enum class ReadStatus { line, timeout, closed };
  ReadStatus read_line(std::string& line, double timeout_s);
  void handle_closed();

  int fd_ = -1;
  std::string host_;
  int port_ = 0;
  std::string device_;
  std::string buffer_;
  std::deque<Json> events_;
  std::int64_t next_id_ = 1;
};

}  // namespace hexapod::clients
