#include "device_lanes.hpp"

#include <boost/asio/strand.hpp>

namespace hexapod::server {

namespace asio = boost::asio;

void DeviceLanes::start(const dev::Registry& registry) {
  const std::size_t lanes = 2 * registry.devices().size() + 1;
  // A thread for every lane: each strand runs one call at a time, so however many of
  // them block, every other lane still has a thread.
  pool_ = std::make_unique<asio::thread_pool>(lanes);
  for (const auto& device : registry.devices())
    devices_.emplace(device->name(),
                     OfDevice{asio::make_strand(pool_->get_executor()), asio::make_strand(pool_->get_executor())});
  shared_.emplace(asio::make_strand(pool_->get_executor()));
}

DeviceLanes::Lane DeviceLanes::assign(const protocol::Request& request, const dev::Registry& registry, bool stops) {
  auto found = registry.find(request.device);
  if (!found) return Lane{*shared_, std::nullopt};
  dev::Device& device = *found.value();
  std::optional<std::uint64_t> fence;
  if (stops) {
    device.stop_sent();
  } else {
    fence = device.stops_sent();
  }
  const auto lanes = devices_.find(device.name());
  if (lanes == devices_.end()) return Lane{*shared_, fence};  // a device added after start()
  return Lane{stops ? lanes->second.stops : lanes->second.ordinary, fence};
}

void DeviceLanes::join() {
  if (pool_) pool_->join();
}

}  // namespace hexapod::server
