#include "hexapod/sim/galil_server.hpp"

#include <utility>
#include <boost/asio.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <set>

#include "hexapod/sim/pacing.hpp"

namespace hexapod::sim {

namespace asio = boost::asio;
using asio::ip::tcp;

namespace {
constexpr std::size_t kMaxQueuedBytes = 8u << 20;  // a reader this far behind is dropped
constexpr double kMaxCatchUp = 0.25;               // s of simulated time per pacing step
}  // namespace

struct GalilServer::Impl : std::enable_shared_from_this<GalilServer::Impl> {
  struct Session : std::enable_shared_from_this<Session> {
    Session(tcp::socket s, int h, std::weak_ptr<Impl> o) : socket(std::move(s)), handle(h), owner(std::move(o)) {}
    tcp::socket socket;
    int handle;
    std::weak_ptr<Impl> owner;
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

  Impl(asio::io_context& io_context, GalilEmulator& e, GalilServerOptions o)
      : io(io_context),
        emulator(e),
        options(std::move(o)),
        acceptor(io_context, tcp::endpoint(asio::ip::make_address(options.bind_address), options.port)),
        timer(io_context),
        pacer(options.time_scale, e.controller().time()),
        bound_port(acceptor.local_endpoint().port()) {}

  asio::io_context& io;
  GalilEmulator& emulator;
  GalilServerOptions options;
  tcp::acceptor acceptor;
  asio::steady_timer timer;
  WallClockPacer pacer;
  std::uint16_t bound_port;
  std::set<std::shared_ptr<Session>> sessions;
  std::uint64_t accepted = 0;
  bool stopped = false;

  void start() {
    accept();
    tick();
  }

  void accept() {
    auto self = shared_from_this();
    acceptor.async_accept([self](boost::system::error_code ec, tcp::socket socket) {
      if (ec || self->stopped) return;
      socket.set_option(tcp::no_delay(true));
      if (const auto handle = self->emulator.open_handle()) {
        auto session = std::make_shared<Session>(std::move(socket), *handle, self);
        self->sessions.insert(session);
        ++self->accepted;
        session->start();
      }  // else: all eight handles busy; the socket closes as it goes out of scope
      self->accept();
    });
  }

  void catch_up() {
    const double behind = std::min(pacer.simulated_time_due() - emulator.controller().time(), kMaxCatchUp);
    if (behind <= 0) return;
    emulator.advance_samples(static_cast<std::int64_t>(std::floor(behind * Controller::kSamplesPerSecond)));
    if (pacer.simulated_time_due() - emulator.controller().time() > 2 * kMaxCatchUp) {
      pacer.restart(emulator.controller().time());  // a stalled host: do not race to catch up
    }
  }

  void tick() {
    if (stopped) return;
    catch_up();
    for (const auto& session : std::vector<std::shared_ptr<Session>>(sessions.begin(), sessions.end())) {
      session->send(emulator.take_output(session->handle));
    }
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

  int drop_all() {
    const auto open = std::vector<std::shared_ptr<Session>>(sessions.begin(), sessions.end());
    for (const auto& session : open) close(session);
    return static_cast<int>(open.size());
  }

  void stop() {
    stopped = true;
    boost::system::error_code ignored;
    acceptor.close(ignored);
    timer.cancel();
    for (const auto& session : std::vector<std::shared_ptr<Session>>(sessions.begin(), sessions.end())) close(session);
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

}  // namespace hexapod::sim
