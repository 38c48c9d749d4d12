#pragma once
// galil-sim's network side: the emulator on TCP, one handle per connection, the
// simulated clock paced to the wall clock on the io_context's thread (so the
// emulator needs no lock). Unsolicited output and data records go out on their
// handle's connection between replies.
#include <boost/asio/io_context.hpp>
#include <cstdint>
#include <memory>
#include <string>

#include "hexapod/sim/galil_emulator.hpp"

namespace hexapod::sim {

struct GalilServerOptions {
  std::string bind_address = "127.0.0.1";
  std::uint16_t port = 23;    // 0 picks a free port
  double time_scale = 1.0;    // simulated seconds per wall-clock second
  int pace_period_ms = 1;     // how often the clock catches up and output is flushed
};

class GalilServer {
 public:
  // Binds at once; throws boost::system::system_error when the port is taken (main reports it).
  GalilServer(boost::asio::io_context& io, GalilEmulator& emulator, GalilServerOptions options);
  ~GalilServer();
  GalilServer(const GalilServer&) = delete;
  GalilServer& operator=(const GalilServer&) = delete;

  std::uint16_t port() const;  // the bound port (useful with port 0)
  void stop();                 // closes the acceptor and every connection

  // A dropped link, as a cable pulled out: closes every connection (their handles
  // are freed) and keeps accepting new ones. Returns how many were closed.
  int drop_connections();
  int open_connections() const;
  std::uint64_t accepted_connections() const;  // since start

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace hexapod::sim
