// Walks the device's schema: what `info` lists is what the device serves, attribute by
// attribute and command by command (the front ends derive everything from it).
#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "device_test_support.hpp"

namespace hexapod::dev {
namespace {

using test::SimDevice;

TEST(Schema, EveryAttributeIsReadableAndEveryReadOnlyOneRefusesWrites) {
  SimDevice sim(20.0);
  const auto infos = sim.device->attribute_infos();
  ASSERT_GT(infos.size(), 6u);
  for (const auto& info : infos) {
    auto r = sim.device->read(info.name);
    ASSERT_TRUE(r.ok()) << info.name << ": " << r.error().desc;
    if (info.writable) continue;
    const Json before = r.value().value;
    const Status w = sim.device->write(info.name, before.is_null() ? Json(0) : before);
    ASSERT_FALSE(w.ok()) << info.name << " is declared read-only but took a write";
    EXPECT_EQ(w.error().reason, reason::kReadOnly) << info.name << ": " << w.error().desc;
  }
  EXPECT_EQ(sim.device->state(), DevState::ON);
}

TEST(Schema, EveryWritableAttributeRoundTrips) {
  SimDevice sim(20.0);
  for (const auto& info : sim.device->attribute_infos()) {
    if (!info.writable) continue;
    const AttributeReading before = sim.device->read(info.name).value();
    ASSERT_FALSE(before.w_value.is_null()) << info.name << " is writable but has no set value";
    const Status w = sim.device->write(info.name, before.w_value);
    ASSERT_TRUE(w.ok()) << info.name << ": " << w.error().desc;
    ASSERT_EQ(sim.wait_idle(), DevState::ON) << info.name << ": " << sim.device->status();
    EXPECT_EQ(sim.device->read(info.name).value().w_value, before.w_value) << info.name;
  }
}

TEST(Schema, EveryCommandListedIsAcceptedByName) {
  SimDevice sim(20.0);
  for (const auto& info : sim.device->command_infos()) {
    auto r = sim.device->command(info.name, nullptr);
    if (!r.ok()) {
      EXPECT_NE(r.error().reason, reason::kUnknownCommand) << info.name << ": " << r.error().desc;
    }
    if (sim.device->state() == DevState::MOVING) {
      ASSERT_TRUE(sim.device->command("Abort", nullptr).ok());
      sim.wait_idle();
    }
  }
  auto unknown = sim.device->command("NoSuchCommand", nullptr);
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().reason, reason::kUnknownCommand);
  auto unknown_attribute = sim.device->read("no_such_attribute");
  ASSERT_FALSE(unknown_attribute.ok());
  EXPECT_EQ(unknown_attribute.error().reason, reason::kUnknownAttribute);
  EXPECT_EQ(sim.device->write("no_such_attribute", 1).error().reason, reason::kUnknownAttribute);
}

// (Refused saved values: Properties.* in safety_test.cpp.)
std::string schema_scratch_file(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(HEXAPOD_BINARY_DIR) / "test-scratch" / ("schema_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return (dir / "properties.json").string();
}

// A value of a persisted, writable attribute other than its present one and inside its
// range: the middle of [min, max] for a number, the present array shifted otherwise.
Json another_value(const AttributeInfo& info, const Json& present) {
  if (info.min_value && info.max_value) return (*info.min_value + *info.max_value) / 2;
  Json shifted = present;
  for (auto& item : shifted) item = item.get<double>() + 1.5;
  return shifted;
}

TEST(Schema, EveryPersistedAttributeComesBackAfterARestartAndNothingElseDoes) {
  const std::string file = schema_scratch_file("restart");
  std::map<std::string, Json> written;
  {
    SimDevice sim(20.0, true, {}, file);
    for (const auto& info : sim.device->attribute_infos()) {
      // (json ones, user_limits and positions, have their own tests: frames_test.cpp.)
      if (!info.persisted || !info.writable || info.type == "json") continue;
      const Json present = sim.device->read(info.name).value().w_value;
      const Json value = another_value(info, present);
      ASSERT_NE(value, present) << info.name;
      ASSERT_TRUE(sim.device->write(info.name, value).ok()) << info.name;
      sim.wait_idle();
      written[info.name] = sim.device->read(info.name).value().w_value;
    }
    ASSERT_GE(written.size(), 4u);  // velocity, acceleration, user and object frames at least
    sim.device->shutdown();
  }
  SimDevice again(20.0, true, {}, file);
  for (const auto& [name, value] : written) EXPECT_EQ(again.device->read(name).value().w_value, value) << name;
  // The set point is not among them: a restart starts at the measured pose.
  for (const auto& info : again.device->attribute_infos())
    if (info.name == "position" || info.name == "z") {
      EXPECT_FALSE(info.persisted) << info.name;
    }
}

TEST(Schema, StopsAndMovesAreDeclaredForTheAccessRules) {
  SimDevice sim(20.0);
  for (const auto& info : sim.device->command_infos()) {
    const bool stops = info.name == "Stop" || info.name == "Abort";
    // Record changes what the lock holder records (issue 24 item 18): held back by the lock.
    const bool moves = info.name == "MoveTo" || info.name == "Home" || info.name == "Init" || info.name == "Record";
    const bool looks = info.name == "CheckMove" || info.name == "State" || info.name == "RecordedData";
    EXPECT_TRUE(!stops || info.stops) << info.name;
    EXPECT_TRUE(!moves || info.moves) << info.name;
    EXPECT_TRUE(!looks || !info.moves) << info.name;
  }
}

}  // namespace
}  // namespace hexapod::dev
