#pragma once
// Subscriptions of every session: change events, evaluated when a device's update
// listener fires (coalesced: at most one evaluation queued per device), and
// periodic events on timers. Device reads run on the device thread pool; events are
// encoded in the subscriber's form and handed to its EventSink.
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/thread_pool.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "hexapod/devices/registry.hpp"
#include "hexapod/protocol/request.hpp"

namespace hexapod::server {

// One subscription covers at most this many attributes. An event's coalescing key
// is its subscription id and attribute index in one number.
inline constexpr std::uint64_t kMaxAttributesPerSubscription = 256;
inline constexpr std::uint64_t event_key(std::uint64_t sub, std::uint64_t attr_index) {
  return sub * kMaxAttributesPerSubscription + attr_index;
}
inline constexpr std::uint64_t subscription_of_key(std::uint64_t key) { return key / kMaxAttributesPerSubscription; }

// Where a subscription's events go (a session).
class EventSink {
 public:
  virtual ~EventSink() = default;
  // Thread-safe, never blocks. Events with the same key (one subscription's one
  // attribute) may be coalesced: a newer one replaces an older one still queued.
  virtual void push_event(std::uint64_t coalesce_key, std::string line) = 0;
};

// How a wait (the `wait` op) ended.
struct WaitOutcome {
  std::uint64_t wait = 0;  // what wait_until_stopped returned
  std::string device;
  dev::DevState state = dev::DevState::UNKNOWN;
  std::string status;
  bool timed_out = false;  // still MOVING when the timeout came
  double waited_s = 0;
};

class EventHub {
 public:
  EventHub(boost::asio::io_context& io, const dev::Registry& registry);
  ~EventHub();
  EventHub(const EventHub&) = delete;
  EventHub& operator=(const EventHub&) = delete;

  // Installs every device's update listener. `event_pool` runs the reads of events
  // only: client requests on their own pool do not delay a periodic tick (64 busy
  // readers held 1 kHz events to 220 Hz). It must outlive the hub's use (stop()).
  void start(boost::asio::thread_pool& event_pool);
  void stop();   // removes them and cancels every subscription

  // Checks the device and attributes by reading each once. Blocking: call it on a
  // device thread. The subscription sends nothing until activate(), so that its
  // reply can go out before its first event.
  dev::Result<std::uint64_t> subscribe(std::uint64_t session, std::weak_ptr<EventSink> sink,
                                       const protocol::Request& request, std::size_t max_per_session);
  // Sends the current values as the first events and starts the timer (periodic).
  void activate(std::uint64_t sub);
  bool unsubscribe(std::uint64_t session, std::uint64_t sub);
  // Every subscription of the session (only its text-console watches when watch_only).
  std::size_t unsubscribe_all(std::uint64_t session, bool watch_only = false);
  std::size_t count(std::uint64_t session) const;
  std::size_t count() const;
  // Calls `done` once, on the event pool, when `device` is not MOVING (at once when
  // it is not) or when `timeout_s` has passed. Nothing blocks meanwhile: the
  // device's update listener and a timer wake it. Never blocks; the error names an
  // unknown device, or too many waits of this session (`max_per_session`).
  dev::Result<std::uint64_t> wait_until_stopped(std::uint64_t session, const std::string& device, double timeout_s,
                                                std::size_t max_per_session,
                                                std::function<void(const WaitOutcome&)> done);
  // Ends the session's waits without calling their `done` (the connection closed).
  std::size_t cancel_waits(std::uint64_t session);
  std::size_t wait_count() const;

  // Periodic ticks skipped because the previous read of that subscription still ran.
  std::uint64_t ticks_skipped() const { return ticks_skipped_.load(); }

  struct Subscription;
  struct Channel;
  struct Waiter;

 private:
  void evaluate(Channel& channel);
  void evaluate_changes(Channel& channel);
  void check_waiters(Channel& channel);
  void finish_wait(const std::shared_ptr<Waiter>& waiter, bool timeout_came);
  void send_periodic(const std::shared_ptr<Subscription>& sub);
  void arm_timer(const std::shared_ptr<Subscription>& sub);
  void cancel(const std::shared_ptr<Subscription>& sub);

  boost::asio::io_context& io_;
  const dev::Registry& registry_;
  mutable std::mutex mutex_;
  std::uint64_t next_id_ = 1;
  std::unordered_map<std::uint64_t, std::shared_ptr<Subscription>> subs_;
  std::unordered_map<std::uint64_t, std::shared_ptr<Waiter>> waiters_;
  std::vector<std::shared_ptr<Channel>> channels_;  // one per device, in registry order
  bool started_ = false;
  std::atomic<std::uint64_t> ticks_skipped_{0};
};

}  // namespace hexapod::server
