#pragma once
// The devices one daemon hosts, by name.
#include <memory>
#include <string>
#include <vector>

#include "hexapod/devices/device.hpp"

namespace hexapod::dev {

class Registry {
 public:
  void add(std::shared_ptr<Device> device);
  // By full name; an empty name finds the only device when there is exactly one.
  Result<std::shared_ptr<Device>> find(const std::string& name) const;
  const std::vector<std::shared_ptr<Device>>& devices() const { return devices_; }

 private:
  std::vector<std::shared_ptr<Device>> devices_;
};

}  // namespace hexapod::dev
