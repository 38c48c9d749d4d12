#pragma once
// The device model's types in Tango's terms (docs/tango.md, "What maps to what"): states,
// qualities, the attribute types, times and errors. Pure mappings: no Tango object is
// touched here, no state kept.
#include <sys/time.h>

#include <optional>
#include <string>

#include <tango.h>

#include "hexapod/devices/device.hpp"

namespace hexapod::tango {

std::string lower(std::string s);
// A reading's time (s since the epoch) as Tango's; none (<= 0) is now.
timeval to_timeval(double t);
// The device's error as Tango's DevFailed (reason and description as they are).
[[noreturn]] void throw_error(const dev::Error& error, const char* origin);
// The first description of a DevFailed, or "" (for the log).
std::string first_desc(const Tango::DevFailed& e);
// Every description of a DevFailed, "; " between them.
std::string all_descs(const Tango::DevFailed& e);

Tango::DevState to_tango(dev::DevState s);
Tango::AttrQuality to_tango(dev::Quality q);

// How an AttributeInfo's type maps to Tango: "double" -> DevDouble scalar, "double[N]"
// -> a DevDouble spectrum of N, "bool" -> DevBoolean, "bool[N]" -> a DevBoolean spectrum
// of N, "string" and "json" (JSON text) ->
// DevString, "string[N]" -> a DevString spectrum. "state" is Tango's own State.
struct TypeMap {
  enum Kind { Double, Bool, String } kind = String;
  long tango_type = Tango::DEV_STRING;
  int size = 0;  // 0: scalar, N: spectrum of N
  bool json = false;
  bool scalar_number() const { return kind == Double && size == 0; }
};
// nullopt: the type has no Tango form (the attribute is not served over Tango).
std::optional<TypeMap> map_type(const std::string& type);

// Tango's own State and Status stand for the device's.
bool is_tango_own(const std::string& name);

// A number as Tango's property text ("0.5", "-40").
std::string number_text(double v);
// Two optional ranges or bands the same (both unset, or equal to 1e-12 relative).
bool same(std::optional<double> a, std::optional<double> b);

}  // namespace hexapod::tango
