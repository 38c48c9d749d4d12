#include "hexapod/server/server.hpp"

#include <atomic>
#include <boost/asio/executor_work_guard.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>
#include <boost/asio/write.hpp>
#include <exception>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "hexapod/server/event_hub.hpp"
#include "session.hpp"

namespace hexapod::server {

namespace asio = boost::asio;
using asio::ip::tcp;
namespace reason = dev::reason;

struct Server::Impl {
  Impl(const dev::Registry& registry_, ServerOptions options_)
      : registry(registry_),
        options(std::move(options_)),
        device_pool(static_cast<std::size_t>(std::max(1, options.device_threads))),
        event_pool(std::max<std::size_t>(1, registry_.devices().size())),  // a slow device delays only its own events
        hub(io, event_pool, registry),
        context{options, registry, Dispatcher(registry), hub, device_pool, {}, {}, policy, locks},
        acceptor(asio::make_strand(io)),
        retry_timer(acceptor.get_executor()),
        pending_socket(asio::make_strand(io)) {
    context.server_stats = [this] { return stats(); };
    context.unregister = [this](std::uint64_t id) {
      std::lock_guard lock(sessions_mutex);
      sessions.erase(id);
    };
  }

  void accept_next() {
    pending_socket = tcp::socket(asio::make_strand(io));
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
    boost::system::error_code peer_ec;
    const auto peer = pending_socket.remote_endpoint(peer_ec);
    const std::optional<Role> role = peer_ec ? std::nullopt : policy.role_of(peer.address());
    if (!role) {
      const std::string who = peer_ec ? std::string("an unknown address") : peer.address().to_string();
      spdlog::warn("connection from {} refused: no access rule lets it in", who);
      refuse(std::move(pending_socket),
             fmt::format("ERROR {}: {} is not in this server's access list; ask the beamline's control staff\n",
                         reason::kPermissionDenied, who));
      accept_next();
      return;
    }
    std::shared_ptr<Session> session;
    {
      std::lock_guard lock(sessions_mutex);
      if (sessions.size() < options.max_sessions) {
        const std::uint64_t id = next_session_id++;
        session = std::make_shared<Session>(std::move(pending_socket), context, id, *role);
        sessions.emplace(id, session);
        ++accepted;
      }
    }
    if (session) {
      session->start();
    } else {
      spdlog::warn("connection refused: {} connections open (the maximum)", options.max_sessions);
      refuse(std::move(pending_socket),
             fmt::format("ERROR {}: this server takes at most {} connections; try again later\n", reason::kNotAllowed,
                         options.max_sessions));
    }
    accept_next();
  }

  void refuse(tcp::socket socket, std::string why) {
    ++refused;
    auto refused_socket = std::make_shared<tcp::socket>(std::move(socket));
    auto message = std::make_shared<std::string>(std::move(why));
    asio::async_write(*refused_socket, asio::buffer(*message), [refused_socket, message](const boost::system::error_code&, std::size_t) {
      boost::system::error_code ignored;
      refused_socket->shutdown(tcp::socket::shutdown_both, ignored);
      refused_socket->close(ignored);
    });
  }

  void shutdown() {
    // On the acceptor's strand.
    boost::system::error_code ignored;
    acceptor.close(ignored);
    retry_timer.cancel();
    hub.stop();
    std::vector<std::shared_ptr<Session>> open;
    {
      std::lock_guard lock(sessions_mutex);
      for (auto& [id, weak] : sessions)
        if (auto session = weak.lock()) open.push_back(std::move(session));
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
    std::vector<std::shared_ptr<Session>> open;
    {
      std::lock_guard lock(sessions_mutex);
      for (auto& [id, weak] : sessions)
        if (auto session = weak.lock()) open.push_back(std::move(session));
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
    device_pool.join();
    event_pool.join();
  }

  const dev::Registry& registry;
  const ServerOptions options;
  AccessPolicy policy;  // set by start(), before the first accept
  DeviceLocks locks;
  // Declaration order is destruction order reversed: the io_context outlives
  // everything that holds its sockets and timers.
  asio::io_context io;
  asio::thread_pool device_pool;
  asio::thread_pool event_pool;  // the event hub's reads, apart from client requests
  EventHub hub;
  ServerContext context;
  tcp::acceptor acceptor;
  asio::steady_timer retry_timer;
  tcp::socket pending_socket;
  std::optional<asio::executor_work_guard<asio::io_context::executor_type>> work;
  std::vector<std::thread> io_threads;
  std::mutex join_mutex;

  std::mutex sessions_mutex;
  std::map<std::uint64_t, std::weak_ptr<Session>> sessions;
  std::uint64_t next_session_id = 1;
  std::atomic<std::uint64_t> accepted{0};
  std::atomic<std::uint64_t> refused{0};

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

dev::Status Server::start() {
  Impl& s = *impl_;
  if (s.stopping.load()) return dev::Error{reason::kNotAllowed, "the server was stopped"};
  if (s.started.exchange(true)) return dev::Error{reason::kNotAllowed, "the server is already started"};
  if (auto allowed = check_bind(s.options.bind_address, s.options.access); !allowed) return allowed.error();
  auto policy = AccessPolicy::load(s.options.access);
  if (!policy) return policy.error();
  s.policy = std::move(policy.value());
  const std::string where = fmt::format("{}:{}", s.options.bind_address, s.options.port);
  boost::system::error_code ec;
  const auto address = asio::ip::make_address(bind_host(s.options.bind_address), ec);
  if (ec) return dev::Error{reason::kInternal, fmt::format("bad bind address '{}': {}", s.options.bind_address, ec.message())};
  const tcp::endpoint endpoint(address, s.options.port);
  if (s.acceptor.open(endpoint.protocol(), ec); ec)
    return dev::Error{reason::kInternal, fmt::format("cannot open a socket for {}: {}", where, ec.message())};
  s.acceptor.set_option(tcp::acceptor::reuse_address(true), ec);
  if (s.acceptor.bind(endpoint, ec); ec) return dev::Error{reason::kInternal, fmt::format("cannot bind {}: {}", where, ec.message())};
  if (s.acceptor.listen(asio::socket_base::max_listen_connections, ec); ec)
    return dev::Error{reason::kInternal, fmt::format("cannot listen on {}: {}", where, ec.message())};
  s.bound_port = s.acceptor.local_endpoint(ec).port();

  s.hub.start();
  s.work.emplace(s.io.get_executor());
  asio::post(s.acceptor.get_executor(), [&s] { s.accept_next(); });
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

std::uint16_t Server::port() const { return impl_->bound_port.load(); }

void Server::wait() { impl_->join(); }

void Server::stop() {
  Impl& s = *impl_;
  if (s.stopping.exchange(true)) return;
  if (!s.started.load()) return;
  asio::post(s.acceptor.get_executor(), [&s] { s.shutdown(); });
}

bool Server::stopped() const { return impl_->stopping.load(); }

ServerStats Server::stats() const { return impl_->stats(); }

asio::io_context& Server::io_context() { return impl_->io; }

const ServerOptions& Server::options() const { return impl_->options; }

}  // namespace hexapod::server
