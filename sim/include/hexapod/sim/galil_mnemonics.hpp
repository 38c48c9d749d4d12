#pragma once
// The two-letter commands the emulator takes by family, in one constexpr table: which
// handler of GalilEmulator a mnemonic goes to. The commands not listed (MG, TC, AB, CN,
// TM, WH, the program commands...) each have their own handler.
#include <array>
#include <string_view>

namespace hexapod::sim {

enum class GalilCommandFamily {
  axis_setting,  // one value per axis: SP 1000,2000 / SPA=1000 / SP ?
  axis_list,     // a list of axes: BG AB / TP A
  ecam,          // the ECAM commands
  other,         // handled one by one
};

struct GalilMnemonic {
  std::string_view name;
  GalilCommandFamily family;
};

inline constexpr std::array kGalilMnemonics = {
    GalilMnemonic{"SP", GalilCommandFamily::axis_setting}, GalilMnemonic{"AC", GalilCommandFamily::axis_setting},
    GalilMnemonic{"DC", GalilCommandFamily::axis_setting}, GalilMnemonic{"SD", GalilCommandFamily::axis_setting},
    GalilMnemonic{"JG", GalilCommandFamily::axis_setting}, GalilMnemonic{"HV", GalilCommandFamily::axis_setting},
    GalilMnemonic{"KS", GalilCommandFamily::axis_setting}, GalilMnemonic{"YA", GalilCommandFamily::axis_setting},
    GalilMnemonic{"YB", GalilCommandFamily::axis_setting}, GalilMnemonic{"YC", GalilCommandFamily::axis_setting},
    GalilMnemonic{"MT", GalilCommandFamily::axis_setting}, GalilMnemonic{"LD", GalilCommandFamily::axis_setting},
    GalilMnemonic{"OE", GalilCommandFamily::axis_setting}, GalilMnemonic{"ER", GalilCommandFamily::axis_setting},
    GalilMnemonic{"ZA", GalilCommandFamily::axis_setting},
    GalilMnemonic{"PA", GalilCommandFamily::axis_setting}, GalilMnemonic{"PR", GalilCommandFamily::axis_setting},
    GalilMnemonic{"DP", GalilCommandFamily::axis_setting}, GalilMnemonic{"DE", GalilCommandFamily::axis_setting},
    GalilMnemonic{"BG", GalilCommandFamily::axis_list},    GalilMnemonic{"ST", GalilCommandFamily::axis_list},
    GalilMnemonic{"SH", GalilCommandFamily::axis_list},    GalilMnemonic{"MO", GalilCommandFamily::axis_list},
    GalilMnemonic{"HM", GalilCommandFamily::axis_list},    GalilMnemonic{"FI", GalilCommandFamily::axis_list},
    GalilMnemonic{"FE", GalilCommandFamily::axis_list},    GalilMnemonic{"BT", GalilCommandFamily::axis_list},
    GalilMnemonic{"TP", GalilCommandFamily::axis_list},    GalilMnemonic{"TD", GalilCommandFamily::axis_list},
    GalilMnemonic{"TE", GalilCommandFamily::axis_list},    GalilMnemonic{"TV", GalilCommandFamily::axis_list},
    GalilMnemonic{"TS", GalilCommandFamily::axis_list},    GalilMnemonic{"SC", GalilCommandFamily::axis_list},
    GalilMnemonic{"RP", GalilCommandFamily::axis_list},    GalilMnemonic{"EA", GalilCommandFamily::ecam},
    GalilMnemonic{"EM", GalilCommandFamily::ecam},         GalilMnemonic{"EP", GalilCommandFamily::ecam},
    GalilMnemonic{"ET", GalilCommandFamily::ecam},         GalilMnemonic{"EC", GalilCommandFamily::ecam},
    GalilMnemonic{"EB", GalilCommandFamily::ecam},         GalilMnemonic{"EG", GalilCommandFamily::ecam},
    GalilMnemonic{"EQ", GalilCommandFamily::ecam},         GalilMnemonic{"EW", GalilCommandFamily::ecam},
};

// `name` is `mnemonic`, compared as two characters: a lookup runs for every command, and
// string_view's == calls memcmp for each row (measured: 6% of BM_EmulatorReadback).
constexpr bool is_mnemonic(std::string_view name, std::string_view mnemonic) {
  return name.size() == 2 && mnemonic.size() == 2 && name[0] == mnemonic[0] && name[1] == mnemonic[1];
}

constexpr GalilCommandFamily galil_command_family(std::string_view name) {
  for (const GalilMnemonic& mnemonic : kGalilMnemonics) {
    if (is_mnemonic(name, mnemonic.name)) return mnemonic.family;
  }
  return GalilCommandFamily::other;
}

}  // namespace hexapod::sim
