#pragma once
// The event thread: pushes the Tango devices' change events when a device says it has
// new readings (at most the estimate rate), and every 100 ms otherwise (devices without
// observers), and releases expired Tango locks (LockMirror::expire) on each round.
// Lock order: push_mutex_, then a Tango device's monitor (AutoTangoMonitor, in
// push_events), then the device's own; mutex_ is a leaf (the flags and the list only);
// LockMirror's mutex is taken under neither.
#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

namespace hexapod::tango {

class HexapodTangoDevice;
class LockMirror;

class EventPusher {
 public:
  explicit EventPusher(LockMirror& lock_mirror) : lock_mirror_(lock_mirror) {}
  ~EventPusher() { stop(); }
  EventPusher(const EventPusher&) = delete;
  EventPusher& operator=(const EventPusher&) = delete;

  void start();  // the thread (after Tango's server_init: the devices exist)
  // Ends the thread and joins it: before Tango deletes the devices. Any thread, more
  // than once; from the event thread itself it does not join.
  void stop();
  // A device has new readings, or a write or command changed its state: a round now.
  void notify();
  // The devices whose events go out (device_factory adds, the device's destructor
  // removes: that waits for a round of pushes to end).
  void add(HexapodTangoDevice* device);
  void remove(HexapodTangoDevice* device);

 private:
  void loop();
  void push_round(double now);

  LockMirror& lock_mirror_;
  std::mutex push_mutex_;  // held through a round of pushes; taken before mutex_
  std::mutex mutex_;       // the members below
  std::condition_variable wake_;
  bool dirty_ = false;
  bool stopping_ = false;
  std::vector<HexapodTangoDevice*> devices_;
  std::mutex join_mutex_;  // one joiner at a time
  std::thread thread_;
};

}  // namespace hexapod::tango
