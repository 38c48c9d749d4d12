#pragma once
// Who is told that a device's readings changed: the server's listener (events) and the
// observers (the Tango front end). Called by the worker after each published estimate,
// never with the device mutex held; the listeners are called outside this part's own
// mutex too, so that one may call back into the device or change the listeners.
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

namespace hexapod::dev {

class UpdateNotifier {
 public:
  void set_listener(std::function<void()> listener);
  void add_observer(std::function<void()> observer);
  void notify() const;

 private:
  using Callbacks = std::vector<std::function<void()>>;
  mutable std::mutex mutex_;  // guards the pointer only; taken alone
  std::shared_ptr<const std::function<void()>> listener_;
  std::shared_ptr<const Callbacks> observers_ = std::make_shared<const Callbacks>();
};

}  // namespace hexapod::dev
