#pragma once
// The claim on a Galil controller, kept in the controller where every host sees it
// (docs/galil.md, "The claim"): two DMC variables, `hxown` (the owning daemon: a host
// tag and its pid in one word) and `hxbeat` (the controller's TIME when the owner last
// refreshed it). A daemon reads the claim right after identification on every
// connection, before anything that can change motion or take the controller's
// streams; a live claim of another daemon is refused, naming it. A claim whose
// heartbeat is older than `stale_s` on the controller's own clock (one read:
// `MG hxown,hxbeat,TIME`) may be taken, and is logged with its old owner. A variable
// that does not exist (a power cycle) means unclaimed.
//
//   GalilClaim claim(send, this_process_owner(), spec.claim_stale_s);
//   if (auto r = claim.acquire(); !r.ok()) return r;  // FAULT / exit 2 naming the owner
//   ... (void)claim.heartbeat(now) from read() ...;  claim.release() at shutdown.
//
// A live claim of a daemon on this host that no longer runs (killed, crashed: its pid gone)
// is taken at once, logged: a restart after a crash need not wait for the claim to go
// stale. "This host" is the owner word's host tag and `hxhost`, a 31-bit hash of the host's
// identity (host name, machine id, pid namespace) the owner writes once it has the claim.
//
// Two daemons taking a free claim in the same moment: the take is one host line that
// sets hxown only if it still holds the value read (`=` in an expression is 1 or 0
// on a DMC), so one of them wins; the other sees the winner in its reply.
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>

#include "hexapod/devices/galil_connection.hpp"

namespace hexapod::dev {

namespace galil_claim {
inline constexpr const char* kOwnerVariable = "hxown";
inline constexpr const char* kBeatVariable = "hxbeat";
inline constexpr const char* kHostVariable = "hxhost";
inline constexpr double kTimePerSecond = 1024.0;  // TIME counts servo samples (TM 1000)
inline constexpr int kPidBits = 22;               // Linux's pid_max is at most 2^22
inline constexpr std::int64_t kMaxHostTag = 511;  // 9 bits: the owner word stays below 2^31
inline constexpr double kBeatPeriodS = 0.25;      // s, the owner's refresh (at most)
inline constexpr double kDefaultStaleS = 5.0;     // s, a claim without a heartbeat this long may be taken
inline constexpr double kMinStaleS = 2.0;         // s, twice the slowest read() period (1 Hz)
}  // namespace galil_claim

// 1..511 from the host's identity (FNV-1a): the same on every run on one host.
std::int64_t host_tag_of(const std::string& host_identity);
// This host's tag (host name, /etc/machine-id and the pid namespace: a container with
// its own pids is another host here), computed once.
std::int64_t this_host_tag();
// 1..2^31-1 from the same identity: hxhost, which tells this host's claims from those of
// another host whose tag is the same (1 in 511).
std::int64_t this_host_hash();
// Whether a process runs as `pid` on this host (a zombie does not): any process, so that a
// live daemon under another name is never taken for a dead one (pid reuse costs a wait).
bool process_runs(long pid);
// The owner word of a daemon: host tag * 2^22 + pid (never 0: the tag is at least 1).
std::int64_t owner_word(std::int64_t host_tag, long pid);
// This process's owner word.
std::int64_t this_process_owner();
// "hexapodd pid 4321 on this host (hxown 155193553)" / "... on another host (host tag 37, hxown ...)".
std::string describe_owner(std::int64_t owner);

// One command line to the controller; `expect_refusal`: a refusal is an expected
// answer (a variable not defined yet), not worth a warning.
using ClaimSend = std::function<GalilCommandResult(const std::string& line, bool expect_refusal)>;

struct ClaimResult {
  enum class Status { ok, held_by_other, failed };
  Status status = Status::ok;
  std::string message;     // for people: whose claim, how old its heartbeat; or what failed
  std::int64_t owner = 0;  // the holder (held_by_other), or the stale owner taken over (ok)
  bool ok() const { return status == Status::ok; }
};

// What the controller holds now.
struct ClaimState {
  enum class Kind { unclaimed, undefined, ours, live, stale, dead };  // dead: its owner on this host no longer runs
  Kind kind = Kind::undefined;
  std::int64_t owner = 0;  // hxown
  double age_s = -1;       // s since the last heartbeat on the controller's clock; -1: none
};

class GalilClaim {
 public:
  // `owner_alive`: whether the daemon of a pid on this host still runs (tests fake it).
  GalilClaim(ClaimSend send, std::int64_t self, double stale_s,
             std::function<bool(long pid)> owner_alive = process_runs);

  // Reads the claim (read-only).
  ClaimResult read(ClaimState& state);
  // On each connection, after identification: takes the claim when it is free, ours
  // or stale (logged with the old owner); held_by_other, naming the holder and its
  // heartbeat's age, when another daemon's is live. Nothing else is sent then.
  ClaimResult acquire();
  // From read(): at most every kBeatPeriodS of `now`, hxbeat=TIME and hxown read back on
  // one line. held_by_other when another daemon has taken the claim since.
  ClaimResult heartbeat(std::chrono::steady_clock::time_point now);
  // Gives the claim back (hxown=0) if it is still ours. Best effort: at shutdown.
  void release();

  bool held() const { return held_; }
  std::int64_t self() const { return self_; }
  double stale_s() const { return stale_s_; }

 private:
  ClaimResult take(const ClaimState& found);
  ClaimResult failed(const std::string& what, const GalilCommandResult& r) const;

  ClaimSend send_;
  std::int64_t self_;
  double stale_s_;
  std::function<bool(long)> owner_alive_;
  bool held_ = false;
  std::chrono::steady_clock::time_point next_beat_{};
};

// At start-up, before any drive is made: connects to host:port, asks ^R^V and reads the
// claim, nothing else. held_by_other (the daemon exits 2) when another daemon's claim is
// live; failed when the controller does not answer as a DMC (the daemon then starts in
// FAULT and its drive retries, as for any unreachable controller); ok otherwise.
ClaimResult check_controller_claim(const std::string& host, std::uint16_t port, double command_timeout_s,
                                   double stale_s);

}  // namespace hexapod::dev
