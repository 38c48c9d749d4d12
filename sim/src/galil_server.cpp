#include "hexapod/sim/galil_server.hpp"

#include <utility>
#include <boost/asio.hpp>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <optional>
#include <set>
#include <string_view>
#include <vector>

#include "hexapod/sim/galil_assumptions.hpp"
#include "hexapod/sim/pacing.hpp"

namespace hexapod::sim {

namespace asio = boost::asio;
using asio::ip::tcp;
using asio::ip::udp;
using HandleKind = GalilEmulator::HandleKind;

namespace {
constexpr std::size_t kMaxQueuedBytes = 8u << 20;  // a reader this far behind is dropped
constexpr double kMaxCatchUp = 0.25;               // s of simulated time per pacing step
constexpr std::size_t kMaxDatagramBytes = 65507;   // the largest UDP payload over IPv4
constexpr int kPortAttempts = 16;                  // port 0: tries to find a number free for TCP and UDP
}  // namespace

struct GalilServer::Impl : std::enable_shared_from_this<GalilServer::Impl> {
  struct Session : std::enable_shared_from_this<Session> {
    Session(tcp::socket s, int h, std::weak_ptr<Impl> o, std::string r)
        : socket(std::move(s)), handle(h), owner(std::move(o)), reached(std::move(r)) {}
    tcp::socket socket;
    int handle;
    std::weak_ptr<Impl> owner;
    std::string reached;  // the local address the client connected to
    std::array<char, 1024> buffer{};
    std::deque<std::string> queue;
    std::size_t queued = 0;
    bool writing = false;
    bool closed = false;

    void start() { read(); }
    void read() {
      auto self = shared_from_this();
      socket.async_read_some(asio::buffer(buffer), [self](boost::system::error_code ec, std::size_t n) {
        auto owner = self->owner.lock();
        if (ec || !owner) {
          if (owner) owner->close(self);
          return;
        }
        owner->catch_up();
        owner->report_commands(self->reached, self->handle, std::string_view(self->buffer.data(), n));
        self->send(owner->emulator.receive(self->handle, std::string_view(self->buffer.data(), n)));
        self->send(owner->emulator.take_output(self->handle));
        if (!self->closed) self->read();
      });
    }
    void send(std::string bytes) {
      if (bytes.empty() || closed) return;
      queued += bytes.size();
      if (queued > kMaxQueuedBytes) {
        if (auto owner = this->owner.lock()) owner->close(shared_from_this());
        return;
      }
      queue.push_back(std::move(bytes));
      if (!writing) write();
    }
    void write() {
      writing = true;
      auto self = shared_from_this();
      asio::async_write(socket, asio::buffer(queue.front()), [self](boost::system::error_code ec, std::size_t) {
        if (ec) {
          if (auto owner = self->owner.lock()) owner->close(self);
          return;
        }
        self->queued -= self->queue.front().size();
        self->queue.pop_front();
        self->writing = false;
        if (!self->queue.empty() && !self->closed) self->write();
      });
    }
  };

  // One address served: TCP and UDP on the port number.
  struct Listener {
    explicit Listener(asio::io_context& io, std::string a) : address(std::move(a)), acceptor(io), datagrams(io) {}
    std::string address;
    tcp::acceptor acceptor;
    udp::socket datagrams;                  // the UDP socket on the TCP port's number
    std::array<char, 65536> datagram_in{};  // the datagram being received
    udp::endpoint datagram_sender;          // ... and its sender
  };
  struct UdpSender {
    udp::endpoint endpoint;
    Listener* listener = nullptr;  // whose socket it sent to (and the replies leave from)
    bool operator==(const UdpSender&) const = default;
  };

  Impl(asio::io_context& io_context, GalilEmulator& e, GalilServerOptions o)
      : io(io_context),
        emulator(e),
        options(std::move(o)),
        timer(io_context),
        pacer(options.time_scale, e.controller().time()) {
    listeners.push_back(std::make_unique<Listener>(io_context, options.bind_address));
    for (const std::string& a : options.also_bind) listeners.push_back(std::make_unique<Listener>(io_context, a));
    bind();
  }

  asio::io_context& io;
  GalilEmulator& emulator;
  GalilServerOptions options;
  std::vector<std::unique_ptr<Listener>> listeners;  // the first: bind_address, then also_bind
  asio::steady_timer timer;
  WallClockPacer pacer;
  std::uint16_t bound_port = 0;
  std::set<std::shared_ptr<Session>> sessions;
  std::uint64_t accepted = 0;
  std::array<std::optional<UdpSender>, assumed::kHandles> udp_senders;  // each handle's UDP sender, if any
  std::array<std::string, assumed::kHandles> partial_lines;  // each handle's command line so far (on_command)
  bool stopped = false;

  // TCP and UDP on the same address and port number; with port 0, a number free for both
  // on every address.
  void bind() {
    for (int attempt = 1;; ++attempt) {
      boost::system::error_code ec;
      std::uint16_t port = options.port;
      for (auto& l : listeners) {
        if (!open_listener(*l, port, ec)) break;
        port = bound_port = l->acceptor.local_endpoint().port();
      }
      if (!ec) break;
      for (auto& l : listeners) {
        boost::system::error_code ignored;
        l->datagrams.close(ignored);
        l->acceptor.close(ignored);
      }
      // A fixed port taken is an error; a picked one is picked again.
      if (options.port != 0 || attempt == kPortAttempts) throw boost::system::system_error(ec, "bind");
    }
    // A datagram the socket cannot take at once is dropped, as a network drops it.
    for (auto& l : listeners) l->datagrams.non_blocking(true);
  }

  bool open_listener(Listener& l, std::uint16_t port, boost::system::error_code& ec) {
    const auto address = asio::ip::make_address(l.address);
    l.acceptor.open(address.is_v6() ? tcp::v6() : tcp::v4());
    l.acceptor.set_option(tcp::acceptor::reuse_address(true));
    l.acceptor.bind(tcp::endpoint(address, port), ec);
    if (!ec) l.acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) return false;
    l.datagrams.open(address.is_v6() ? udp::v6() : udp::v4());
    l.datagrams.bind(udp::endpoint(address, l.acceptor.local_endpoint().port()), ec);
    return !ec;
  }

  // The complete lines of `bytes` (CR or LF ends one) to options.on_command.
  void report_commands(const std::string& reached, int handle, std::string_view bytes) {
    if (!options.on_command || handle < 0 || handle >= static_cast<int>(partial_lines.size())) return;
    std::string& line = partial_lines[static_cast<std::size_t>(handle)];
    for (char c : bytes) {
      if (c != '\r' && c != '\n') {
        if (line.size() < 4096) line += c;
        continue;
      }
      if (!line.empty()) options.on_command(reached, handle, line);
      line.clear();
    }
  }

  void start() {
    // Handles closed by a command (IH...=>r): their connection closes, their sender is forgotten.
    std::weak_ptr<Impl> weak = shared_from_this();
    emulator.on_handle_closed([weak](int handle) {
      if (auto self = weak.lock()) self->forget_handle(handle);
    });
    for (auto& l : listeners) {
      accept(*l);
      receive_datagram(*l);
    }
    tick();
  }

  void accept(Listener& l) {
    auto self = shared_from_this();
    l.acceptor.async_accept([self, &l](boost::system::error_code ec, tcp::socket socket) {
      if (ec || self->stopped) return;
      socket.set_option(tcp::no_delay(true));
      if (const auto handle = self->emulator.open_handle()) {
        self->partial_lines[static_cast<std::size_t>(*handle)].clear();
        auto session = std::make_shared<Session>(std::move(socket), *handle, self, l.address);
        self->sessions.insert(session);
        ++self->accepted;
        session->start();
      }  // else: all eight handles busy; the socket closes as it goes out of scope
      self->accept(l);
    });
  }

  void receive_datagram(Listener& l) {
    auto self = shared_from_this();
    l.datagrams.async_receive_from(asio::buffer(l.datagram_in), l.datagram_sender,
                                   [self, &l](boost::system::error_code ec, std::size_t n) {
                                     if (self->stopped || ec == asio::error::operation_aborted) return;
                                     // Other errors (an ICMP "port unreachable" for an earlier send) concern
                                     // one sender, not the socket: keep serving.
                                     if (!ec) self->serve_datagram(l, std::string_view(l.datagram_in.data(), n));
                                     self->receive_datagram(l);
                                   });
  }

  std::optional<int> udp_handle_of(const UdpSender& sender) const {
    for (std::size_t h = 0; h < udp_senders.size(); ++h) {
      if (udp_senders[h] == sender) return static_cast<int>(h);
    }
    return std::nullopt;
  }

  // The first datagram from a sender takes a handle; its bytes are fed to it as TCP
  // bytes are, and the replies go back in one datagram.
  void serve_datagram(Listener& l, std::string_view bytes) {
    const UdpSender sender{l.datagram_sender, &l};
    catch_up();
    std::optional<int> handle = udp_handle_of(sender);
    if (!handle) {
      handle = emulator.open_handle(HandleKind::udp);
      if (!handle) return;  // all eight handles in use: the datagram is dropped
      udp_senders[static_cast<std::size_t>(*handle)] = sender;
      partial_lines[static_cast<std::size_t>(*handle)].clear();
    }
    report_commands(l.address, *handle, bytes);
    send_datagram(sender, emulator.receive(*handle, bytes));
    flush_udp(*handle);
  }

  void send_datagram(const UdpSender& to, std::string_view bytes) {
    // Longer than one datagram (an LS listing): in several, in order.
    for (std::size_t at = 0; at < bytes.size(); at += kMaxDatagramBytes) {
      boost::system::error_code ignored;  // would block, unreachable: lost, as UDP loses it
      to.listener->datagrams.send_to(asio::buffer(bytes.substr(at, kMaxDatagramBytes)), to.endpoint, 0, ignored);
    }
  }

  void flush_udp(int handle) {
    const auto& sender = udp_senders[static_cast<std::size_t>(handle)];
    if (!sender) return;
    for (const std::string& datagram : emulator.take_datagrams(handle)) send_datagram(*sender, datagram);
  }

  // A command closed `handle`: close its TCP connection or forget its UDP sender.
  void forget_handle(int handle) {
    udp_senders[static_cast<std::size_t>(handle)].reset();
    for (const auto& session : std::vector<std::shared_ptr<Session>>(sessions.begin(), sessions.end())) {
      if (session->handle == handle) close(session);
    }
  }

  void catch_up() {
    const double behind = std::min(pacer.simulated_time_due() - emulator.controller().time(), kMaxCatchUp);
    if (behind <= 0) return;
    emulator.advance_samples(static_cast<std::int64_t>(std::floor(behind * Controller::kSamplesPerSecond)));
    if (pacer.simulated_time_due() - emulator.controller().time() > 2 * kMaxCatchUp) {
      pacer.restart(emulator.controller().time());  // a stalled host: do not race to catch up
    }
    // A DMC sends each record as it samples it: the records of the samples caught up
    // leave before the command that made the catch-up runs, not after its reply.
    for (int h = 0; h < static_cast<int>(udp_senders.size()); ++h) flush_udp(h);
  }

  void tick() {
    if (stopped) return;
    catch_up();
    for (const auto& session : std::vector<std::shared_ptr<Session>>(sessions.begin(), sessions.end())) {
      session->send(emulator.take_output(session->handle));
    }
    for (int h = 0; h < static_cast<int>(udp_senders.size()); ++h) flush_udp(h);
    timer.expires_after(std::chrono::milliseconds(options.pace_period_ms));
    auto self = shared_from_this();
    timer.async_wait([self](boost::system::error_code ec) {
      if (!ec) self->tick();
    });
  }

  void close(const std::shared_ptr<Session>& session) {
    if (session->closed) return;
    session->closed = true;
    boost::system::error_code ignored;
    session->socket.shutdown(tcp::socket::shutdown_both, ignored);
    session->socket.close(ignored);
    emulator.close_handle(session->handle);
    sessions.erase(session);
  }

  int free_udp_handles() {
    int freed = 0;
    for (std::size_t h = 0; h < udp_senders.size(); ++h) {
      if (!udp_senders[h]) continue;
      udp_senders[h].reset();
      emulator.close_handle(static_cast<int>(h));
      ++freed;
    }
    return freed;
  }

  int drop_all() {
    const auto open = std::vector<std::shared_ptr<Session>>(sessions.begin(), sessions.end());
    for (const auto& session : open) close(session);
    return static_cast<int>(open.size()) + free_udp_handles();
  }

  int udp_handles() const {
    return static_cast<int>(
        std::count_if(udp_senders.begin(), udp_senders.end(), [](const auto& s) { return s.has_value(); }));
  }

  void stop() {
    if (stopped) return;
    stopped = true;
    emulator.on_handle_closed(nullptr);
    boost::system::error_code ignored;
    for (auto& l : listeners) {
      l->acceptor.close(ignored);
      l->datagrams.close(ignored);
    }
    timer.cancel();
    for (const auto& session : std::vector<std::shared_ptr<Session>>(sessions.begin(), sessions.end())) close(session);
    (void)free_udp_handles();
  }
};

GalilServer::GalilServer(asio::io_context& io, GalilEmulator& emulator, GalilServerOptions options)
    : impl_(std::make_shared<Impl>(io, emulator, std::move(options))) {
  impl_->start();
}

GalilServer::~GalilServer() {
  if (impl_) impl_->stop();
}

std::uint16_t GalilServer::port() const { return impl_->bound_port; }

void GalilServer::stop() { impl_->stop(); }

int GalilServer::drop_connections() { return impl_->drop_all(); }

int GalilServer::open_connections() const { return static_cast<int>(impl_->sessions.size()); }

std::uint64_t GalilServer::accepted_connections() const { return impl_->accepted; }

int GalilServer::udp_handles() const { return impl_->udp_handles(); }

}  // namespace hexapod::sim
