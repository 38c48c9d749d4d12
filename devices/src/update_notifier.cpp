#include "update_notifier.hpp"

namespace hexapod::dev {

void UpdateNotifier::set_listener(std::function<void()> listener) {
  auto next = std::make_shared<const std::function<void()>>(std::move(listener));
  std::lock_guard lock(mutex_);
  listener_ = std::move(next);
}

void UpdateNotifier::add_observer(std::function<void()> observer) {
  std::lock_guard lock(mutex_);
  auto next = std::make_shared<Callbacks>(*observers_);
  next->push_back(std::move(observer));
  observers_ = std::move(next);
}

void UpdateNotifier::notify() const {
  std::shared_ptr<const std::function<void()>> listener;
  std::shared_ptr<const Callbacks> observers;
  {
    std::lock_guard lock(mutex_);
    listener = listener_;
    observers = observers_;
  }
  for (const auto& observer : *observers) observer();
  if (listener && *listener) (*listener)();
}

}  // namespace hexapod::dev
