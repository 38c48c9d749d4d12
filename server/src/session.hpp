#pragma once
// One client connection, in the style of the Asio chat server (the session keeps
// itself alive with shared_from_this; exactly one write in flight, fed by a queue)
// plus what that example lacks: a line-length cap, a bounded outgoing queue where a
// slow reader loses or coalesces events but never replies, back-pressure on
// requests whose replies are not read, an idle timeout and an orderly close.
//
// The same session serves the TCP port and the panel's WebSocket: only its transport
// (transport.hpp) differs, a stream of lines or one request a message.
//
// Threading: every member below is touched on the transport's strand only, except
// the atomics (stats) and push_event()/close(), which post to the strand.
#include <array>
#include <atomic>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

#include "hexapod/server/access.hpp"
#include "hexapod/server/device_locks.hpp"
#include "hexapod/server/dispatcher.hpp"
#include "hexapod/server/event_hub.hpp"
#include "hexapod/server/server.hpp"
#include "hexapod/server/stats.hpp"
#include "device_lanes.hpp"
#include "transport.hpp"

namespace hexapod::server {

// What every session shares; owned by the server.
struct ServerContext {
  const ServerOptions& options;
  const dev::Registry& registry;
  Dispatcher dispatcher;
  EventHub& hub;
  DeviceLanes& lanes;  // where device calls run
  std::function<ServerStats()> server_stats;
  std::function<void(std::uint64_t session)> unregister;
  const SharedAccessPolicy& access;
  DeviceLocks& locks;

  std::atomic<std::uint64_t> requests{0};
  std::atomic<std::uint64_t> errors{0};
  std::atomic<std::uint64_t> events_sent{0};
  std::atomic<std::uint64_t> events_dropped{0};
  std::atomic<std::uint64_t> lines_too_long{0};
  std::atomic<std::uint64_t> idle_closed{0};
};

class Session : public EventSink, public std::enable_shared_from_this<Session> {
 public:
  // `transport`'s executor must be a strand: the session relies on it for ordering.
  // `role` is what the client's address gives (AccessPolicy::role_of).
  // `reserved_because` (a limit: "10.0.0.5 already has 32 connections open ...")
  // makes it a session in a reserved slot: it serves only what stops motion or reads
  // the state, and names that limit in every other refusal (docs/protocol.md,
  // Connections and limits). Empty: an ordinary session.
  Session(std::shared_ptr<Transport> transport, ServerContext& context, std::uint64_t id, Role role,
          std::string reserved_because = {});

  void start();
  void close();  // thread-safe; immediate: pending output is discarded
  void close_for_room();  // thread-safe: a last line saying a newer connection took the reserved slot, then close
  void push_event(std::uint64_t coalesce_key, std::string line) override;
  SessionStats stats() const;  // thread-safe
  std::uint64_t id() const { return id_; }

 private:
  using Clock = std::chrono::steady_clock;
  struct Line {
    std::string text;
    bool too_long = false;
    bool json = false;  // the too-long line looked like JSON: answer in JSON
  };
  struct Outgoing {
    std::string bytes;
    bool event = false;
    std::uint64_t key = 0;
  };

  void maybe_read();
  void on_read(const boost::system::error_code& ec, std::size_t bytes, bool message_end);
  void split_lines(const char* data, std::size_t size);
  // A piece of a line (or of a message); `line_end`: the line ends after it.
  void add_to_line(std::string_view segment, bool line_end);
  void process_lines();
  void handle_line(Line line);
  void execute(protocol::Request request);
  std::optional<dev::Error> authorize(const protocol::Request& request) const;
  // Every op's handler, one case each (the compiler names a missing one); called inside
  // answer_guarded, on the strand or, for the ops whose row in protocol::kOps says
  // DeviceThread, on the device's lane. Nothing: the reply comes later (wait).
  // `stops_when_sent`: the device's stop fence when the request arrived (DeviceLanes).
  std::optional<protocol::Reply> answer(const protocol::Request& request,
                                        std::optional<std::uint64_t> stops_when_sent = std::nullopt);
  void run_on_device_lane(protocol::Request request);
  // A Stop or Abort that is the next line while a request is on a device lane runs at
  // once on its device's stop lane; its reply follows that request's (stop_ahead_).
  void take_stop_ahead();
  void flush_stop_ahead();
  protocol::Reply subscribe(const protocol::Request& request);  // on a device lane: touches only the hub
  protocol::Reply unsubscribe(const protocol::Request& request);
  protocol::Reply stats_reply(const protocol::Request& request) const;
  protocol::Reply select(const protocol::Request& request);
  protocol::Reply quit(const protocol::Request& request);
  protocol::Reply login(const protocol::Request& request);
  protocol::Reply lock_or_unlock(const protocol::Request& request);
  std::optional<protocol::Reply> start_wait(const protocol::Request& request);
  void finish_wait(const protocol::Request& request, const WaitOutcome& outcome);
  static protocol::Reply wait_reply(const protocol::Request& request, const WaitOutcome& outcome);
  double idle_limit() const;  // s without input before closing; 0: never
  std::string who() const;  // "alice (operator) from 10.0.0.5:40122"
  void finish(const protocol::Request& request, const protocol::Reply& reply);
  void send_reply(const protocol::Request& request, const protocol::Reply& reply);
  void enqueue_reply(std::string bytes);
  void enqueue_event(std::uint64_t key, std::string line);
  void do_write();
  void on_write(const boost::system::error_code& ec, std::size_t bytes);
  void close_after_output(Clock::duration grace);
  void maybe_finish();
  void arm_timer();
  void on_timer(const boost::system::error_code& ec);
  void do_close();

  std::shared_ptr<Transport> transport_;
  boost::asio::steady_timer timer_;  // idle timeout and the grace of a closing session
  ServerContext& context_;
  const std::uint64_t id_;
  std::string peer_;
  const Clock::time_point connected_at_ = Clock::now();

  std::array<char, 4096> read_buffer_{};
  std::string partial_line_;
  bool discarding_ = false;  // inside an overlong line, until its newline (or its message's end)
  std::deque<Line> lines_;   // received, not yet answered
  bool reading_ = false;
  bool input_ended_ = false;
  bool busy_ = false;        // a request is on a device lane
  bool stop_ahead_ = false;  // a Stop read while busy_ runs (take_stop_ahead); nothing else is read meanwhile
  std::optional<std::pair<protocol::Request, protocol::Reply>> stop_ahead_reply_;  // its reply, until busy_ ends
  bool paused_ = false;      // replies not read by the client fill the queue: stop taking requests
  std::unordered_set<std::uint64_t> waits_;  // `wait`s not yet answered (they do not hold up other requests)
  Clock::time_point last_input_ = Clock::now();

  std::deque<Outgoing> queue_;          // waiting to be written
  std::vector<Outgoing> in_flight_;     // being written
  std::vector<boost::asio::const_buffer> write_buffers_;
  bool writing_ = false;
  std::size_t queued_events_ = 0;       // events in queue_
  std::size_t reply_bytes_ = 0;         // reply bytes in queue_ and in_flight_

  bool closing_ = false;                // no more requests: close once the output is written
  Clock::time_point close_deadline_{};
  bool closed_ = false;
  std::string selected_device_;
  // The selected device's commands, whose verbs text lines use; a device's schema is
  // fixed once made, so they are read again only when the selection changes.
  const std::vector<dev::CommandInfo>& selected_commands();
  std::vector<dev::CommandInfo> commands_;
  std::optional<std::string> commands_of_;
  const std::string reserved_because_;  // empty: an ordinary slot
  const Role address_role_;
  Role role_;
  std::string user_;         // set by a successful login
  int failed_logins_ = 0;
  // The session's subscriptions as it knows them: an event of any other (one
  // cancelled a moment ago) is not sent, so nothing follows an unsubscribe reply.
  std::unordered_set<std::uint64_t> subscriptions_;
  std::unordered_set<std::uint64_t> watches_;  // text-console watches end at the next line
  protocol::Form last_form_ = protocol::Form::Text;

  std::atomic<std::uint64_t> requests_{0}, errors_{0}, events_sent_{0}, events_dropped_{0};
  std::atomic<std::uint64_t> lines_too_long_{0}, bytes_in_{0}, bytes_out_{0};
  std::atomic<std::size_t> queued_{0};
};

}  // namespace hexapod::server
