#include "hexapod/devices/galil_claim.hpp"

#include <fmt/format.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <cerrno>

#include <cmath>
#include <fstream>
#include <sstream>

#include "hexapod/devices/galil_controller_port.hpp"
#include "hexapod/protocol/galil_reply.hpp"

namespace hexapod::dev {

namespace {

using Clock = std::chrono::steady_clock;
constexpr std::int64_t kPidMask = (std::int64_t{1} << galil_claim::kPidBits) - 1;

std::string read_first_line(const char* path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

std::string host_name() {
  char name[256] = {};
  if (::gethostname(name, sizeof name - 1) != 0) return "unknown-host";
  return name;
}

// The numbers of a reply's text, exactly `count` of them.
std::optional<std::vector<double>> numbers_of(const std::string& text, std::size_t count) {
  auto v = protocol::parse_galil_numbers(text);
  if (!v || v->size() != count) return std::nullopt;
  return v;
}

std::int64_t word_of(double value) { return static_cast<std::int64_t>(std::llround(value)); }

const char* kind_name(ClaimState::Kind kind) {
  switch (kind) {
    case ClaimState::Kind::unclaimed: return "unclaimed";
    case ClaimState::Kind::undefined: return "unclaimed (no claim variables: the controller was power-cycled or reset)";
    case ClaimState::Kind::ours: return "ours";
    case ClaimState::Kind::live: return "live";
    case ClaimState::Kind::stale: return "stale";
    case ClaimState::Kind::dead: return "held by a daemon of this host that no longer runs";
  }
  return "?";
}

}  // namespace

std::int64_t host_tag_of(const std::string& host_identity) {
  std::uint64_t h = 14695981039346656037ull;  // FNV-1a, 64 bits
  for (unsigned char c : host_identity) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return 1 + static_cast<std::int64_t>(h % static_cast<std::uint64_t>(galil_claim::kMaxHostTag));
}

std::string host_identity() {
  char ns[64] = {};
  const ssize_t n = ::readlink("/proc/self/ns/pid", ns, sizeof ns - 1);
  return host_name() + "/" + read_first_line("/etc/machine-id") + "/" + (n > 0 ? std::string(ns, n) : std::string());
}

std::int64_t this_host_tag() {
  static const std::int64_t tag = host_tag_of(host_identity());
  return tag;
}

std::int64_t this_host_hash() {
  static const std::int64_t hash = [] {
    std::uint32_t h = 2166136261u;  // FNV-1a, 32 bits, of the identity read backwards (not the tag's hash)
    const std::string identity = host_identity();
    for (auto c = identity.rbegin(); c != identity.rend(); ++c) {
      h ^= static_cast<unsigned char>(*c);
      h *= 16777619u;
    }
    return static_cast<std::int64_t>(h % 2147483646u) + 1;
  }();
  return hash;
}

bool process_runs(long pid) {
  if (pid <= 0) return false;
  // "PID (name) S ...": the state after the name's closing parenthesis; Z and X are gone.
  const std::string stat = read_first_line(fmt::format("/proc/{}/stat", pid).c_str());
  const auto close = stat.rfind(')');
  if (close != std::string::npos && close + 2 < stat.size()) return stat[close + 2] != 'Z' && stat[close + 2] != 'X';
  // No /proc: the signal 0 check (EPERM: it runs, as another user).
  return ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

std::int64_t owner_word(std::int64_t host_tag, long pid) {
  return (host_tag << galil_claim::kPidBits) | (static_cast<std::int64_t>(pid) & kPidMask);
}

std::int64_t this_process_owner() { return owner_word(this_host_tag(), static_cast<long>(::getpid())); }

std::string describe_owner(std::int64_t owner) {
  const std::int64_t tag = owner >> galil_claim::kPidBits;
  const std::int64_t pid = owner & kPidMask;
  if (owner <= 0 || tag < 1 || tag > galil_claim::kMaxHostTag)
    return fmt::format("an owner hexapodd does not know (hxown {}: set by hand?)", owner);
  if (tag == this_host_tag()) return fmt::format("hexapodd pid {} on this host (hxown {})", pid, owner);
  return fmt::format("hexapodd pid {} on another host (host tag {}, hxown {})", pid, tag, owner);
}

GalilClaim::GalilClaim(ClaimSend send, std::int64_t self, double stale_s, std::function<bool(long pid)> owner_alive)
    : send_(std::move(send)), self_(self), stale_s_(stale_s), owner_alive_(std::move(owner_alive)) {}

ClaimResult GalilClaim::failed(const std::string& what, const GalilCommandResult& r) const {
  return {ClaimResult::Status::failed, what + ": " + (r.error.empty() ? printable_reply(r.text()) : r.error), 0};
}

ClaimResult GalilClaim::read(ClaimState& state) {
  using galil_claim::kBeatVariable, galil_claim::kOwnerVariable;
  state = ClaimState{};
  const std::string all = fmt::format("MG {},{},TIME", kOwnerVariable, kBeatVariable);
  const GalilCommandResult r = send_(all, /*expect_refusal=*/true);
  if (r.ok()) {
    const auto v = numbers_of(r.text(), 3);
    if (!v)
      return {ClaimResult::Status::failed,
              "'" + all + "' answered '" + printable_reply(r.text()) + "': expected 3 numbers", 0};
    state.owner = word_of((*v)[0]);
    // On the controller's clock; negative: the heartbeat is from before a reset (variables
    // burned with BV come back, TIME starts again).
    const double age = ((*v)[2] - (*v)[1]) / galil_claim::kTimePerSecond;
    state.age_s = age >= 0 ? age : -1;
  } else if (r.status == GalilCommandResult::Status::rejected) {
    // One of them is not defined: the owner alone says whether there is a claim.
    const GalilCommandResult owner = send_(fmt::format("MG {}", kOwnerVariable), true);
    if (owner.status == GalilCommandResult::Status::rejected) {
      state.kind = ClaimState::Kind::undefined;
      return {};
    }
    if (!owner.ok()) return failed("reading the controller's claim (MG hxown)", owner);
    const auto v = numbers_of(owner.text(), 1);
    if (!v) return {ClaimResult::Status::failed, "'MG hxown' answered '" + printable_reply(owner.text()) + "'", 0};
    state.owner = word_of((*v)[0]);
  } else {
    return failed("reading the controller's claim (" + all + ")", r);
  }
  if (state.owner == 0)
    state.kind = ClaimState::Kind::unclaimed;
  else if (state.owner == self_)
    state.kind = ClaimState::Kind::ours;
  else if (state.age_s >= 0 && state.age_s <= stale_s_)
    state.kind = ClaimState::Kind::live;
  else
    state.kind = ClaimState::Kind::stale;
  // Live, of this host's tag, its pid gone: this host's (hxhost says), so dead.
  if (state.kind == ClaimState::Kind::live && (state.owner >> galil_claim::kPidBits) == this_host_tag() &&
      !owner_alive_(static_cast<long>(state.owner & kPidMask))) {
    const GalilCommandResult host = send_(fmt::format("MG {}", galil_claim::kHostVariable), true);
    if (!host.ok() && host.status != GalilCommandResult::Status::rejected) return failed("reading hxhost", host);
    const auto v = host.ok() ? numbers_of(host.text(), 1) : std::nullopt;
    if (v && word_of((*v)[0]) == this_host_hash()) state.kind = ClaimState::Kind::dead;
  }
  return {};
}

ClaimResult GalilClaim::acquire() {
  held_ = false;
  ClaimState found;
  if (auto r = read(found); !r.ok()) return r;
  if (found.kind == ClaimState::Kind::live)
    return {ClaimResult::Status::held_by_other,
            fmt::format("the controller is claimed by {}, whose heartbeat is {:.2f} s old (claims go stale after "
                        "claim_stale_s = {} s): nothing was sent that moves; stop that daemon first",
                        describe_owner(found.owner), found.age_s, stale_s_),
            found.owner};
  return take(found);
}

ClaimResult GalilClaim::take(const ClaimState& found) {
  using galil_claim::kBeatVariable, galil_claim::kOwnerVariable;
  const std::int64_t old = found.kind == ClaimState::Kind::undefined ? 0 : found.owner;
  if (found.kind == ClaimState::Kind::undefined) {
    const GalilCommandResult defined = send_(fmt::format("{}=0", kOwnerVariable), false);
    if (!defined.ok()) return failed("defining the claim variable hxown", defined);
  }
  // Set only if it still holds what was read: of two daemons taking it at once, one wins.
  const std::string line =
      fmt::format("{0}={0}+(({0}={1})*({2}));{3}=TIME;MG {0}", kOwnerVariable, old, self_ - old, kBeatVariable);
  GalilCommandResult r = send_(line, /*expect_refusal=*/true);
  if (r.status == GalilCommandResult::Status::rejected)  // a controller without comparisons in expressions
    r = send_(fmt::format("{0}={1};{2}=TIME;MG {0}", kOwnerVariable, self_, kBeatVariable), false);
  if (!r.ok()) return failed("taking the controller's claim", r);
  const auto v = numbers_of(r.last_text(), 1);
  if (!v)
    return {ClaimResult::Status::failed, "taking the claim: MG hxown answered '" + printable_reply(r.last_text()) + "'",
            0};
  const std::int64_t winner = word_of((*v)[0]);
  if (winner != self_)
    return {ClaimResult::Status::held_by_other,
            fmt::format("the controller was claimed by {} in the same moment: nothing was sent that moves",
                        describe_owner(winner)),
            winner};
  // Which host it is, for a successor on this host after a crash (see ClaimState::Kind::dead).
  if (const auto h = send_(fmt::format("{}={}", galil_claim::kHostVariable, this_host_hash()), false); !h.ok())
    return failed("writing hxhost", h);
  held_ = true;
  next_beat_ = Clock::now() + std::chrono::milliseconds(static_cast<int>(galil_claim::kBeatPeriodS * 1000));
  if (found.kind == ClaimState::Kind::dead) {
    spdlog::warn("galil: took over the claim of {}, which no longer runs (its heartbeat {:.2f} s old), as {}",
                 describe_owner(found.owner), found.age_s, describe_owner(self_));
    return {ClaimResult::Status::ok, "", found.owner};
  }
  if (found.kind == ClaimState::Kind::stale) {
    spdlog::warn(
        "galil: took over the stale claim of {} (its heartbeat {}; claim_stale_s = {} s) as {}",
        describe_owner(found.owner),
        found.age_s >= 0 ? fmt::format("{:.2f} s old", found.age_s) : std::string("missing or from before a reset"),
        stale_s_, describe_owner(self_));
    return {ClaimResult::Status::ok, "", found.owner};
  }
  if (found.kind == ClaimState::Kind::ours)
    spdlog::info("galil: the controller's claim is this daemon's already ({})", describe_owner(self_));
  else
    spdlog::info("galil: claimed the controller as hexapodd pid {} on host {} (hxown {}, host tag {}); it was {}",
                 self_ & kPidMask, host_name(), self_, self_ >> galil_claim::kPidBits, kind_name(found.kind));
  return {};
}

ClaimResult GalilClaim::heartbeat(Clock::time_point now) {
  if (!held_ || now < next_beat_) return {};
  next_beat_ = now + std::chrono::milliseconds(static_cast<int>(galil_claim::kBeatPeriodS * 1000));
  const GalilCommandResult r =
      send_(fmt::format("{}=TIME;MG {}", galil_claim::kBeatVariable, galil_claim::kOwnerVariable), false);
  if (r.status == GalilCommandResult::Status::rejected) {
    held_ = false;
    return {ClaimResult::Status::failed, "the controller's claim variables are gone (a reset?): re-synchronising", 0};
  }
  if (!r.ok()) return failed("refreshing the controller's claim", r);
  const auto v = numbers_of(r.last_text(), 1);
  const std::int64_t owner = v ? word_of((*v)[0]) : -1;
  if (owner == self_) return {};
  held_ = false;
  return {ClaimResult::Status::held_by_other,
          fmt::format("the controller's claim was taken by {} (this daemon's heartbeat lapsed for more than "
                      "claim_stale_s = {} s?): this daemon no longer drives it and sends nothing that moves",
                      describe_owner(owner), stale_s_),
          owner};
}

void GalilClaim::release() {
  if (!held_) return;
  held_ = false;
  const GalilCommandResult r = send_(fmt::format("MG {}", galil_claim::kOwnerVariable), false);
  const auto v = r.ok() ? numbers_of(r.text(), 1) : std::nullopt;
  if (!v || word_of((*v)[0]) != self_) return;  // not ours any more: nothing to give back
  if (send_(fmt::format("{}=0", galil_claim::kOwnerVariable), false).ok())
    spdlog::info("galil: released the controller's claim ({})", describe_owner(self_));
}

ClaimResult check_controller_claim(const std::string& host, std::uint16_t port, double command_timeout_s,
                                   double stale_s) {
  const auto timeout = std::chrono::milliseconds(static_cast<int>(command_timeout_s * 1000));
  GalilConnection link;
  std::string error;
  if (!link.connect(host, port, timeout, error)) return {ClaimResult::Status::failed, error, 0};
  const GalilCommandResult identity = link.command_bytes("\x12\x16\r", 1, timeout);
  if (!identity.ok() || identity.text().rfind("DMC", 0) != 0)
    return {ClaimResult::Status::failed,
            "identify (^R^V) answered '" + printable_reply(identity.ok() ? identity.text() : identity.error) + "'", 0};
  GalilClaim claim(
      [&](const std::string& line, bool expect_refusal) { return link.command(line, timeout, 0, expect_refusal); },
      this_process_owner(), stale_s);
  ClaimState state;
  if (auto r = claim.read(state); !r.ok()) return r;
  if (state.kind != ClaimState::Kind::live) return {};
  return {ClaimResult::Status::held_by_other,
          fmt::format("claimed by {}, whose heartbeat is {:.2f} s old (claims go stale after claim_stale_s = {} s)",
                      describe_owner(state.owner), state.age_s, stale_s),
          state.owner};
}

}  // namespace hexapod::dev
