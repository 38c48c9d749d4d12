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
  EXPECT_TRUE(loaded.value().values.is_object());
  EXPECT_TRUE(loaded.value().values.empty());
  EXPECT_TRUE(loaded.value().from.empty()) << "a missing file is no source: " << loaded.value().from;
}

TEST(PropertyStore, SavesAtomicallyAndKeepsThePreviousVersion) {
  const fs::path file = fresh_dir("roundtrip") / "p.json";
  PropertyStore store(file);
  ASSERT_TRUE(store.save(Json{{"pivot_mm", {1, 2, 3}}}).ok());
  ASSERT_TRUE(store.save(Json{{"pivot_mm", {4, 5, 6}}}).ok());
  EXPECT_EQ(store.load().value().values["pivot_mm"][0], 4);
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
  EXPECT_DOUBLE_EQ(loaded.value().values["velocity_mm_s"].get<double>(), 0.5);
  EXPECT_EQ(loaded.value().from, fs::path(file.string() + ".bak"));
  EXPECT_NE(loaded.value().warning.find("unreadable"), std::string::npos) << loaded.value().warning;
  EXPECT_TRUE(fs::exists(file.string() + ".corrupt"));
}

TEST(PropertyStore, ACorruptFileNeverReplacesTheGoodBackup) {
  const fs::path file = fresh_dir("corrupt_save") / "p.json";
  PropertyStore store(file);
  ASSERT_TRUE(store.save(Json{{"velocity_mm_s", 0.5}}).ok());
  ASSERT_TRUE(store.save(Json{{"velocity_mm_s", 0.7}}).ok());  // .bak holds 0.5
  std::ofstream(file) << "{\"velocity_mm_s\": 0.";          // then FILE is corrupted
  ASSERT_TRUE(store.load().ok());
  ASSERT_TRUE(store.save(Json{{"velocity_mm_s", 0.6}}).ok());
  std::ifstream bak(file.string() + ".bak");
  const Json kept = Json::parse(bak, nullptr, false);
  ASSERT_FALSE(kept.is_discarded()) << "the good backup was overwritten by the corrupt file";
  EXPECT_DOUBLE_EQ(kept["velocity_mm_s"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(store.load().value().values["velocity_mm_s"].get<double>(), 0.6);
}

TEST(PropertyStore, BothUnreadableIsAnErrorNamingTheFiles) {
  const fs::path file = fresh_dir("both_bad") / "p.json";
  std::ofstream(file) << "{";
  std::ofstream(file.string() + ".bak") << "[1]";
  auto loaded = PropertyStore(file).load();
  ASSERT_FALSE(loaded.ok());
  EXPECT_NE(loaded.error().desc.find("p.json.bak"), std::string::npos) << loaded.error().desc;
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
  EXPECT_EQ(store.load().value().values["a"], 1);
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
