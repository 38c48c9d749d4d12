// Lock files that keep a second hexapodd off the first one's state directory and
// controller: the claim, the holder's pid in the refusal, the release.
#include "hexapod/server/instance_lock.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace hexapod::test {
namespace {

using ::testing::StartsWith;

std::filesystem::path fresh_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / fmt::format("hexapodd-lock-test-{}-{}", name, ::getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

TEST(InstanceLock, ASecondClaimIsRefusedNamingTheHolder) {
  const auto dir = fresh_dir("second");
  const auto file = dir / "hexapodd.lock";
  auto first = server::InstanceLock::acquire(file, "state directory var");
  ASSERT_TRUE(first) << first.error().desc;
  std::ifstream pid_file(file);
  std::string pid;
  pid_file >> pid;
  EXPECT_EQ(pid, std::to_string(::getpid()));
  // flock claims belong to an open file: a second open in this process conflicts as another process would.
  const auto second = server::InstanceLock::acquire(file, "state directory var");
  ASSERT_FALSE(second);
  EXPECT_EQ(second.error().reason, dev::reason::kNotAllowed);
  EXPECT_EQ(second.error().desc, fmt::format("state directory var is held by hexapodd pid {} ({})", ::getpid(), file.string()));
  const auto driven = server::InstanceLock::acquire(file, "the Galil controller 127.0.0.1:23", "is driven by");
  ASSERT_FALSE(driven);
  EXPECT_THAT(driven.error().desc, StartsWith(fmt::format("the Galil controller 127.0.0.1:23 is driven by hexapodd pid {}", ::getpid())));
  std::filesystem::remove_all(dir);
}

TEST(InstanceLock, TheClaimEndsWithItsHolder) {
  const auto dir = fresh_dir("release");
  const auto file = dir / "hexapodd.lock";
  {
    auto first = server::InstanceLock::acquire(file, "state directory x");
    ASSERT_TRUE(first);
    auto moved = std::move(first.value());  // the claim moves with the object
    EXPECT_FALSE(server::InstanceLock::acquire(file, "state directory x"));
  }
  // The file stays behind (removing it would race a third claimant); it blocks nobody.
  EXPECT_TRUE(std::filesystem::exists(file));
  EXPECT_TRUE(server::InstanceLock::acquire(file, "state directory x"));
  std::filesystem::remove_all(dir);
}

TEST(InstanceLock, AMissingDirectoryIsNamed) {
  const auto missing = fresh_dir("missing") / "no" / "hexapodd.lock";
  const auto refused = server::InstanceLock::acquire(missing, "state directory no");
  ASSERT_FALSE(refused);
  EXPECT_EQ(refused.error().reason, dev::reason::kInternal);
  EXPECT_THAT(refused.error().desc, StartsWith("state directory no: cannot open the lock file " + missing.string()));
}

TEST(InstanceLock, OneGalilClaimFilePerController) {
  const auto by_address = server::galil_lock_file("127.0.0.1", 5025);
  EXPECT_EQ(by_address, server::host_lock_directory() / "hexapodd-galil-127.0.0.1-5025.lock");
  EXPECT_NE(by_address, server::galil_lock_file("127.0.0.1", 5026));
  // A name is resolved first, so two spellings of one controller are one claim.
  const auto by_name = server::galil_lock_file("localhost", 5025);
  EXPECT_TRUE(by_name == by_address || by_name == server::host_lock_directory() / "hexapodd-galil-__1-5025.lock")
      << by_name;
}

}  // namespace
}  // namespace hexapod::test
