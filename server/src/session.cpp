#include "session.hpp"

#include <algorithm>
#include <boost/asio/post.hpp>
#include <cstring>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "hexapod/protocol/json_codec.hpp"

namespace hexapod::server {

namespace asio = boost::asio;
using protocol::Form;
using protocol::Op;
using protocol::OrderedJson;
using protocol::Reply;
using protocol::Request;
namespace reason = dev::reason;

namespace {

// At most this much output goes into one gathered write.
constexpr std::size_t kMaxBatchEntries = 64;
constexpr std::size_t kMaxBatchBytes = 64 * 1024;
// How long a closing session waits for a client to read its last lines.
constexpr auto kCloseGrace = std::chrono::seconds(2);
// A reserved slot is for a Stop in an emergency, not for staying: one idle this long
// is closed, so that the few reserved slots come free again.
constexpr double kReservedIdleTimeout = 10;
// Waits one connection may have pending at once (each holds a timer until it ends).
constexpr std::size_t kMaxWaitsPerSession = 16;

bool looks_like_json(std::string_view text) {
  const auto first = text.find_first_not_of(" \t");
  return first != std::string_view::npos && text[first] == '{';
}

Request request_in_form(Form form) {
  Request request;
  request.form = form;
  return request;
}

// What a request asked for, for the log: "write z", "command MoveTo", "login".
std::string action_of(const Request& request) {
  if (request.op == Op::Write) return fmt::format("write {}", request.attr);
  if (request.op == Op::Command) return fmt::format("command {}", request.name);
  return protocol::to_string(request.op);
}

}  // namespace

Session::Session(std::shared_ptr<Transport> transport, ServerContext& context, std::uint64_t id, Role role,
                 std::string reserved_because)
    : transport_(std::move(transport)),
      timer_(transport_->executor()),
      context_(context),
      id_(id),
      peer_(transport_->peer()),
      reserved_because_(std::move(reserved_because)),
      address_role_(role),
      role_(role) {}

void Session::start() {
  spdlog::debug("connection {} from {} ({}{})", id_, peer_, to_string(role_),
                reserved_because_.empty() ? "" : ", reserved slot");
  asio::post(transport_->executor(), [self = shared_from_this()] {
    self->last_input_ = Clock::now();
    self->arm_timer();
    self->maybe_read();
  });
}

void Session::close() {
  asio::post(transport_->executor(), [self = shared_from_this()] { self->do_close(); });
}

void Session::close_for_room() {
  asio::post(transport_->executor(), [self = shared_from_this()] {
    if (self->closed_ || self->closing_) return;
    const std::string desc = "a newer connection took this reserved slot; closing the connection";
    if (self->last_form_ == Form::Json) {
      OrderedJson farewell{{"event", "closing"}, {"error", {{"reason", reason::kNotAllowed}, {"desc", desc}}}};
      self->enqueue_reply(protocol::dump_json(farewell) + "\n");
    } else {
      self->enqueue_reply(fmt::format("ERROR {}: {}\n", reason::kNotAllowed, desc));
    }
    self->close_after_output(kCloseGrace);
  });
}

void Session::push_event(std::uint64_t key, std::string line) {
  asio::post(transport_->executor(), [self = shared_from_this(), key, line = std::move(line)]() mutable {
    self->enqueue_event(key, std::move(line));
  });
}

SessionStats Session::stats() const {
  SessionStats s;
  s.id = id_;
  s.peer = peer_;
  s.role = to_string(role_);
  s.user = user_;
  s.connected_for = std::chrono::duration<double>(Clock::now() - connected_at_).count();
  s.requests = requests_.load();
  s.errors = errors_.load();
  s.events_sent = events_sent_.load();
  s.events_dropped = events_dropped_.load();
  s.lines_too_long = lines_too_long_.load();
  s.bytes_in = bytes_in_.load();
  s.bytes_out = bytes_out_.load();
  s.subscriptions = context_.hub.count(id_);
  s.queued = queued_.load();
  return s;
}

// ---- input -------------------------------------------------------------------

void Session::maybe_read() {
  // One read at a time, and only once every line already received is answered:
  // a client that pipelines is slowed to the pace of its replies. While a request is
  // on a device lane one read more is made, for a Stop sent after it (take_stop_ahead).
  if (closed_ || closing_ || reading_ || input_ended_ || stop_ahead_ || paused_ || !lines_.empty()) return;
  reading_ = true;
  transport_->async_read_some(asio::buffer(read_buffer_), [self = shared_from_this()](const boost::system::error_code& ec,
                                                                                       std::size_t n, bool message_end) {
    self->on_read(ec, n, message_end);
  });
}

void Session::on_read(const boost::system::error_code& ec, std::size_t bytes, bool message_end) {
  reading_ = false;
  if (closed_) return;
  if (ec) {
    // End of input (or a reset): answer what was received, then close.
    input_ended_ = true;
    if (ec != asio::error::eof) {
      do_close();
      return;
    }
    // A half-close and a close look alike from here: a pending wait, which may last
    // minutes, ends with the client's input rather than hold the slot for nobody.
    if (!waits_.empty()) {
      context_.hub.cancel_waits(id_);
      waits_.clear();
    }
    if (!partial_line_.empty() && !discarding_) {
      lines_.push_back(Line{std::move(partial_line_), false, false});
      partial_line_.clear();
    }
    process_lines();
    return;
  }
  bytes_in_ += bytes;
  last_input_ = Clock::now();
  if (transport_->framed()) {
    add_to_line(std::string_view(read_buffer_.data(), bytes), message_end);  // a message is one request, newlines and all
  } else {
    split_lines(read_buffer_.data(), bytes);
  }
  process_lines();
  maybe_read();
}

void Session::split_lines(const char* data, std::size_t size) {
  std::size_t pos = 0;
  while (pos < size) {
    const auto* newline = static_cast<const char*>(std::memchr(data + pos, '\n', size - pos));
    const std::size_t end = newline ? static_cast<std::size_t>(newline - data) : size;
    add_to_line(std::string_view(data + pos, end - pos), newline != nullptr);
    pos = newline ? end + 1 : size;
  }
}

void Session::add_to_line(std::string_view segment, bool line_end) {
  const std::size_t max_line = context_.options.max_line_length;
  if (discarding_) {
    if (line_end) discarding_ = false;
  } else if (partial_line_.size() + segment.size() > max_line) {
    const std::string head = partial_line_ + std::string(segment.substr(0, 64));
    lines_.push_back(Line{{}, true, looks_like_json(head)});
    partial_line_.clear();
    discarding_ = !line_end;
  } else {
    partial_line_.append(segment);
    if (line_end) {
      lines_.push_back(Line{std::move(partial_line_), false, false});
      partial_line_.clear();
    }
  }
}

void Session::process_lines() {
  while (!closed_ && !closing_ && !busy_ && !stop_ahead_ && !paused_ && !lines_.empty()) {
    Line line = std::move(lines_.front());
    lines_.pop_front();
    handle_line(std::move(line));
  }
  if (busy_) take_stop_ahead();
  maybe_finish();
}

// A Stop sent on a connection whose request is still on a device lane (a move waiting
// for the first reading after Init, a read of a frozen controller) must not wait for
// it: run it now, and answer it after that request, in order. Only the line next in
// turn, so that nothing sent before the Stop runs after it unfenced.
void Session::take_stop_ahead() {
  if (closed_ || closing_ || stop_ahead_ || paused_ || lines_.empty() || !watches_.empty()) return;
  const Line& line = lines_.front();
  if (line.too_long) return;
  protocol::Decoded decoded = protocol::decode_line(line.text, selected_commands());
  if (!decoded.ok() || decoded.request.op != Op::Command) return;
  Request request = std::move(decoded.request);
  if (request.device.empty()) request.device = selected_device_;
  if (!stops_motion(request, context_.registry) || authorize(request)) return;  // refused in turn, as any line
  lines_.pop_front();
  last_form_ = request.form;
  stop_ahead_ = true;
  const DeviceLanes::Lane lane = context_.lanes.assign(request, context_.registry, true);
  asio::post(lane.executor, [self = shared_from_this(), request = std::move(request)]() mutable {
    Reply reply = answer_guarded(request, [&] { return self->context_.dispatcher.answer(request); });
    auto executor = self->transport_->executor();
    asio::post(executor, [self = std::move(self), request = std::move(request), reply = std::move(reply)]() mutable {
      self->stop_ahead_reply_.emplace(std::move(request), std::move(reply));
      self->flush_stop_ahead();
      self->process_lines();
      self->maybe_read();
    });
  });
}

void Session::flush_stop_ahead() {
  if (busy_ || !stop_ahead_reply_) return;
  auto [request, reply] = std::move(*stop_ahead_reply_);
  stop_ahead_reply_.reset();
  stop_ahead_ = false;
  finish(request, reply);
}

void Session::handle_line(Line line) {
  if (line.too_long) {
    ++lines_too_long_;
    ++context_.lines_too_long;
    const Request request = request_in_form(line.json ? Form::Json : Form::Text);
    send_reply(request, protocol::error_reply(request, {reason::kLineTooLong,
                                                        fmt::format("a line may hold at most {} bytes; this one was discarded",
                                                                    context_.options.max_line_length)}));
    return;
  }
  const bool ends_watch = !watches_.empty();
  if (ends_watch) {
    // Any line ends the console's watches, the way a key press ends `watch` in a shell.
    for (const std::uint64_t sub : watches_) {
      context_.hub.unsubscribe(id_, sub);
      subscriptions_.erase(sub);
    }
    watches_.clear();
    if (line.text.find_first_not_of(" \t\r") == std::string::npos) {
      enqueue_reply("watch stopped\n");
      return;
    }
  }
  protocol::Decoded decoded = protocol::decode_line(line.text, selected_commands());
  if (ends_watch && !line.json) {
    // The line that ends a watch was typed to end it, not as a command: it is not run,
    // unless it stops motion (a Stop typed while watching a move must stop it) or is
    // `unwatch` (which finds the watch ended already).
    Request resolved = decoded.request;
    if (resolved.device.empty()) resolved.device = selected_device_;
    const bool unwatch = resolved.op == Op::Unsubscribe && resolved.watch;
    if (!decoded.ok() || !(unwatch || stops_motion(resolved, context_.registry))) {
      std::string typed = line.text;
      typed.erase(typed.find_last_not_of(" \t\r") + 1);
      if (decoded.ok() && resolved.op == Op::Login) typed = "login ...";  // a token is never echoed
      enqueue_reply(fmt::format("watch stopped; '{}' was not run: a line typed during a watch only ends it (stop and "
                                "abort are run); type it again\n", typed));
      return;
    }
  }
  if (!decoded.ok()) {
    if (decoded.error->reason.empty()) return;  // a blank line: nothing to answer
    send_reply(decoded.request, protocol::error_reply(decoded.request, *decoded.error));
    return;
  }
  execute(std::move(decoded.request));
}

// ---- requests ----------------------------------------------------------------

void Session::execute(Request request) {
  last_form_ = request.form;
  if (auto refusal = authorize(request)) {
    send_reply(request, protocol::error_reply(request, *refusal));
    return;
  }
  // An op names one device, the selected one unless it names another; a list without
  // a name is of every device.
  if (request.device.empty() && request.op != Op::List) request.device = selected_device_;
  switch (protocol::op_info(request.op).runs_on) {
    case protocol::RunsOn::DeviceThread:
      // A read the device answers without waiting skips the lane's two thread hops.
      if (auto reply = answer_guarded(request, [&] { return context_.dispatcher.answer_at_once(request); })) {
        finish(request, *reply);
        return;
      }
      run_on_device_lane(std::move(request));
      return;
    case protocol::RunsOn::IoThread:
    case protocol::RunsOn::Session:
      if (auto reply = answer_guarded(request, [&] { return answer(request); })) finish(request, *reply);
      return;
  }
}

const std::vector<dev::CommandInfo>& Session::selected_commands() {
  if (!commands_of_.has_value() || *commands_of_ != selected_device_) {
    commands_.clear();
    if (auto device = context_.registry.find(selected_device_)) commands_ = device.value()->command_infos();
    commands_of_ = selected_device_;
  }
  return commands_;
}

std::optional<Reply> Session::answer(const Request& request, std::optional<std::uint64_t> stops_when_sent) {
  switch (request.op) {
    case Op::Read:
    case Op::Write:
    case Op::Command:
    case Op::Info:
    case Op::List:
    case Op::State:
    case Op::Status:
    case Op::Ping:
    case Op::Help: return context_.dispatcher.answer(request, stops_when_sent);
    case Op::Subscribe: return subscribe(request);
    case Op::Unsubscribe: return unsubscribe(request);
    case Op::Stats: return stats_reply(request);
    case Op::Select: return select(request);
    case Op::Quit: return quit(request);
    case Op::Login: return login(request);
    case Op::Lock:
    case Op::Unlock: return lock_or_unlock(request);
    case Op::Wait: return start_wait(request);
  }
  return protocol::error_reply(request, {reason::kInternal, "not an op"});  // a Request built in process
}

void Session::run_on_device_lane(Request request) {
  busy_ = true;
  // Assigned as it arrives: a Stop is counted in its device's stop fence now, before it
  // runs, and anything else notes the fence as it stands (docs/protocol.md).
  const bool stops = request.op == Op::Command && stops_motion(request, context_.registry);
  const DeviceLanes::Lane lane = context_.lanes.assign(request, context_.registry, stops);
  asio::post(lane.executor, [self = shared_from_this(), request = std::move(request),
                             fence = lane.stops_when_sent]() mutable {
    // Only the ops that run on a device lane get here: they touch the device and the
    // hub, never the session's strand-bound members.
    std::optional<Reply> reply = answer_guarded(request, [&] { return self->answer(request, fence); });
    auto executor = self->transport_->executor();
    asio::post(executor, [self = std::move(self), request = std::move(request), reply = std::move(reply)] {
      self->busy_ = false;
      if (reply) self->finish(request, *reply);
      self->flush_stop_ahead();
      self->process_lines();
      self->maybe_read();
    });
  });
}

Reply Session::subscribe(const Request& request) {
  auto sub = context_.hub.subscribe(id_, weak_from_this(), request, context_.options.max_subscriptions_per_session);
  if (!sub) return protocol::error_reply(request, sub.error());
  Reply reply = protocol::ok_reply(request);
  reply.body["sub"] = sub.value();
  return reply;
}

Reply Session::unsubscribe(const Request& request) {
  Reply reply = protocol::ok_reply(request);
  if (request.all) {
    const std::size_t removed = context_.hub.unsubscribe_all(id_, request.watch);
    for (const std::uint64_t sub : watches_) subscriptions_.erase(sub);
    watches_.clear();
    if (!request.watch) subscriptions_.clear();
    reply.body["removed"] = removed;
  } else if (!context_.hub.unsubscribe(id_, request.sub)) {
    reply = protocol::error_reply(request, {reason::kBadRequest, fmt::format("no subscription {} on this connection", request.sub)});
  } else {
    subscriptions_.erase(request.sub);
    watches_.erase(request.sub);
    reply.body["removed"] = 1;
  }
  return reply;
}

Reply Session::stats_reply(const Request& request) const {
  Reply reply = protocol::ok_reply(request);
  reply.body["session"] = stats().to_json();
  ServerStats overall = context_.server_stats();
  overall.sessions.clear();  // every session's counters: see the server's stats(), not every client
  reply.body["server"] = overall.to_json();
  reply.body["server"].erase("sessions");
  return reply;
}

Reply Session::select(const Request& request) {
  // Without a name (the console's `device`): the selected device, or the only one.
  auto device = context_.registry.find(request.device);
  if (!device) return protocol::error_reply(request, device.error());
  selected_device_ = device.value()->name();
  Reply reply = protocol::ok_reply(request);
  reply.body["device"] = selected_device_;
  return reply;
}

Reply Session::quit(const Request& request) {
  Reply reply = protocol::ok_reply(request);
  reply.close_after = true;
  return reply;
}

void Session::finish(const Request& request, const Reply& reply) {
  const bool subscribed = request.op == Op::Subscribe && !reply.error;
  const std::uint64_t sub = subscribed ? reply.body.value("sub", std::uint64_t{0}) : 0;
  if (closed_) {
    if (subscribed) context_.hub.unsubscribe(id_, sub);
    return;
  }
  if ((request.op == Op::State || request.op == Op::Status) && !reply.error) {
    // Who holds the device's lock is part of its state, as Tango's lock status is.
    if (auto holder = context_.locks.holder(reply.body.value("device", ""))) {
      Reply with_lock = reply;
      with_lock.body["locked_by"] = holder->describe();
      send_reply(request, with_lock);
      return;
    }
  }
  send_reply(request, reply);
  if (subscribed) {
    subscriptions_.insert(sub);
    if (request.watch) watches_.insert(sub);
    context_.hub.activate(sub);  // after the reply is queued: the first event follows it
  }
}

void Session::send_reply(const Request& request, const Reply& reply) {
  ++requests_;
  ++context_.requests;
  if (reply.error) {
    ++errors_;
    ++context_.errors;
    // Every refusal is logged with the client; access refusals louder than mistakes.
    const bool access = reply.error->reason == reason::kPermissionDenied || reply.error->reason == reason::kLocked;
    spdlog::log(access ? spdlog::level::warn : spdlog::level::info, "connection {} ({}): {} refused: {}: {}", id_, who(),
                action_of(request), reply.error->reason, reply.error->desc);
  }
  enqueue_reply(protocol::encode_reply(request, reply));
  if (reply.close_after) close_after_output(kCloseGrace);
}

// ---- access ------------------------------------------------------------------

std::string Session::who() const {
  return fmt::format("{} ({}) from {}", user_.empty() ? "anonymous" : user_, to_string(role_), peer_);
}

std::optional<dev::Error> Session::authorize(const Request& request) const {
  const RequestNeeds needs =
      needs_of(request, request.device.empty() ? selected_device_ : request.device, context_.registry);
  if (!reserved_because_.empty() && !needs.stops && !protocol::op_info(request.op).in_reserved_slot) {
    return dev::Error{reason::kNotAllowed,
                      fmt::format("{}: this connection has one of the reserved slots, where only Stop, Abort, state and "
                                  "status are served; close some connections and try {} again",
                                  reserved_because_, action_of(request))};
  }
  const Role needed = needs.role;
  if (role_ < needed) {
    return dev::Error{reason::kPermissionDenied,
                      fmt::format("{} needs the {} role; this connection is {} ({}): log in with a token that gives "
                                  "it (login TOKEN), or ask the beamline's control staff",
                                  action_of(request), to_string(needed), to_string(role_),
                                  user_.empty() ? fmt::format("by its address {}", peer_) : "as " + user_)};
  }
  // An unknown device (empty name) is the dispatcher's to name.
  if (!needs.lock || needs.device.empty()) return std::nullopt;
  return context_.locks.refusal(needs.device, id_, action_of(request));
}

Reply Session::login(const Request& request) {
  const auto user = context_.access.get()->login(request.token);
  if (!user) {
    ++failed_logins_;
    const bool last = failed_logins_ >= context_.options.max_failed_logins;
    Reply reply = protocol::error_reply(
        request, {reason::kPermissionDenied,
                  last ? fmt::format("unknown token; {} failed logins: closing the connection", failed_logins_)
                       : fmt::format("unknown token (try {} of {})", failed_logins_, context_.options.max_failed_logins)});
    reply.close_after = last;
    return reply;
  }
  user_ = user->name;
  role_ = std::max(address_role_, user->role);
  spdlog::info("connection {} ({}): logged in", id_, who());
  Reply reply = protocol::ok_reply(request);
  reply.body["user"] = user_;
  reply.body["role"] = to_string(role_);
  return reply;
}

Reply Session::lock_or_unlock(const Request& request) {
  auto device = context_.registry.find(request.device);
  if (!device) return protocol::error_reply(request, device.error());
  const std::string& name = device.value()->name();
  const bool locking = request.op == Op::Lock;
  const dev::Status done = locking ? context_.locks.lock(name, LockHolder{id_, who(), wall_time()})
                                   : context_.locks.unlock(name, id_);
  if (!done) return protocol::error_reply(request, done.error());
  spdlog::info("connection {} ({}): {} {}", id_, who(), locking ? "locked" : "unlocked", name);
  Reply reply = protocol::ok_reply(request);
  reply.body["device"] = name;
  return reply;
}

// ---- wait --------------------------------------------------------------------

std::optional<Reply> Session::start_wait(const Request& request) {
  // The reply comes when the device stops; meanwhile this connection's other requests
  // (a Stop above all) are served as usual. Nothing blocks: the event hub calls back.
  auto started = context_.hub.wait_until_stopped(
      id_, request.device, request.timeout, kMaxWaitsPerSession,
      [weak = weak_from_this(), request](const WaitOutcome& outcome) {
        auto self = weak.lock();
        if (!self) return;
        auto executor = self->transport_->executor();
        asio::post(executor, [self = std::move(self), request, outcome] { self->finish_wait(request, outcome); });
      });
  if (!started) return protocol::error_reply(request, started.error());
  waits_.insert(started.value());
  return std::nullopt;  // finish_wait answers
}

void Session::finish_wait(const Request& request, const WaitOutcome& outcome) {
  if (closed_ || waits_.erase(outcome.wait) == 0) return;  // cancelled while its answer was on the way
  send_reply(request, answer_guarded(request, [&] { return wait_reply(request, outcome); }));
  maybe_finish();
}

Reply Session::wait_reply(const Request& request, const WaitOutcome& outcome) {
  if (outcome.timed_out)
    return protocol::error_reply(request, {reason::kTimeout, fmt::format("{} still {} after {} s ({})", outcome.device,
                                                                         dev::to_string(outcome.state), request.timeout,
                                                                         outcome.status)});
  Reply reply = protocol::ok_reply(request);
  reply.body["device"] = outcome.device;
  reply.body["state"] = dev::to_string(outcome.state);
  reply.body["status"] = outcome.status;
  reply.body["waited_s"] = outcome.waited_s;
  return reply;
}

// ---- output ------------------------------------------------------------------

void Session::enqueue_reply(std::string bytes) {
  if (closed_) return;
  reply_bytes_ += bytes.size();
  queue_.push_back(Outgoing{std::move(bytes), false, 0});
  queued_ = queue_.size();
  if (reply_bytes_ > context_.options.max_queued_reply_bytes) paused_ = true;
  do_write();
}

void Session::enqueue_event(std::uint64_t key, std::string line) {
  if (closed_ || closing_ || !subscriptions_.contains(subscription_of_key(key))) return;
  if (queued_events_ >= context_.options.max_queued_events) {
    ++events_dropped_;
    ++context_.events_dropped;
    // The newest value of an attribute replaces its older one still waiting...
    for (auto& waiting : queue_)
      if (waiting.event && waiting.key == key) {
        waiting.bytes = std::move(line);
        return;
      }
    // ...otherwise the oldest waiting event makes room. Replies are never dropped.
    bool made_room = false;
    for (auto it = queue_.begin(); it != queue_.end(); ++it)
      if (it->event) {
        queue_.erase(it);
        --queued_events_;
        made_room = true;
        break;
      }
    if (!made_room) return;
  }
  queue_.push_back(Outgoing{std::move(line), true, key});
  ++queued_events_;
  queued_ = queue_.size();
  do_write();
}

void Session::do_write() {
  if (writing_ || closed_ || queue_.empty()) return;
  in_flight_.clear();
  std::size_t bytes = 0;
  while (!queue_.empty() && in_flight_.size() < kMaxBatchEntries && (in_flight_.empty() || bytes + queue_.front().bytes.size() <= kMaxBatchBytes)) {
    bytes += queue_.front().bytes.size();
    if (queue_.front().event) --queued_events_;
    in_flight_.push_back(std::move(queue_.front()));
    queue_.pop_front();
  }
  queued_ = queue_.size();
  write_buffers_.clear();
  for (const auto& out : in_flight_) write_buffers_.push_back(asio::buffer(out.bytes));
  writing_ = true;
  transport_->async_write(write_buffers_, [self = shared_from_this()](const boost::system::error_code& ec, std::size_t n) {
    self->on_write(ec, n);
  });
}

void Session::on_write(const boost::system::error_code& ec, std::size_t bytes) {
  writing_ = false;
  if (closed_) return;
  if (ec) {
    do_close();
    return;
  }
  bytes_out_ += bytes;
  std::uint64_t events = 0;
  for (const auto& out : in_flight_) {
    if (out.event) {
      ++events;
    } else {
      reply_bytes_ -= out.bytes.size();
    }
  }
  events_sent_ += events;
  context_.events_sent += events;
  in_flight_.clear();
  if (paused_ && reply_bytes_ <= context_.options.max_queued_reply_bytes / 2) {
    paused_ = false;
    process_lines();
    maybe_read();
  }
  if (!queue_.empty()) {
    do_write();
  } else if (closing_) {
    do_close();
  } else {
    maybe_finish();
  }
}

// ---- closing -----------------------------------------------------------------

void Session::close_after_output(Clock::duration grace) {
  closing_ = true;
  close_deadline_ = Clock::now() + grace;
  arm_timer();
  if (!writing_ && queue_.empty()) do_close();
}

void Session::maybe_finish() {
  // The client ended its input: close once every line is answered and written.
  if (input_ended_ && !closed_ && !closing_ && lines_.empty() && !busy_ && !stop_ahead_ && waits_.empty())
    close_after_output(kCloseGrace);
}

void Session::arm_timer() {
  if (closed_) return;
  Clock::time_point deadline;
  if (closing_) {
    deadline = close_deadline_;
  } else if (idle_limit() > 0) {
    deadline = last_input_ + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(idle_limit()));
  } else {
    return;
  }
  timer_.expires_at(deadline);
  timer_.async_wait([self = shared_from_this()](const boost::system::error_code& ec) { self->on_timer(ec); });
}

void Session::on_timer(const boost::system::error_code& ec) {
  if (ec == asio::error::operation_aborted || closed_) return;
  const auto now = Clock::now();
  if (closing_) {
    if (now >= close_deadline_) {
      do_close();  // the client does not read its last lines: give up on them
    } else {
      arm_timer();
    }
    return;
  }
  const auto idle = std::chrono::duration<double>(idle_limit());
  const bool waiting = busy_ || !waits_.empty();
  if (now - last_input_ < idle || waiting) {
    if (waiting) last_input_ = now;  // a slow device call or a pending wait is not the client's silence
    arm_timer();
    return;
  }
  ++context_.idle_closed;
  spdlog::info("connection {} from {}: idle for {} s, closing", id_, peer_, idle_limit());
  const std::string desc =
      !reserved_because_.empty() ? fmt::format("no input for {} s in a reserved slot; closing the connection", idle_limit())
                : fmt::format("no input for {} s; closing the connection", idle_limit());
  if (last_form_ == Form::Json) {
    OrderedJson farewell{{"event", "closing"}, {"error", {{"reason", reason::kTimeout}, {"desc", desc}}}};
    enqueue_reply(protocol::dump_json(farewell) + "\n");
  } else {
    enqueue_reply(fmt::format("ERROR {}: {}\n", reason::kTimeout, desc));
  }
  close_after_output(kCloseGrace);
}

double Session::idle_limit() const {
  const double configured = context_.options.idle_timeout;
  if (reserved_because_.empty()) return configured;
  return configured > 0 ? std::min(configured, kReservedIdleTimeout) : kReservedIdleTimeout;
}

void Session::do_close() {
  if (closed_) return;
  closed_ = true;
  spdlog::debug("connection {} from {} closed: {} requests ({} errors), {} events sent, {} dropped", id_, peer_,
                requests_.load(), errors_.load(), events_sent_.load(), events_dropped_.load());
  context_.hub.unsubscribe_all(id_);
  context_.hub.cancel_waits(id_);
  for (const std::string& device : context_.locks.release_all(id_))
    spdlog::info("connection {} ({}) closed: its lock on {} is released", id_, who(), device);
  timer_.cancel();
  transport_->close();
  queue_.clear();
  queued_events_ = 0;
  queued_ = 0;
  lines_.clear();
  context_.unregister(id_);
}

}  // namespace hexapod::server
