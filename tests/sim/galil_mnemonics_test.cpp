// The emulator's table of two-letter commands by family.
#include <gtest/gtest.h>

#include <set>

#include "hexapod/sim/galil_mnemonics.hpp"

namespace hexapod::sim {
namespace {

// The table is usable at compile time.
static_assert(galil_command_family("SP") == GalilCommandFamily::axis_setting);
static_assert(galil_command_family("BG") == GalilCommandFamily::axis_list);
static_assert(galil_command_family("EW") == GalilCommandFamily::ecam);
static_assert(galil_command_family("MG") == GalilCommandFamily::other);

TEST(GalilMnemonics, EachNameIsListedOnceAsTwoUpperCaseLetters) {
  std::set<std::string_view> names;
  for (const GalilMnemonic& mnemonic : kGalilMnemonics) {
    EXPECT_EQ(mnemonic.name.size(), 2u) << mnemonic.name;
    for (char c : mnemonic.name) EXPECT_TRUE(c >= 'A' && c <= 'Z') << mnemonic.name;
    EXPECT_TRUE(names.insert(mnemonic.name).second) << mnemonic.name << " listed twice";
  }
}

TEST(GalilMnemonics, FamiliesAsTheEmulatorHandlesThem) {
  for (std::string_view name : {"PA", "PR", "DP", "DE", "MT", "ER"})
    EXPECT_EQ(galil_command_family(name), GalilCommandFamily::axis_setting) << name;
  for (std::string_view name : {"ST", "SH", "MO", "TP", "TD", "SC", "RP"})
    EXPECT_EQ(galil_command_family(name), GalilCommandFamily::axis_list) << name;
  for (std::string_view name : {"EA", "EM", "EP", "ET", "EC", "EB", "EG", "EQ"})
    EXPECT_EQ(galil_command_family(name), GalilCommandFamily::ecam) << name;
  for (std::string_view name : {"TC", "AB", "CN", "TM", "WH", "XQ", "sp", ""})
    EXPECT_EQ(galil_command_family(name), GalilCommandFamily::other) << name;
}

}  // namespace
}  // namespace hexapod::sim
