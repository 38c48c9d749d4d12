#pragma once
// Who is told that a device's readings changed: the server's listener (events) and the
// observers (the Tango front end). Called by the worker after each published estimate,
// never with the device mutex held; the listeners are called outside this part's own
// mutex too, so that one may call back into the device or change the listeners.
#include <condition_variable>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace hexapod::dev {

class UpdateNotifier {
 public:
  // Once this returns the old listener is not running and is not called again (unless
  // it is the caller: a listener that replaces itself).
  void set_listener(std::function<void()> listener);
  void add_observer(std::function<void()> observer);
  // The observers, then the listener; one caller at a time (the worker).
  void notify();

 private:
  std::mutex mutex_;  // the three below; taken alone, never across a call out
  std::function<void()> listener_;
  std::vector<std::function<void()>> observers_;
  std::thread::id notifying_;          // the worker while it calls them, else none
  std::condition_variable idle_;       // with mutex_: notifying_ cleared
};

}  // namespace hexapod::dev
