#pragma once
// Where device calls run (docs/protocol.md, "Where device calls run"). Every device
// has two lanes of its own: its ordinary lane (reads, writes, commands, state: one at
// a time, in the order they arrive) and its stop lane (Stop and Abort, nothing else).
// Requests that name no single device (a list of several, an unknown name) have one
// lane besides. Each lane is a strand on one pool that has a thread for every lane:
// a call that blocks (a frozen controller holds a read for its command timeout)
// holds back its own lane only, never another device's, never its own device's Stop.
#include <boost/asio/strand.hpp>
#include <boost/asio/thread_pool.hpp>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "hexapod/devices/registry.hpp"
#include "hexapod/protocol/request.hpp"

namespace hexapod::server {

class DeviceLanes {
 public:
  using Executor = boost::asio::strand<boost::asio::thread_pool::executor_type>;

  // Where one request runs.
  struct Lane {
    Executor executor;
    // The device's stop fence when the request arrived (dev::Device::stops_sent): what
    // it would start is refused if a Stop or Abort was sent after it. Nothing for a
    // Stop, and for a request naming no single device.
    std::optional<std::uint64_t> stops_when_sent;
  };

  // The lanes of the registry's devices as they are now (Server::start, before any
  // connection is served).
  void start(const dev::Registry& registry);
  // Called as `request` arrives, in the order requests arrive. `stops`: a Stop or Abort
  // (its CommandInfo says so), which the device's stop fence counts at once, before it
  // runs on its stop lane; anything else of one device goes on its ordinary lane.
  Lane assign(const protocol::Request& request, const dev::Registry& registry, bool stops);
  // Waits for the calls already queued (the server's join).
  void join();

 private:
  struct OfDevice {
    Executor ordinary;
    Executor stops;
  };
  std::unique_ptr<boost::asio::thread_pool> pool_;
  std::map<std::string, OfDevice> devices_;  // by device name
  std::optional<Executor> shared_;           // what names no single device
};

}  // namespace hexapod::server
