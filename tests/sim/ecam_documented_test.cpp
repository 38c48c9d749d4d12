// ECAM as Galil documents it for the DMC-40x0, against the controller model and the
// command interpreter. Sources (each test names the one it checks):
//   [CR]  Galil, DMC-40x0 Firmware Command Reference: EM, EB, EG, EQ.
//   [UM]  Galil, DMC-40x0 User Manual, "Electronic Cam" (steps: EA, EM, EP, ET, EB1, EG, EQ).
// The expectations are worked out by hand from those texts, not read from the model.
#include <gtest/gtest.h>

#include <string>

#include "hexapod/sim/controller.hpp"
#include "hexapod/sim/galil_emulator.hpp"
#include "sim_test_support.hpp"

namespace hexapod::sim {
namespace {

using test::m3;

Controller make_ecam_controller() { return Controller(Plant(m3(), {}, {})); }

// Runs the master M as a jog at `speed` counts/s for `samples` samples.
void jog_master(Controller& c, double speed, int samples) {
  ASSERT_TRUE(c.set_acceleration(kAxisM, 67107840).ok());
  ASSERT_TRUE(c.jog(kAxisM, speed).ok());
  ASSERT_TRUE(c.begin(axis_bit(kAxisM)).ok());
  c.advance_samples(samples);
}

// A table on master M with cycle 1000 (EP 500: points 0, 1, 2 at master 0, 500, 1000).
void ramp_a(Controller& c, std::int64_t slave_change) {
  ASSERT_TRUE(c.cam_set_master(kAxisM).ok());
  ASSERT_TRUE(c.cam_set_interval(500, 0).ok());
  ASSERT_TRUE(c.cam_set_cycle(kAxisM, 1000).ok());
  ASSERT_TRUE(c.cam_set_cycle(kAxisA, slave_change).ok());
  ASSERT_TRUE(c.cam_set_point(0, kAxisA, 0).ok());
  ASSERT_TRUE(c.cam_set_point(1, kAxisA, 100).ok());
  ASSERT_TRUE(c.cam_set_point(2, kAxisA, slave_change).ok());
}

TEST(EcamDocumented, MasterCycleRangeIsTwoTo8388607AndSlaveChangesAreAbsoluteValues) {
  // [CR] EM: the master's field is its cycle (2 .. 8,388,607); a slave's field is its
  // net change per cycle, "if the change is negative, the absolute value is specified".
  Controller c = make_ecam_controller();
  ASSERT_TRUE(c.cam_set_master(kAxisM).ok());
  ASSERT_TRUE(c.cam_set_interval(32767, 0).ok());
  EXPECT_EQ(c.cam_set_cycle(kAxisM, 0).error, GalilError::number_out_of_range);
  EXPECT_EQ(c.cam_set_cycle(kAxisM, 1).error, GalilError::number_out_of_range);
  EXPECT_TRUE(c.cam_set_cycle(kAxisM, 2).ok());
  // 8,388,607 is in range but above 256 x EP even at the largest EP (256 x 32767 =
  // 8,388,352): TC 103, "master modulus greater than 256 x EP".
  EXPECT_EQ(c.cam_set_cycle(kAxisM, 8388607).error, GalilError::ecam_modulus_too_large);
  EXPECT_TRUE(c.cam_set_cycle(kAxisM, 8388352).ok());
  EXPECT_EQ(c.cam_set_cycle(kAxisM, 8388608).error, GalilError::number_out_of_range);
  EXPECT_EQ(c.cam_set_cycle(kAxisA, -5).error, GalilError::number_out_of_range);
  EXPECT_TRUE(c.cam_set_cycle(kAxisA, 0).ok());
  EXPECT_TRUE(c.cam_set_cycle(kAxisA, 2147483647).ok());
}

TEST(EcamDocumented, Eb1ModularizesTheMasterPosition) {
  // [UM] EB1 enables ECAM; the master's position is modularized to its cycle:
  // 2500 with a cycle of 1000 reads 500 (2500 mod 1000).
  Controller c = make_ecam_controller();
  ASSERT_TRUE(c.define_position(kAxisM, 2500).ok());
  ramp_a(c, 0);
  EXPECT_EQ(c.axis(kAxisM).reference_steps, 2500);  // not before EB1
  ASSERT_TRUE(c.cam_enable(true).ok());
  EXPECT_EQ(c.axis(kAxisM).reference_steps, 500);
  EXPECT_EQ(c.axis(kAxisM).encoder_counts, 500);  // TP of a virtual axis: its reference
}

TEST(EcamDocumented, TheMasterWrapsWithinItsCycleAndASlaveAddsItsChangePerCycle) {
  // [UM] the slave's net change over a master cycle is its EM; the table is cyclic.
  // Master jogs at 4096 counts/s (4 counts a sample) from 0: after 625 samples it has
  // travelled 2500 counts = 2 cycles + 500, so it reads 500 and slave A reads
  // 2 x 1000 + ET at 500 (= 100) = 2100.
  Controller c = make_ecam_controller();
  ramp_a(c, 1000);
  ASSERT_TRUE(c.cam_enable(true).ok());
  ASSERT_TRUE(c.cam_engage(kAxisA, 0).ok());
  ASSERT_TRUE(c.axis(kAxisA).cam_engaged);
  jog_master(c, 4096, 625);
  EXPECT_EQ(c.axis(kAxisM).reference_steps, 500);
  EXPECT_EQ(c.axis(kAxisA).reference_steps, 2100);
}

TEST(EcamDocumented, AFallingSlaveChangeIsGivenAsItsAbsoluteValue) {
  // [CR] EM 1000 for a slave whose table falls from 0 to -1000 over the cycle: after
  // two cycles and 500 counts, -2000 + (-100).
  Controller c = make_ecam_controller();
  ramp_a(c, 1000);
  ASSERT_TRUE(c.cam_set_point(1, kAxisA, -100).ok());
  ASSERT_TRUE(c.cam_set_point(2, kAxisA, -1000).ok());
  ASSERT_TRUE(c.cam_enable(true).ok());
  ASSERT_TRUE(c.cam_engage(kAxisA, 0).ok());
  jog_master(c, 4096, 625);
  EXPECT_EQ(c.axis(kAxisA).reference_steps, -2100);
}

TEST(EcamDocumented, AnEngagingSlaveIsRedefinedIntoItsCycle) {
  // [CR] EG: "once a slave motor is engaged, its position is redefined to fit within
  // the cycle". Slave A at step 2300 with a change per cycle of 1000 reads 300 once
  // engaged; the table's point 0 is 300, so it does not move; its encoder reading
  // moves with it (2000 steps = 100 counts at 0.05 counts per step).
  Controller c = make_ecam_controller();
  ASSERT_TRUE(c.define_position(kAxisA, 2300).ok());
  ASSERT_TRUE(c.define_encoder(kAxisA, 115).ok());
  ramp_a(c, 1000);
  ASSERT_TRUE(c.cam_set_point(0, kAxisA, 300).ok());
  ASSERT_TRUE(c.cam_set_point(2, kAxisA, 1300).ok());
  ASSERT_TRUE(c.cam_enable(true).ok());
  ASSERT_TRUE(c.cam_engage(kAxisA, 0).ok());
  EXPECT_EQ(c.axis(kAxisA).reference_steps, 300);
  EXPECT_EQ(c.axis(kAxisA).encoder_counts, 15);
  c.tick();
  EXPECT_EQ(c.plant().leg(kAxisA).lost_steps_total, 0);
  EXPECT_EQ(c.axis(kAxisA).reference_steps, 300);
}

TEST(EcamDocumented, ASlaveWithoutChangePerCycleKeepsItsAbsolutePosition) {
  // [CR] says nothing of a cycle of 0; assumed: nothing to fit into, no redefinition.
  Controller c = make_ecam_controller();
  ASSERT_TRUE(c.define_position(kAxisA, 2300).ok());
  ramp_a(c, 0);
  ASSERT_TRUE(c.cam_set_point(0, kAxisA, 2300).ok());
  ASSERT_TRUE(c.cam_set_point(1, kAxisA, 2300).ok());
  ASSERT_TRUE(c.cam_set_point(2, kAxisA, 2300).ok());
  ASSERT_TRUE(c.cam_enable(true).ok());
  ASSERT_TRUE(c.cam_engage(kAxisA, 0).ok());
  EXPECT_EQ(c.axis(kAxisA).reference_steps, 2300);
}

TEST(EcamDocumented, EgOutsideTheMastersRangeEngagesAtOnce) {
  // [CR] EG: a position outside the master's range (0 .. cycle-1) engages at once;
  // one inside waits until the master gets there.
  Controller c = make_ecam_controller();
  ramp_a(c, 0);
  ASSERT_TRUE(c.cam_enable(true).ok());
  ASSERT_TRUE(c.cam_engage(kAxisB, 700).ok());
  EXPECT_FALSE(c.axis(kAxisB).cam_engaged);
  ASSERT_TRUE(c.cam_engage(kAxisA, 1000).ok());  // = the cycle: outside 0 .. 999
  EXPECT_TRUE(c.axis(kAxisA).cam_engaged);
  ASSERT_TRUE(c.cam_engage(kAxisC, -1).ok());
  EXPECT_TRUE(c.axis(kAxisC).cam_engaged);
  jog_master(c, 4096, 176);  // 704 counts: past 700
  EXPECT_TRUE(c.axis(kAxisB).cam_engaged);
}

TEST(EcamDocumented, EqOutsideTheRangeDisengagesAtOnceAndEqZeroWhenTheMasterWrapsThroughZero) {
  // [CR] EQ: a position outside the master's range disengages at once. EQ 0 is inside
  // the range: it takes effect when the master's modular position comes back to 0,
  // i.e. after the master completes its cycle (1000 counts: 250 samples at 4/sample).
  Controller c = make_ecam_controller();
  ramp_a(c, 1000);
  ASSERT_TRUE(c.cam_enable(true).ok());
  ASSERT_TRUE(c.cam_engage(kAxisA, 0).ok());
  ASSERT_TRUE(c.cam_engage(kAxisB, 0).ok());
  ASSERT_TRUE(c.cam_disengage(kAxisB, 5000).ok());
  EXPECT_FALSE(c.axis(kAxisB).cam_engaged);
  EXPECT_EQ(c.axis(kAxisB).stop_code, StopCode::at_position);
  jog_master(c, 4096, 50);  // master at 200
  ASSERT_TRUE(c.cam_disengage(kAxisA, 0).ok());
  c.advance_samples(180);   // master at 920: not yet back at 0
  EXPECT_TRUE(c.axis(kAxisA).cam_engaged);
  c.advance_samples(30);    // master passes 1000 = 0 of the next cycle
  EXPECT_FALSE(c.axis(kAxisA).cam_engaged);
  // It stopped where the cycle ended: one cycle's change, 1000 steps (+ at most the
  // 4 counts of one sample into the next cycle: 0.8 steps).
  EXPECT_NEAR(static_cast<double>(c.axis(kAxisA).reference_steps), 1000.0, 1.0);
}

TEST(EcamDocumented, Eb1WithoutAMasterCycleIsRefused) {
  // [CR] EM gives the master's cycle 2 .. 8,388,607, and EB1 modularizes the master to
  // it: without one there is nothing to modularize to (the code, 6, is assumed).
  Controller c = make_ecam_controller();
  ASSERT_TRUE(c.cam_set_master(kAxisM).ok());
  ASSERT_TRUE(c.cam_set_interval(100, 0).ok());
  EXPECT_EQ(c.cam_enable(true).error, GalilError::number_out_of_range);
}

TEST(EcamDocumented, TheInterpreterAnswersQuestionMarkAndTcSixForABadEm) {
  // [CR] EM through the interpreter: out-of-range values answer ? and TC 6.
  GalilEmulator e(make_ecam_controller());
  const int h = *e.open_handle();
  EXPECT_EQ(e.receive(h, "EAM;EP 100,0\r"), "::");
  EXPECT_EQ(e.receive(h, "EMM=0\r"), "?");
  EXPECT_EQ(e.receive(h, "TC1\r"), " 6 Number out of range\r\n:");
  EXPECT_EQ(e.receive(h, "EM -10\r"), "?");
  EXPECT_EQ(e.receive(h, "EMM=2000;EM 10;EB1\r"), ":::");
  EXPECT_EQ(e.receive(h, "MG _EB\r"), " 1.0000\r\n:");
}

}  // namespace
}  // namespace hexapod::sim
