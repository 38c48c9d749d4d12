// The device model's types in Tango's terms (tango_types.hpp).
#include "tango_types.hpp"

#include <fmt/format.h>

#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>

namespace hexapod::tango {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

timeval to_timeval(double t) {
  if (!(t > 0)) t = dev::wall_clock_now();
  timeval tv{};
  tv.tv_sec = static_cast<time_t>(t);
  tv.tv_usec = static_cast<suseconds_t>((t - static_cast<double>(tv.tv_sec)) * 1e6);
  return tv;
}

[[noreturn]] void throw_error(const dev::Error& error, const char* origin) {
  Tango::Except::throw_exception(error.reason.c_str(), error.desc.c_str(), origin);
}

std::string first_desc(const Tango::DevFailed& e) { return e.errors.length() ? e.errors[0].desc.in() : ""; }

std::string all_descs(const Tango::DevFailed& e) {
  std::string desc;
  for (CORBA::ULong i = 0; i < e.errors.length(); ++i)
    desc += (desc.empty() ? "" : "; ") + std::string(e.errors[i].desc.in());
  return desc;
}

Tango::DevState to_tango(dev::DevState s) {
  switch (s) {
    case dev::DevState::ON: return Tango::ON;
    case dev::DevState::OFF: return Tango::OFF;
    case dev::DevState::MOVING: return Tango::MOVING;
    case dev::DevState::STANDBY: return Tango::STANDBY;
    case dev::DevState::FAULT: return Tango::FAULT;
    case dev::DevState::ALARM: return Tango::ALARM;
    case dev::DevState::INIT: return Tango::INIT;
    case dev::DevState::DISABLE: return Tango::DISABLE;
    case dev::DevState::UNKNOWN: return Tango::UNKNOWN;
  }
  return Tango::UNKNOWN;
}

Tango::AttrQuality to_tango(dev::Quality q) {
  switch (q) {
    case dev::Quality::VALID: return Tango::ATTR_VALID;
    case dev::Quality::INVALID: return Tango::ATTR_INVALID;
    case dev::Quality::ALARM: return Tango::ATTR_ALARM;
    case dev::Quality::WARNING: return Tango::ATTR_WARNING;
    case dev::Quality::CHANGING: return Tango::ATTR_CHANGING;
  }
  return Tango::ATTR_INVALID;
}

std::optional<TypeMap> map_type(const std::string& type) {
  TypeMap t;
  std::string base = type;
  if (const auto bracket = type.find('['); bracket != std::string::npos && type.back() == ']') {
    base = type.substr(0, bracket);
    t.size = std::atoi(type.substr(bracket + 1).c_str());
    if (t.size <= 0) return std::nullopt;
  }
  if (base == "double") {
    t.kind = TypeMap::Double;
    t.tango_type = Tango::DEV_DOUBLE;
  } else if (base == "bool") {  // scalar, or a spectrum of N (the axes' `moving`, bool[6])
    t.kind = TypeMap::Bool;
    t.tango_type = Tango::DEV_BOOLEAN;
  } else if (base == "string" || (base == "json" && t.size == 0)) {
    t.json = base == "json";
  } else {
    return std::nullopt;
  }
  return t;
}

bool is_tango_own(const std::string& name) {
  const std::string n = lower(name);
  return n == "state" || n == "status";
}

std::string number_text(double v) { return fmt::format("{}", v); }

bool same(std::optional<double> a, std::optional<double> b) {
  if (!a || !b) return !a && !b;
  return std::abs(*a - *b) <= 1e-12 * (1 + std::abs(*b));
}

}  // namespace hexapod::tango
