// The event thread (event_pusher.hpp).
#include "event_pusher.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>

#include <tango.h>

#include "lock_mirror.hpp"
#include "tango_device.hpp"
#include "tango_types.hpp"

namespace hexapod::tango {

void EventPusher::start() {
  thread_ = std::thread([this] { loop(); });
}

void EventPusher::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  wake_.notify_all();
  std::lock_guard join(join_mutex_);
  if (thread_.joinable() && thread_.get_id() != std::this_thread::get_id()) thread_.join();
}

void EventPusher::notify() {
  {
    std::lock_guard lock(mutex_);
    dirty_ = true;
  }
  wake_.notify_one();
}

void EventPusher::add(HexapodTangoDevice* device) {
  std::lock_guard lock(mutex_);
  devices_.push_back(device);
}

void EventPusher::remove(HexapodTangoDevice* device) {
  std::lock_guard busy(push_mutex_);  // not while the event thread pushes
  std::lock_guard lock(mutex_);
  std::erase(devices_, device);
}

void EventPusher::loop() {
  omni_thread::ensure_self self;  // cppTango's calls from a thread of our own need one
  while (true) {
    double now = 0;
    {
      std::unique_lock lock(mutex_);
      wake_.wait_for(lock, std::chrono::milliseconds(100), [&] { return dirty_ || stopping_; });
      if (stopping_) break;
      dirty_ = false;
      now = dev::wall_clock_now();
    }
    lock_mirror_.expire(now);
    push_round(now);
  }
}

void EventPusher::push_round(double now) {
  // A device being deleted (Tango's shutdown, DevRestart) waits for this round to end.
  std::lock_guard busy(push_mutex_);
  std::vector<HexapodTangoDevice*> devices;
  {
    std::lock_guard lock(mutex_);
    devices = devices_;
  }
  for (HexapodTangoDevice* d : devices) {
    try {
      d->push_events(now);
    } catch (const Tango::DevFailed& e) {
      spdlog::debug("tango: events of {}: {}", d->device()->name(), first_desc(e));
    }
  }
}

}  // namespace hexapod::tango
