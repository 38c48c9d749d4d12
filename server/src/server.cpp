#include "hexapod/server/server.hpp"

#include <algorithm>
#include <atomic>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>
#include <exception>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <thread>

#include "hexapod/server/event_hub.hpp"
#include "http_front.hpp"
#include "listen.hpp"
#include "session.hpp"

namespace hexapod::server {

namespace asio = boost::asio;
using asio::ip::tcp;
namespace reason = dev::reason;

struct Server::Impl {
  Impl(const dev::Registry& registry_, ServerOptions options_)
      : registry(registry_),
        options(std::move(options_)),
        hub(io, registry),
        context{options, registry, Dispatcher(registry), hub, lanes, {}, {}, policy, locks},
        acceptor(asio::make_strand(io)),
        retry_timer(acceptor.get_executor()),
        pending_socket(asio::make_strand(io)) {
    if (options.http.enabled)
      http = std::make_unique<HttpFront>(io, options, policy, [this](std::shared_ptr<Transport> transport, Role role) {
        if (!stopping.load()) admit(std::move(transport), role);
      });
    context.server_stats = [this] { return stats(); };
    context.unregister = [this](std::uint64_t id) {
      std::lock_guard lock(sessions_mutex);
      forget(id);
    };
  }

  // The caller holds sessions_mutex. A session evicted from a reserved slot is
  // forgotten at once (its close comes later, on its strand).
  void forget(std::uint64_t id) {
    const auto it = sessions.find(id);
    if (it == sessions.end()) return;
    if (it->second.reserved) {
      reserved_ids.erase(id);
    } else if (--per_address[it->second.address] == 0) {
      per_address.erase(it->second.address);
    }
    sessions.erase(it);
  }

  // Where a connection's handlers run. One io thread runs every handler in turn, so a
  // strand per connection would only add its queue and its lock to each of them.
  asio::any_io_executor connection_executor() {
    if (options.io_threads <= 1) return io.get_executor();
    return asio::make_strand(io);
  }

  void accept_next() {
    pending_socket = tcp::socket(connection_executor());
    acceptor.async_accept(pending_socket, [this](const boost::system::error_code& ec) { on_accept(ec); });
  }

  void on_accept(const boost::system::error_code& ec) {
    if (stopping.load() || ec == asio::error::operation_aborted) return;
    if (ec) {
      spdlog::warn("accept failed: {}", ec.message());
      // Out of descriptors or a connection reset before accept: try again shortly,
      // without spinning.
      retry_timer.expires_after(std::chrono::milliseconds(50));
      retry_timer.async_wait([this](const boost::system::error_code& wait_ec) {
        if (!wait_ec && !stopping.load()) accept_next();
      });
      return;
    }
    auto transport = make_tcp_transport(std::move(pending_socket), options.socket_send_buffer);
    const bool known = transport->peer() != "?";
    const std::optional<Role> role = known ? policy.get()->role_of(transport->address()) : std::nullopt;
    if (!role) {
      const std::string who = known ? transport->address().to_string() : std::string("an unknown address");
      spdlog::warn("connection from {} refused: no access rule lets it in", who);
      refuse(std::move(transport),
             fmt::format("ERROR {}: {} is not in this server's access list; ask the beamline's control staff\n",
                         reason::kPermissionDenied, who));
      accept_next();
      return;
    }
    admit(std::move(transport), *role);
    accept_next();
  }

  // A connection let in, from the TCP port or the HTTP port's WebSocket: an ordinary
  // slot, a reserved one, or a refusal naming the limit.
  void admit(std::shared_ptr<Transport> transport, Role role) {
    const std::string address = transport->address().to_string();
    std::shared_ptr<Session> session;
    std::shared_ptr<Session> evicted;
    std::string limit;  // why the connection gets no ordinary slot; empty: it does
    {
      std::lock_guard lock(sessions_mutex);
      const auto held = per_address.find(address);
      const std::size_t of_address = held == per_address.end() ? 0 : held->second;
      if (of_address >= options.max_sessions_per_address) {
        limit = fmt::format("{} already has {} connection{} open, the most one address may hold "
                            "(max_sessions_per_address = {})",
                            address, of_address, of_address == 1 ? "" : "s", options.max_sessions_per_address);
      } else if (sessions.size() - reserved_ids.size() >= options.max_sessions) {
        const std::size_t open = sessions.size() - reserved_ids.size();
        limit = fmt::format("the server has {} connection{} open, its maximum (max_sessions = {})", open,
                            open == 1 ? "" : "s", options.max_sessions);
      }
      if (limit.empty() || options.reserved_sessions > 0) {
        if (!limit.empty() && reserved_ids.size() >= options.reserved_sessions) evicted = make_room_in_reserve(address);
        const std::uint64_t id = next_session_id++;
        session = std::make_shared<Session>(transport, context, id, role, limit);
        sessions.emplace(id, Entry{session, address, !limit.empty()});
        if (limit.empty()) {
          ++per_address[address];
        } else {
          reserved_ids.insert(id);
        }
        ++accepted;
      }
    }
    if (evicted) {
      spdlog::warn("connection {} closed: its reserved slot goes to a newer connection from {}", evicted->id(), address);
      evicted->close_for_room();
    }
    if (session) {
      if (!limit.empty()) spdlog::warn("connection {} in a reserved slot (Stop, Abort, state and status only): {}", session->id(), limit);
      session->start();
    } else {
      spdlog::warn("connection from {} refused: {}", address, limit);
      refuse(std::move(transport), fmt::format("ERROR {}: {}; try again later\n", reason::kNotAllowed, limit));
    }
  }

  // The caller holds sessions_mutex and the reserve is full. The newest connection
  // is the likeliest to have a Stop to send, so a reserved slot is taken from the
  // address that would hold the most of them, the newcomer counted (a flood from one
  // client evicts its own), its oldest connection first.
  std::shared_ptr<Session> make_room_in_reserve(const std::string& newcomer) {
    std::map<std::string, std::size_t> by_address{{newcomer, 1}};
    for (const std::uint64_t id : reserved_ids) ++by_address[sessions.at(id).address];
    std::string crowded;
    std::size_t most = 0;
    for (const auto& [address, count] : by_address)
      if (count > most || (count == most && address == newcomer)) {
        most = count;
        crowded = address;
      }
    if (std::none_of(reserved_ids.begin(), reserved_ids.end(),
                     [&](std::uint64_t id) { return sessions.at(id).address == crowded; }))
      crowded = sessions.at(*reserved_ids.begin()).address;  // the newcomer's first: the oldest goes
    for (const std::uint64_t id : reserved_ids) {
      if (sessions.at(id).address != crowded) continue;
      auto session = sessions.at(id).session.lock();
      forget(id);
      return session;
    }
    return nullptr;
  }

  // One line saying why, then the connection is closed.
  void refuse(std::shared_ptr<Transport> transport, std::string why) {
    ++refused;
    auto message = std::make_shared<std::string>(std::move(why));
    asio::post(transport->executor(), [transport, message] {
      transport->async_write({asio::buffer(*message)}, [transport, message](const boost::system::error_code&, std::size_t) {
        transport->close();
      });
    });
  }

  void shutdown() {
    // On the acceptor's strand.
    boost::system::error_code ignored;
    acceptor.close(ignored);
    retry_timer.cancel();
    if (http) http->stop();
    hub.stop();
    std::vector<std::shared_ptr<Session>> open;
    {
      std::lock_guard lock(sessions_mutex);
      for (auto& [id, entry] : sessions)
        if (auto session = entry.session.lock()) open.push_back(std::move(session));
    }
    for (auto& session : open) session->close();
    work.reset();
  }

  ServerStats stats() {
    ServerStats s;
    s.sessions_accepted = accepted.load();
    s.sessions_refused = refused.load();
    s.idle_closed = context.idle_closed.load();
    s.requests = context.requests.load();
    s.errors = context.errors.load();
    s.events_sent = context.events_sent.load();
    s.events_dropped = context.events_dropped.load();
    s.lines_too_long = context.lines_too_long.load();
    s.subscriptions = hub.count();
    s.periodic_ticks_skipped = hub.ticks_skipped();
    s.waits = hub.wait_count();
    std::vector<std::shared_ptr<Session>> open;
    {
      std::lock_guard lock(sessions_mutex);
      s.sessions_reserved = reserved_ids.size();
      for (auto& [id, entry] : sessions)
        if (auto session = entry.session.lock()) open.push_back(std::move(session));
    }
    s.sessions_active = open.size();
    for (const auto& session : open) s.sessions.push_back(session->stats());
    return s;
  }

  void join() {
    std::lock_guard lock(join_mutex);
    for (auto& thread : io_threads)
      if (thread.joinable()) thread.join();
    io_threads.clear();
    // Device calls still queued finish here, before the hub and the sessions they
    // refer to are destroyed.
    lanes.join();
    if (event_pool) event_pool->join();
    // Handlers the io threads left queued (a periodic subscription's first tick, posted
    // from the event pool as the server stopped) hold the hub's channels, whose strands
    // are the event pool's: they run now (the hub is stopped: they do nothing) and are
    // gone before the pool, not destroyed with the io_context after it (a use after free
    // the sanitizer build saw once in Lifecycle.StopClosesEveryClientAndWaitReturns).
    io.restart();
    io.poll();
  }

  struct Entry {
    std::weak_ptr<Session> session;
    std::string address;  // the client's, without the port
    bool reserved = false;
  };

  const dev::Registry& registry;
  const ServerOptions options;
  SharedAccessPolicy policy;  // set by bind(), before the first accept; replaced by reload_access()
  DeviceLocks locks;
  // Declaration order is destruction order reversed: the io_context outlives
  // everything that holds its sockets and timers.
  asio::io_context io;
  // Where device calls run: two lanes per device (device_lanes.hpp), made by start().
  DeviceLanes lanes;
  // The event hub's reads, apart from client requests; one thread per device (a slow
  // device delays only its own events), made by start() once the devices are known.
  std::unique_ptr<asio::thread_pool> event_pool;
  EventHub hub;
  ServerContext context;
  tcp::acceptor acceptor;
  asio::steady_timer retry_timer;
  tcp::socket pending_socket;
  std::unique_ptr<HttpFront> http;  // the panel's port (options.http), when enabled
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work;
  std::vector<std::thread> io_threads;
  std::mutex join_mutex;

  std::mutex sessions_mutex;
  std::map<std::uint64_t, Entry> sessions;
  std::map<std::string, std::size_t> per_address;  // open ordinary sessions by client address
  std::set<std::uint64_t> reserved_ids;            // sessions in reserved slots, oldest first
  std::uint64_t next_session_id = 1;
  std::atomic<std::uint64_t> accepted{0};
  std::atomic<std::uint64_t> refused{0};

  bool bound = false;  // by bind() or start(), on the caller's thread
  std::atomic<bool> started{false};
  std::atomic<bool> stopping{false};
  std::atomic<std::uint16_t> bound_port{0};
};

Server::Server(const dev::Registry& registry, ServerOptions options)
    : impl_(std::make_unique<Impl>(registry, std::move(options))) {}

Server::~Server() {
  stop();
  wait();
}

dev::Status Server::bind() {
  Impl& s = *impl_;
  if (s.stopping.load()) return dev::Error{reason::kNotAllowed, "the server was stopped"};
  if (s.bound) return dev::ok_status();
  if (auto allowed = check_bind(s.options.bind_address, s.options.access); !allowed) return allowed.error();
  auto policy = AccessPolicy::load(s.options.access);
  if (!policy) return policy.error();
  s.policy.set(std::move(policy.value()));
  std::uint16_t port = 0;
  if (auto listening = listen_on(s.acceptor, s.options.bind_address, s.options.port, port); !listening)
    return listening.error();
  if (s.http) {
    if (auto listening = s.http->bind(); !listening) {
      boost::system::error_code ignored;
      s.acceptor.close(ignored);
      return listening.error();
    }
  }
  s.bound_port = port;
  s.bound = true;
  return dev::ok_status();
}

dev::Status Server::start() {
  Impl& s = *impl_;
  if (s.stopping.load()) return dev::Error{reason::kNotAllowed, "the server was stopped"};
  if (s.started.load()) return dev::Error{reason::kNotAllowed, "the server is already started"};
  if (auto bound = bind(); !bound) return bound;
  if (s.started.exchange(true)) return dev::Error{reason::kNotAllowed, "the server is already started"};

  s.lanes.start(s.registry);
  s.event_pool = std::make_unique<asio::thread_pool>(std::max<std::size_t>(1, s.registry.devices().size()));
  s.hub.start(*s.event_pool);
  s.work.emplace(s.io.get_executor());
  asio::post(s.acceptor.get_executor(), [&s] { s.accept_next(); });
  if (s.http) s.http->start();
  const int threads = std::max(1, s.options.io_threads);
  for (int i = 0; i < threads; ++i) {
    s.io_threads.emplace_back([&s] {
      for (;;) {
        try {
          s.io.run();
          return;
        } catch (const std::exception&) {
          // A handler threw: the session concerned is lost, the server carries on.
        }
      }
    });
  }
  return dev::ok_status();
}

dev::Status Server::reload_access(const AccessOptions& access) {
  Impl& s = *impl_;
  if (auto allowed = check_bind(s.options.bind_address, access); !allowed) return allowed.error();
  auto policy = AccessPolicy::load(access);
  if (!policy) return policy.error();
  s.policy.set(std::move(policy.value()));
  return dev::ok_status();
}

std::shared_ptr<const AccessPolicy> Server::access_policy() const { return impl_->policy.get(); }

std::uint16_t Server::port() const { return impl_->bound_port.load(); }

std::uint16_t Server::http_port() const { return impl_->http ? impl_->http->port() : 0; }

void Server::wait() { impl_->join(); }

void Server::stop() {
  Impl& s = *impl_;
  if (s.stopping.exchange(true)) return;
  if (!s.started.load()) return;
  asio::post(s.acceptor.get_executor(), [&s] { s.shutdown(); });
}

bool Server::stopped() const { return impl_->stopping.load(); }

DeviceLocks& Server::locks() { return impl_->locks; }

ServerStats Server::stats() const { return impl_->stats(); }

asio::io_context& Server::io_context() { return impl_->io; }

const ServerOptions& Server::options() const { return impl_->options; }

}  // namespace hexapod::server
