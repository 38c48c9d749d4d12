#include "update_notifier.hpp"

namespace hexapod::dev {

void UpdateNotifier::set_listener(std::function<void()> listener) {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [&] { return notifying_ == std::thread::id() || notifying_ == std::this_thread::get_id(); });
  listener_ = std::move(listener);
}

void UpdateNotifier::add_observer(std::function<void()> observer) {
  std::lock_guard lock(mutex_);
  observers_.push_back(std::move(observer));
}

void UpdateNotifier::notify() {
  std::unique_lock lock(mutex_);
  const std::function<void()> listener = listener_;
  const std::vector<std::function<void()>> observers = observers_;
  notifying_ = std::this_thread::get_id();
  lock.unlock();
  for (const auto& observer : observers) observer();
  if (listener) listener();
  lock.lock();
  notifying_ = std::thread::id();
  idle_.notify_all();
}

}  // namespace hexapod::dev
