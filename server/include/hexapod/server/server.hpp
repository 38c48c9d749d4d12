#pragma once
// The hexapodd network front: one TCP port, many clients, JSON lines and the text
// console on the same connection, events pushed on it (docs/protocol.md).
//
//   hexapod::dev::Registry registry;  registry.add(device);
//   hexapod::server::ServerOptions options;  options.port = 0;
//   hexapod::server::Server server(registry, options);
//   if (auto bound = server.bind(); !bound) { /* bound.error().desc: the port is taken */ }
//   ... create and start the devices, registry.add(device) ...
//   if (auto started = server.start(); !started) { /* started.error().desc */ }
//   log("listening on port {}", server.port());
//   server.wait();     // returns after stop()
//
// stop() may be called from any thread, including an asio::signal_set handler on
// io_context() or a thread woken by a signal (never from inside a raw signal handler).
#include <boost/asio/io_context.hpp>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hexapod/devices/registry.hpp"
#include "hexapod/server/access.hpp"
#include "hexapod/server/device_locks.hpp"
#include "hexapod/server/stats.hpp"

namespace hexapod::server {

// The HTTP port (docs/panel.md): the panel's static files and, at /ws, the JSON
// protocol over WebSocket, one message a frame, served by the same sessions as the
// TCP port (same access rules, roles, tokens, lock, limits).
struct HttpOptions {
  bool enabled = false;
  std::string bind_address = "127.0.0.1";  // anything but loopback needs access rules, as for the TCP port
  std::uint16_t port = 8025;               // 0: any free port; http_port() tells which
  // Names the page may be opened by besides IP literals, "localhost" and this machine's
  // host name: a Host header naming anything else is refused (DNS rebinding).
  std::vector<std::string> hosts;
  std::size_t max_connections = 64;        // HTTP connections not (yet) WebSockets; beyond, 503
};

struct ServerOptions {
  std::string bind_address = "127.0.0.1";
  std::uint16_t port = 5025;                // 0: any free port; port() tells which
  std::size_t max_line_length = 8192;       // bytes; a longer line is answered LINE_TOO_LONG and discarded
  std::size_t max_queued_events = 256;      // per session; beyond, events are coalesced or dropped
  std::size_t max_queued_reply_bytes = 1 << 20;  // per session; beyond, the session stops reading requests
  double idle_timeout = 0;                  // s without any byte from the client before closing; 0: never
  std::size_t max_sessions = 256;           // ordinary connections; beyond, the reserved slots
  std::size_t max_sessions_per_address = 64;  // ordinary slots one client address may hold; beyond, the reserved slots
  std::size_t reserved_sessions = 8;        // beyond max_sessions: served Stop, Abort, state and status only
  std::size_t max_subscriptions_per_session = 64;
  int socket_send_buffer = 0;               // bytes (SO_SNDBUF of client sockets); 0: the system's default
  int io_threads = 1;                       // threads running the io_context
  // Unused: device calls run on lanes of their own, two per device (docs/protocol.md);
  // kept so that configuration files that set it still load.
  int device_threads = 2;
  AccessOptions access;                     // who may connect and act (docs/security.md); none: loopback only
  int max_failed_logins = 5;                // per connection; the connection is closed after that many
  HttpOptions http;                         // off unless enabled
};

class Server {
 public:
  // The registry and its devices must outlive the server. The server installs
  // each device's update listener between start() and stop().
  Server(const dev::Registry& registry, ServerOptions options);
  ~Server();  // stop() and wait()
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  // Binds and listens, serving nobody yet: clients that connect wait in the backlog
  // until start(). hexapodd binds before it touches any drive, so that a second
  // daemon on a taken port fails before it disturbs the first one's controller.
  // With options.http enabled, its port is bound too, and checked the same way.
  // Fails with reason NOT_ALLOWED and "127.0.0.1:5025 is in use" when another
  // program listens there, INTERNAL (naming the address) for other socket errors,
  // PERMISSION_DENIED or INVALID_VALUE when the access options do not allow it
  // (a non-loopback address without rules, a bad rule, an unsafe tokens file).
  dev::Status bind();
  // Binds (unless bind() did) and starts serving: the io, device and event threads
  // and each registered device's update listener. Returns at once. The devices of
  // the registry are those present now.
  dev::Status start();
  // The port actually bound (the chosen one when options.port was 0); 0 before start().
  std::uint16_t port() const;
  // The HTTP port bound (options.http); 0 when it is off or not yet bound.
  std::uint16_t http_port() const;
  // Blocks until stop() has closed every session and the threads have ended.
  void wait();
  // Orderly stop: no more connections, every subscription cancelled, every
  // session closed. Thread-safe, idempotent, returns at once.
  void stop();
  bool stopped() const;

  // Replaces who may connect and the tokens (SIGHUP in hexapodd): the rules and the
  // tokens file are checked as bind() checks them, and on any refusal the rules in
  // force stay. Open connections are kept with the role they have; new connections
  // and logins see the new policy. Thread-safe. The other options are not reloaded
  // (options() keeps the access options the server was made with).
  dev::Status reload_access(const AccessOptions& access);
  // The policy in force (a snapshot).
  std::shared_ptr<const AccessPolicy> access_policy() const;

  ServerStats stats() const;
  // The devices' locks, shared with the other front ends (Tango): one lock per device.
  DeviceLocks& locks();
  // For an asio::signal_set or timers of the caller; runs on the server's io threads.
  boost::asio::io_context& io_context();
  const ServerOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hexapod::server
