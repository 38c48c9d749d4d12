#pragma once
// galil-sim's network side: the emulator on TCP and UDP, one handle per TCP
// connection and one per UDP sender (address, port), from the one pool of 8; the
// simulated clock paced to the wall clock on the io_context's thread (so the emulator
// needs no lock). Unsolicited output goes out on its handle's connection between
// replies; to a UDP handle it and the data records go as datagrams, one record each.
#include <boost/asio/io_context.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "hexapod/sim/galil_emulator.hpp"

namespace hexapod::sim {

struct GalilServerOptions {
  std::string bind_address = "127.0.0.1";
  // More addresses served on the same port number, TCP and UDP: one controller reached
  // by several addresses (a test of two daemons that a lock file keyed by address
  // cannot see: docs/galil.md).
  std::vector<std::string> also_bind;
  // Called with each command line a client sends (TCP or UDP), the address it reached
  // and its handle (0 = A), before the line runs: galil-sim's --log-commands.
  std::function<void(const std::string& reached, int handle, std::string_view line)> on_command;
  std::uint16_t port = 23;    // TCP and UDP; 0 picks one free for both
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

  std::uint16_t port() const;  // the bound port, TCP and UDP (useful with port 0)
  void stop();                 // closes the acceptor, the UDP socket and every connection

  // A dropped link, as a cable pulled out: closes every TCP connection and frees every
  // UDP handle (a sender's next datagram takes a new one), and keeps serving. Returns
  // how many handles were freed, TCP and UDP.
  int drop_connections();
  int open_connections() const;                // TCP connections open now
  std::uint64_t accepted_connections() const;  // TCP connections accepted since start
  int udp_handles() const;                     // handles held by UDP senders now

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace hexapod::sim
