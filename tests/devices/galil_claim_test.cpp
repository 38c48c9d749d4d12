// The claim on a Galil controller kept in the controller (galil_claim.hpp, issue 24
// items 1 and 9), over the DMC emulator in this process: one variable namespace for
// every handle, as a DMC has, TIME on its simulated clock, so staleness is judged on
// the controller's clock and every step is deterministic.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <sys/wait.h>
#include <unistd.h>

#include <chrono>

#include "../kinematics/test_support.hpp"
#include "hexapod/devices/galil_claim.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_emulator.hpp"

namespace hexapod::dev {
namespace {

using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

// One daemon's handle on the emulated controller: every line it sends is kept.
struct Handle {
  sim::GalilEmulator* emulator;
  int handle;
  std::vector<std::string> sent;
  std::function<void(const std::string&)> before;  // runs before a line (another party's command)

  GalilCommandResult send(const std::string& line, bool) {
    if (before) before(line);
    sent.push_back(line);
    protocol::GalilReplyReader reader(false);
    reader.feed(emulator->receive(handle, line + "\r"));
    GalilCommandResult r;
    for (int i = 0; i < count_galil_commands(line); ++i) {
      auto reply = reader.next();
      if (!reply) {
        r.status = GalilCommandResult::Status::garbled;
        r.error = "no reply";
        return r;
      }
      if (!reply->ok()) {
        r.status = GalilCommandResult::Status::rejected;
        r.error = "TC1: " + emulator->receive(handle, "TC1\r");
        return r;
      }
      r.replies.push_back(*reply);
    }
    return r;
  }
  ClaimSend sender() {
    return [this](const std::string& line, bool expect_refusal) { return send(line, expect_refusal); };
  }
};

class ClaimInTheController : public ::testing::Test {
 protected:
  ClaimInTheController() : emulator_(sim::Controller(sim::Plant(test::m3(), {}, {}))) {}

  Handle open() { return Handle{&emulator_, *emulator_.open_handle(), {}, {}}; }
  double variable(const std::string& name) { return emulator_.variable(name).value_or(-1); }

  static constexpr double kStale = 3.0;  // s
  // Whether the owners' pids run a hexapodd on this host: they do, unless a test says not.
  bool owners_run_ = true;
  std::function<bool(long)> alive_ = [this](long) { return owners_run_; };
  const std::int64_t first_ = owner_word(this_host_tag(), 4321);
  const std::int64_t second_ = owner_word(this_host_tag(), 8765);
  sim::GalilEmulator emulator_;
};

TEST(ClaimOwner, TheWordHoldsTheHostTagAndThePidBelowTwoToThe31) {
  const std::int64_t tag = host_tag_of("beamline-ctl/0123456789abcdef");
  EXPECT_GE(tag, 1);
  EXPECT_LE(tag, galil_claim::kMaxHostTag);
  EXPECT_EQ(host_tag_of("beamline-ctl/0123456789abcdef"), tag) << "the same on every run";
  const std::int64_t word = owner_word(galil_claim::kMaxHostTag, (1L << 22) - 1);
  EXPECT_EQ(word, 2147483647) << "the largest word still fits a DMC variable's integer part";
  EXPECT_GT(this_process_owner(), 0);
  EXPECT_THAT(describe_owner(owner_word(this_host_tag(), 4321)), HasSubstr("hexapodd pid 4321 on this host (hxown "));
  const std::int64_t other_tag = this_host_tag() == 5 ? 6 : 5;
  EXPECT_THAT(describe_owner(owner_word(other_tag, 99)),
              HasSubstr(fmt::format("hexapodd pid 99 on another host (host tag {}", other_tag)));
  EXPECT_THAT(describe_owner(7), HasSubstr("an owner hexapodd does not know (hxown 7"));
}

TEST_F(ClaimInTheController, AFreshControllerIsUnclaimedAndTheFirstDaemonTakesIt) {
  Handle a = open();
  GalilClaim claim(a.sender(), first_, kStale, alive_);
  ASSERT_TRUE(claim.acquire().ok());
  EXPECT_TRUE(claim.held());
  EXPECT_EQ(variable("hxown"), static_cast<double>(first_));
  EXPECT_NEAR(variable("hxbeat"), variable("TIME"), 2) << "the heartbeat on the controller's clock";
  EXPECT_EQ(a.sent.front(), "MG hxown,hxbeat,TIME") << "the claim is read first";
}

TEST_F(ClaimInTheController, ALiveClaimOfAnotherDaemonIsRefusedNamingItAndNothingIsWritten) {
  Handle a = open(), b = open();
  GalilClaim owner(a.sender(), first_, kStale, alive_);
  ASSERT_TRUE(owner.acquire().ok());
  emulator_.advance(1.0);
  GalilClaim second(b.sender(), second_, kStale, alive_);
  const ClaimResult r = second.acquire();
  EXPECT_EQ(r.status, ClaimResult::Status::held_by_other);
  EXPECT_EQ(r.owner, first_);
  EXPECT_THAT(r.message, HasSubstr("claimed by hexapodd pid 4321 on this host"));
  EXPECT_THAT(r.message, HasSubstr("heartbeat is 1.00 s old"));
  EXPECT_FALSE(second.held());
  EXPECT_EQ(variable("hxown"), static_cast<double>(first_));
  for (const std::string& line : b.sent) EXPECT_EQ(line.rfind("MG ", 0), 0u) << "only reads: " << line;
}

TEST_F(ClaimInTheController, TheHeartbeatKeepsTheClaimLiveOnTheControllersClock) {
  Handle a = open(), b = open();
  GalilClaim owner(a.sender(), first_, kStale, alive_);
  ASSERT_TRUE(owner.acquire().ok());
  auto now = Clock::now();
  // 10 s of controller time, a refresh every 0.25 s (the host clock given to heartbeat()).
  for (int i = 0; i < 40; ++i) {
    emulator_.advance(0.25);
    now += std::chrono::milliseconds(250);
    ASSERT_TRUE(owner.heartbeat(now).ok());
  }
  EXPECT_FALSE(GalilClaim(b.sender(), second_, kStale, alive_).acquire().ok());
  // Called faster than the beat period: one command per period, not per call.
  const std::size_t before = a.sent.size();
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(owner.heartbeat(now + std::chrono::milliseconds(10 * i)).ok());
  EXPECT_EQ(a.sent.size(), before);
  ASSERT_TRUE(owner.heartbeat(now + std::chrono::milliseconds(250)).ok());
  EXPECT_EQ(a.sent.size(), before + 1);
  EXPECT_EQ(a.sent.back(), "hxbeat=TIME;MG hxown");
}

TEST_F(ClaimInTheController, AStaleClaimIsTakenAndItsOwnerLearnsAtItsNextHeartbeat) {
  Handle a = open(), b = open();
  GalilClaim owner(a.sender(), first_, kStale, alive_);
  ASSERT_TRUE(owner.acquire().ok());
  emulator_.advance(kStale - 0.1);
  EXPECT_FALSE(GalilClaim(b.sender(), second_, kStale, alive_).acquire().ok()) << "not stale yet";
  emulator_.advance(0.2);
  GalilClaim second(b.sender(), second_, kStale, alive_);
  const ClaimResult taken = second.acquire();
  ASSERT_TRUE(taken.ok()) << taken.message;
  EXPECT_EQ(taken.owner, first_) << "the old owner, for the log";
  EXPECT_EQ(variable("hxown"), static_cast<double>(second_));
  // The old owner (frozen meanwhile) wakes up: its claim is gone, it says to whom.
  const ClaimResult lost = owner.heartbeat(Clock::now() + std::chrono::seconds(10));
  EXPECT_EQ(lost.status, ClaimResult::Status::held_by_other);
  EXPECT_THAT(lost.message, HasSubstr("taken by hexapodd pid 8765 on this host"));
  EXPECT_FALSE(owner.held());
}

TEST_F(ClaimInTheController, AHeartbeatFromBeforeAResetIsStale) {
  // Variables burned (BV) come back after a reset while TIME starts again: a heartbeat
  // later than the clock is no sign of life.
  emulator_.define_variable("hxown", static_cast<double>(first_));
  emulator_.define_variable("hxbeat", variable("TIME") + 100000);
  Handle b = open();
  GalilClaim second(b.sender(), second_, kStale, alive_);
  ClaimState state;
  ASSERT_TRUE(second.read(state).ok());
  EXPECT_EQ(state.kind, ClaimState::Kind::stale);
  EXPECT_TRUE(second.acquire().ok());
}

TEST_F(ClaimInTheController, AnOwnerWithoutAHeartbeatIsStaleAndZeroIsUnclaimed) {
  emulator_.define_variable("hxown", static_cast<double>(first_));  // hxbeat never defined
  Handle b = open();
  GalilClaim second(b.sender(), second_, kStale, alive_);
  ClaimState state;
  ASSERT_TRUE(second.read(state).ok());
  EXPECT_EQ(state.kind, ClaimState::Kind::stale);
  emulator_.define_variable("hxown", 0);
  ASSERT_TRUE(second.read(state).ok());
  EXPECT_EQ(state.kind, ClaimState::Kind::unclaimed);
}

TEST_F(ClaimInTheController, AReleasedClaimIsFreeAtOnceAndOursAgainOnAReconnection) {
  Handle a = open(), b = open();
  GalilClaim owner(a.sender(), first_, kStale, alive_);
  ASSERT_TRUE(owner.acquire().ok());
  ASSERT_TRUE(owner.acquire().ok()) << "a reconnection of the same daemon finds its own claim";
  owner.release();
  EXPECT_EQ(variable("hxown"), 0);
  EXPECT_FALSE(owner.held());
  EXPECT_TRUE(GalilClaim(b.sender(), second_, kStale, alive_).acquire().ok()) << "no wait after an orderly release";
  owner.release();  // not held: nothing sent, the new owner's claim stays
  EXPECT_EQ(variable("hxown"), static_cast<double>(second_));
}

TEST_F(ClaimInTheController, OfTwoDaemonsTakingAStaleClaimAtOnceOneWins) {
  Handle a = open(), b = open(), c = open();
  GalilClaim owner(a.sender(), first_, kStale, alive_);
  ASSERT_TRUE(owner.acquire().ok());
  emulator_.advance(kStale + 1);
  // b reads the claim stale; c takes it between b's read and b's take.
  const std::int64_t third = owner_word(this_host_tag(), 999);
  b.before = [&](const std::string& line) {
    if (line.rfind("hxown=hxown+", 0) == 0) {
      EXPECT_TRUE(GalilClaim(c.sender(), third, kStale, alive_).acquire().ok());
    }
  };
  const ClaimResult r = GalilClaim(b.sender(), second_, kStale, alive_).acquire();
  EXPECT_EQ(r.status, ClaimResult::Status::held_by_other);
  EXPECT_THAT(r.message, HasSubstr("claimed by hexapodd pid 999 on this host"));
  EXPECT_EQ(variable("hxown"), static_cast<double>(third));
}

TEST_F(ClaimInTheController, AResetBehindTheLinkIsNoticedAtTheHeartbeat) {
  Handle a = open();
  GalilClaim owner(a.sender(), first_, kStale, alive_);
  ASSERT_TRUE(owner.acquire().ok());
  sim::GalilEmulator power_cycled(sim::Controller(sim::Plant(test::m3(), {}, {})));  // no variables
  a.emulator = &power_cycled;
  a.handle = *power_cycled.open_handle();
  const ClaimResult r = owner.heartbeat(Clock::now() + std::chrono::seconds(1));
  EXPECT_EQ(r.status, ClaimResult::Status::failed);
  EXPECT_THAT(r.message, HasSubstr("claim variables are gone"));
}

TEST_F(ClaimInTheController, ALiveClaimOfADaemonOfThisHostThatNoLongerRunsIsTakenAtOnce) {
  // A crash, then a restart (systemd's RestartSec=2s): the claim is seconds old, but its
  // pid runs no hexapodd here, and hxhost says the claim is this host's.
  Handle a = open(), b = open();
  ASSERT_TRUE(GalilClaim(a.sender(), first_, kStale, alive_).acquire().ok());
  EXPECT_EQ(variable("hxhost"), static_cast<double>(this_host_hash()));
  emulator_.advance(0.5);
  owners_run_ = false;
  const ClaimResult r = GalilClaim(b.sender(), second_, kStale, alive_).acquire();
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.owner, first_);
  EXPECT_EQ(variable("hxown"), static_cast<double>(second_));
}

TEST_F(ClaimInTheController, ALiveClaimOfAnotherHostWithTheSameTagIsNotTakenForADeadOne) {
  Handle a = open(), b = open();
  ASSERT_TRUE(GalilClaim(a.sender(), first_, kStale, alive_).acquire().ok());
  const std::int64_t other_host = this_host_hash() == 7 ? 8 : 7;  // another host whose tag is this host's
  emulator_.define_variable("hxhost", static_cast<double>(other_host));
  owners_run_ = false;  // no such pid here: it runs on the other host
  const ClaimResult r = GalilClaim(b.sender(), second_, kStale, alive_).acquire();
  EXPECT_EQ(r.status, ClaimResult::Status::held_by_other);
  EXPECT_EQ(variable("hxown"), static_cast<double>(first_));
}

TEST(ClaimOwner, AProcessRunsUntilItIsReapedOrAZombie) {
  EXPECT_TRUE(process_runs(static_cast<long>(::getpid())));
  EXPECT_FALSE(process_runs(0));
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ASSERT_GT(child, 0);
  for (int i = 0; i < 500 && process_runs(child); ++i) ::usleep(2000);  // until it is a zombie
  EXPECT_FALSE(process_runs(child)) << "a zombie does not run";
  ::waitpid(child, nullptr, 0);
  EXPECT_FALSE(process_runs(child));
  EXPECT_GE(this_host_hash(), 1);
  EXPECT_LE(this_host_hash(), 2147483647);
}

}  // namespace
}  // namespace hexapod::dev
