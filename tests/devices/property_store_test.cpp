#include "hexapod/devices/property_store.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

namespace hexapod::dev {
namespace {

namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(HEXAPOD_BINARY_DIR) / "test-scratch" / ("props_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(PropertyStore, MissingFileIsAnEmptyObject) {
  PropertyStore store(fresh_dir("missing") / "p.json");
  auto loaded = store.load();
  ASSERT_TRUE(loaded.ok());
  EXPECT_TRUE(loaded.value().is_object());
  EXPECT_TRUE(loaded.value().empty());
}

TEST(PropertyStore, SavesAtomicallyAndKeepsThePreviousVersion) {
  const fs::path file = fresh_dir("roundtrip") / "p.json";
  PropertyStore store(file);
  ASSERT_TRUE(store.save(Json{{"pivot_mm", {1, 2, 3}}}).ok());
  ASSERT_TRUE(store.save(Json{{"pivot_mm", {4, 5, 6}}}).ok());
  EXPECT_EQ(store.load().value()["pivot_mm"][0], 4);
  ASSERT_TRUE(fs::exists(file.string() + ".bak"));
  std::ifstream bak(file.string() + ".bak");
  EXPECT_EQ(Json::parse(bak)["pivot_mm"][0], 1);
  EXPECT_FALSE(fs::exists(file.string() + ".tmp"));
}

TEST(PropertyStore, CorruptFileFallsBackToTheBackup) {
  const fs::path file = fresh_dir("corrupt") / "p.json";
  PropertyStore store(file);
  ASSERT_TRUE(store.save(Json{{"velocity_mm_s", 0.5}}).ok());
  ASSERT_TRUE(store.save(Json{{"velocity_mm_s", 0.7}}).ok());
  std::ofstream(file) << "{\"velocity_mm_s\": 0.";  // truncated by a crash or a full disk
  auto loaded = store.load();
  ASSERT_TRUE(loaded.ok());
  EXPECT_DOUBLE_EQ(loaded.value()["velocity_mm_s"].get<double>(), 0.5);
}

TEST(PropertyStore, FailedWriteLeavesTheOldFileAndSaysWhy) {
  const fs::path dir = fresh_dir("failedwrite");
  const fs::path file = dir / "p.json";
  PropertyStore store(file);
  ASSERT_TRUE(store.save(Json{{"a", 1}}).ok());
  // The temporary file cannot be created (a directory stands in its place), as on a
  // full or read-only disk; this holds for root too, unlike permissions.
  fs::create_directories(file.string() + ".tmp");
  const Status s = store.save(Json{{"a", 2}});
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().desc.find("unchanged"), std::string::npos) << s.error().desc;
  EXPECT_EQ(store.load().value()["a"], 1);
}

TEST(PropertyStore, UnwritablePathIsReportedNotThrown) {
  // A regular file where the directory should be: every write fails.
  const fs::path dir = fresh_dir("notadir");
  std::ofstream(dir / "blocker") << "x";
  PropertyStore store(dir / "blocker" / "p.json");
  const Status s = store.save(Json{{"a", 1}});
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().desc.find("p.json"), std::string::npos) << s.error().desc;
}

}  // namespace
}  // namespace hexapod::dev
