#pragma once
// One attribute of the device model as a Tango attribute: the slot that holds its info,
// its value buffers and what was last pushed; the conversions between a reading's JSON
// and Tango's buffers; and the generated Tango::Attr that sends a client's read and
// write to its device's slot (HexapodTangoDevice::read_slot, write_slot).
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <tango.h>

#include "hexapod/devices/device.hpp"
#include "tango_types.hpp"

namespace hexapod::tango {

// A value in the buffers Tango reads it from (after read() returns, or during a push).
struct ValueBuffers {
  double d = 0;
  std::vector<double> dv;
  Tango::DevBoolean b = false;
  // A spectrum of booleans: Tango::DevBoolean is bool, and std::vector<bool> has no data().
  std::unique_ptr<Tango::DevBoolean[]> bv;
  long bv_size = 0;
  std::vector<std::string> sv;      // the strings...
  std::vector<Tango::DevString> sp;  // ...and Tango's pointers into them
};

struct Slot {
  dev::AttributeInfo info;  // as declared; its ranges and bands as last given to Tango (refresh_ranges)
  TypeMap type;
  ValueBuffers read;  // a client's read, under the device's monitor
  ValueBuffers push;  // the event thread's
  dev::Json last_value;  // the last pushed, on the event thread
  dev::Quality last_quality = dev::Quality::VALID;
  bool pushed = false;
  double last_push = 0;  // s since the epoch
};

// The buffers filled with a reading's value; false when the value is null or not of
// the slot's shape (then the reading goes out as ATTR_INVALID).
bool fill(const TypeMap& type, const dev::Json& value, ValueBuffers& out);
// No value goes out with ATTR_INVALID; Tango still wants one set: zeros and "".
void fill_invalid(const TypeMap& type, ValueBuffers& out);
// A reading into the buffers (fill, or fill_invalid when it is not valid or not of
// the slot's shape); its quality in Tango's terms.
Tango::AttrQuality load(const TypeMap& type, const dev::AttributeReading& reading, ValueBuffers& out);
// The buffers as the attribute's value (a read).
void set_value(const TypeMap& type, Tango::Attribute& att, ValueBuffers& in, timeval& t, Tango::AttrQuality q);
// A pushed value worth a new event: beyond abs_change for numbers that have one,
// otherwise any difference.
bool changed(const Slot& slot, const dev::Json& value);

// A client's write value as the device takes it (JSON); a string attribute of JSON
// text that is not JSON is refused (INVALID_VALUE, DevFailed).
dev::Json written_value(const Slot& slot, Tango::WAttribute& att);
// A set point (w_value) as the numbers of a Tango write value; nullopt when the slot
// is not numeric or the value not of its shape.
std::optional<std::vector<double>> write_numbers(const Slot& slot, const dev::Json& w_value);
// Every value finite and within the write value's min_value and max_value.
bool within_write_range(Tango::WAttribute& w, const std::vector<double>& values);

// The Tango attribute of slot `index` of a device, with the info's unit, format,
// ranges, bands and abs_change as its default properties and change events pushed by
// the event thread (Tango does not check the criteria itself).
Tango::Attr* make_attribute(std::size_t index, const dev::AttributeInfo& info, const TypeMap& type);

}  // namespace hexapod::tango
