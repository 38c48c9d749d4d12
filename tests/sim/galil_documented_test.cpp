// Items of Galil's documents other than ECAM, against the controller model and the
// command interpreter (issue 14). Sources are named in each test.
#include <gtest/gtest.h>

#include "hexapod/protocol/galil_record.hpp"
#include "hexapod/sim/controller.hpp"
#include "sim_test_support.hpp"

namespace hexapod::sim {
namespace {

using test::m3;

TEST(GalilDocumented, TheDataRecordVelocityIs64TimesTv) {
  // Galil's data record (gclib GDataRecord4000, axis velocity; EPICS motorGalil
  // divides it by 64): 64 x TV. A jog of 20000 steps/s, reached at once with the
  // largest acceleration, records 1,280,000; TV itself stays 20000.
  Controller c(Plant(m3(), {}, {}));
  ASSERT_TRUE(c.set_acceleration(kAxisB, 1073740800).ok());
  ASSERT_TRUE(c.jog(kAxisB, 20000).ok());
  ASSERT_TRUE(c.begin(axis_bit(kAxisB)).ok());
  c.advance_samples(4);
  EXPECT_DOUBLE_EQ(c.axis(kAxisB).velocity, 20000);
  const protocol::GalilDataRecord record = c.data_record();
  EXPECT_EQ(record.axes[kAxisB].velocity, 1280000);
  // The encoded bytes carry it at the axis block's velocity offset.
  const auto bytes = protocol::encode_galil_record(record);
  const auto decoded = protocol::decode_galil_record(bytes);
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(decoded.record.axes[kAxisB].velocity, 1280000);
}

}  // namespace
}  // namespace hexapod::sim
