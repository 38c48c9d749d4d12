// One axis' PVT buffer on its own: the cubic of each segment, the count of segments
// run, the end marker and a buffer that runs dry; no plant, no controller.
#include <gtest/gtest.h>

#include "hexapod/sim/pvt_buffer.hpp"

namespace hexapod::sim {
namespace {

constexpr double kSamplePeriod = 1.0 / 1024.0;

// Runs samples until the buffer reports something other than running.
PvtBuffer::Sample run_out(PvtBuffer& buffer, int& samples, PvtBuffer::Sample& last_moved) {
  for (samples = 1; samples < 100000; ++samples) {
    const PvtBuffer::Sample sample = buffer.step();
    if (sample.moved) last_moved = sample;
    if (sample.outcome != PvtBuffer::Sample::Outcome::running) return sample;
  }
  return {};
}

TEST(PvtBuffer, SegmentsEndAtTheirDistanceAndVelocity) {
  PvtBuffer buffer(kSamplePeriod);
  buffer.add({5000, 15000, 512});
  buffer.add({5000, 0, 512});
  buffer.mark_end();
  buffer.begin(100);
  EXPECT_EQ(buffer.buffered(), 2);
  PvtBuffer::Sample sample;
  for (int k = 0; k < 512; ++k) sample = buffer.step();
  EXPECT_DOUBLE_EQ(sample.position, 5100);
  EXPECT_DOUBLE_EQ(sample.velocity, 15000);
  EXPECT_EQ(sample.outcome, PvtBuffer::Sample::Outcome::running);
  EXPECT_EQ(buffer.executed(), 1);
  for (int k = 0; k < 512; ++k) sample = buffer.step();
  EXPECT_DOUBLE_EQ(sample.position, 10100);
  EXPECT_DOUBLE_EQ(sample.velocity, 0);
  EXPECT_TRUE(sample.moved);
  EXPECT_EQ(sample.outcome, PvtBuffer::Sample::Outcome::done);
  EXPECT_EQ(buffer.executed(), 2);
}

TEST(PvtBuffer, HalfwayThroughASymmetricSegmentIsHalfTheDistance) {
  PvtBuffer buffer(kSamplePeriod);
  buffer.add({1000, 0, 100});  // from rest to rest: the cubic is symmetric
  buffer.begin(0);
  PvtBuffer::Sample sample;
  for (int k = 0; k < 50; ++k) sample = buffer.step();
  EXPECT_NEAR(sample.position, 500, 1e-9);
  EXPECT_NEAR(sample.velocity, 1.5 * 1000 / (100 * kSamplePeriod), 1e-6);  // peak of the cubic
}

TEST(PvtBuffer, WithoutAnEndMarkerTheBufferRunsDry) {
  PvtBuffer buffer(kSamplePeriod);
  buffer.add({10, 0, 4});
  buffer.begin(0);
  int samples = 0;
  PvtBuffer::Sample moved;
  const PvtBuffer::Sample last = run_out(buffer, samples, moved);
  EXPECT_EQ(last.outcome, PvtBuffer::Sample::Outcome::buffer_empty);
  EXPECT_FALSE(last.moved);
  EXPECT_EQ(samples, 5);  // four samples of motion, then nothing left
  EXPECT_DOUBLE_EQ(moved.position, 10);
}

TEST(PvtBuffer, BeginDropsWhatAnEarlierMoveRanAndClearKeepsTheCount) {
  PvtBuffer buffer(kSamplePeriod);
  buffer.add({10, 0, 2});
  buffer.add({20, 0, 2});
  buffer.begin(0);
  buffer.step();
  buffer.step();  // the first segment has run
  EXPECT_EQ(buffer.buffered(), 1);
  buffer.begin(0);  // a new BT starts at the second segment
  EXPECT_EQ(buffer.executed(), 0);
  buffer.step();
  const PvtBuffer::Sample sample = buffer.step();
  EXPECT_DOUBLE_EQ(sample.position, 20);
  buffer.mark_end();
  buffer.clear();
  EXPECT_EQ(buffer.buffered(), 0);
  EXPECT_FALSE(buffer.end_marked());
  EXPECT_EQ(buffer.executed(), 1);
}

}  // namespace
}  // namespace hexapod::sim
