// One Tango device per device of the registry (tango_device.hpp).
#include "tango_device.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <utility>

namespace hexapod::tango {

using dev::Json;

HexapodTangoDevice::HexapodTangoDevice(Tango::DeviceClass* cl, const std::string& name,
                                       std::shared_ptr<dev::Device> device, Context& context)
    : TANGO_BASE_CLASS(cl, name.c_str(), device->name().c_str()), device_(std::move(device)), context_(context) {
  init_device();
}

HexapodTangoDevice::~HexapodTangoDevice() { context_.events.remove(this); }

void HexapodTangoDevice::init_device() {
  if (slots_.empty()) add_attributes();
  set_state(to_tango(device_->state()));
}

void HexapodTangoDevice::delete_device() {
  // Tango's shutdown path (a signal, Kill): motion stops before the ORB does.
  if (!Tango::Util::instance()->is_svr_shutting_down()) return;
  context_.shut_down();
}

namespace {

void refuse_configuration_without_database() {
  if (!Tango::Util::_UseDb)
    throw_error({dev::reason::kNotAllowed, "attribute configuration cannot be changed on a device server without "
                                           "a Tango database (cppTango 9.3.4 would store it in the database it "
                                           "does not have); ranges and bands are the device's"},
                "HexapodTangoDevice::set_attribute_config");
}

}  // namespace

void HexapodTangoDevice::set_attribute_config(const Tango::AttributeConfigList& c) {
  refuse_configuration_without_database();
  TANGO_BASE_CLASS::set_attribute_config(c);
}
void HexapodTangoDevice::set_attribute_config_3(const Tango::AttributeConfigList_3& c) {
  refuse_configuration_without_database();
  TANGO_BASE_CLASS::set_attribute_config_3(c);
}
void HexapodTangoDevice::set_attribute_config_4(const Tango::AttributeConfigList_3& c, const Tango::ClntIdent& who) {
  refuse_configuration_without_database();
  TANGO_BASE_CLASS::set_attribute_config_4(c, who);
}
void HexapodTangoDevice::set_attribute_config_5(const Tango::AttributeConfigList_5& c, const Tango::ClntIdent& who) {
  refuse_configuration_without_database();
  TANGO_BASE_CLASS::set_attribute_config_5(c, who);
}

Tango::DevState HexapodTangoDevice::dev_state() {
  const dev::DevState state = device_->state();
  // A Sardana motor polls State until ON and then reads its limits: at rest they are
  // those of the pose reached (the device recomputes them as the move ends), not what
  // the event thread last gave Tango before its next round.
  if (state != dev::DevState::MOVING) refresh_ranges();
  const Tango::DevState s = to_tango(state);
  set_state(s);
  return s;
}

Tango::ConstDevString HexapodTangoDevice::dev_status() {
  status_ = device_->status();
  return status_.c_str();
}

void HexapodTangoDevice::read_attr_hardware(std::vector<long>&) {
  if (device_->state() != dev::DevState::MOVING) refresh_ranges();
}

void HexapodTangoDevice::add_attributes() {
  for (const dev::AttributeInfo& info : device_->attribute_infos()) {
    if (is_tango_own(info.name)) continue;
    const auto type = map_type(info.type);
    if (!type) {
      spdlog::warn("{}: attribute {} of type {} has no Tango form: not served over Tango", device_->name(), info.name,
                   info.type);
      continue;
    }
    Tango::Attr* attr = make_attribute(slots_.size(), info, *type);
    Slot slot;
    slot.info = info;
    slot.type = *type;
    slots_.push_back(std::move(slot));
    add_attribute(attr);
  }
  set_change_event("State", true, false);
  set_change_event("Status", true, false);
}

// ---------------------------------------------------------------------------------------
// A client's read and write.

void HexapodTangoDevice::read_slot(std::size_t index, Tango::Attribute& att) {
  Slot& slot = slots_[index];
  auto r = device_->read(slot.info.name);
  if (!r) throw_error(r.error(), "HexapodTangoDevice::read");
  const dev::AttributeReading& reading = r.value();
  timeval t = to_timeval(reading.time);
  const Tango::AttrQuality quality = load(slot.type, reading, slot.read);
  set_value(slot.type, att, slot.read, t, quality);
  if (slot.info.writable && !reading.w_value.is_null()) {
    if (auto* w = dynamic_cast<Tango::WAttribute*>(&att)) set_write_value(slot, *w, reading.w_value);
  }
}

// The set point as Tango's write value. cppTango checks it against min_value and
// max_value (and refuses NaN) and would fail the whole read: a read never fails
// because of a write limit. Outside them the ranges are refreshed (the frames may just
// have changed) and, still outside (a client's own min_value, a set point outside
// the device's range), the write value is left as it was.
void HexapodTangoDevice::set_write_value(const Slot& slot, Tango::WAttribute& w, const Json& w_value) {
  auto wv = write_numbers(slot, w_value);
  if (!wv) return;
  if (!within_write_range(w, *wv)) refresh_ranges();
  if (!within_write_range(w, *wv)) {
    spdlog::debug("{}: set point of {} outside Tango's min_value/max_value: not given as its write value",
                  device_->name(), slot.info.name);
    return;
  }
  try {
    if (slot.type.size == 0) w.set_write_value((*wv)[0]);
    else w.set_write_value(*wv, static_cast<long>(wv->size()));
  } catch (const Tango::DevFailed& e) {
    spdlog::debug("{}: write value of {} not set: {}", device_->name(), slot.info.name, first_desc(e));
  }
}

void HexapodTangoDevice::write_slot(std::size_t index, Tango::WAttribute& att) {
  const Slot& slot = slots_[index];
  if (auto refusal = context_.lock_mirror.refusal(device_->name(), "write " + slot.info.name))
    throw_error(*refusal, "HexapodTangoDevice::write");
  const Json value = written_value(slot, att);
  if (auto written = device_->write(slot.info.name, value); !written)
    throw_error(written.error(), "HexapodTangoDevice::write");
  // A frame, the pivot or the user limits (anything else that moves the ranges) may have
  // changed: a client's get_attribute_config right after the write sees the ranges that
  // hold now. An axis write makes the state MOVING at once (its merge window, SPEC of
  // issue 26): the ranges are the reach from the set point of before, and stay until
  // the move ends (push_events then), so Tango checks a motor group's second axis write
  // against the same ranges as its first.
  if (device_->state() != dev::DevState::MOVING) refresh_ranges();
  context_.events.notify();  // the state changed (MOVING): events go out now
}

// ---------------------------------------------------------------------------------------
// Ranges and bands.

// Tango's min_value/max_value, min_alarm/max_alarm and min_warning/max_warning of the
// scalar numbers, when the device's change (the axes' follow the frames: the user
// frame's, none where an axis has no range of its own). Tango checks writes against
// the range and readings against the bands, so stale ones would refuse good writes
// and flag good readings. Set as a client's set_attribute_config sets them (cppTango
// 9.3.4's single-property setters leave an unset alarm still checked), in memory only:
// a database keeps what Jive stored (it applies at the next start, until the frames
// change), never a frame's ranges that a later start in other frames would load.
// Under the device's monitor.
void HexapodTangoDevice::refresh_ranges() {
  std::vector<dev::AttributeInfo> infos;
  try {
    infos = device_->attribute_infos();
  } catch (const std::exception& e) {
    spdlog::warn("{}: attribute list failed: {}", device_->name(), e.what());
    return;
  }
  for (Slot& slot : slots_) {
    if (!slot.type.scalar_number()) continue;
    const auto info = std::find_if(infos.begin(), infos.end(), [&](const auto& i) { return i.name == slot.info.name; });
    if (info == infos.end()) continue;
    try {
      refresh_range(slot, *info);
    } catch (const Tango::DevFailed& e) {
      spdlog::warn("{}: Tango range of {} not updated: {}", device_->name(), slot.info.name, first_desc(e));
    }
  }
}

// One slot's ranges and bands as `now` has them, given to Tango when they differ from
// what it was last given (slot.info).
void HexapodTangoDevice::refresh_range(Slot& slot, const dev::AttributeInfo& now) {
  dev::AttributeInfo applied = slot.info;  // once Tango has it
  Tango::AttributeConfig_5 conf;
  bool due = false;
  auto put = [&due](CORBA::String_member& field, std::optional<double>& was, std::optional<double> value) {
    if (same(was, value)) return;
    field = CORBA::string_dup(value ? number_text(*value).c_str() : Tango::AlrmValueNotSpec);
    was = value;
    due = true;
  };
  Tango::Attribute& att = get_device_attr()->get_attr_by_name(slot.info.name.c_str());
  att.get_properties(conf);
  if (slot.info.writable) {
    put(conf.min_value, applied.min_value, now.min_value);
    put(conf.max_value, applied.max_value, now.max_value);
  }
  put(conf.att_alarm.min_alarm, applied.min_alarm, now.min_alarm);
  put(conf.att_alarm.max_alarm, applied.max_alarm, now.max_alarm);
  put(conf.att_alarm.min_warning, applied.min_warning, now.min_warning);
  put(conf.att_alarm.max_warning, applied.max_warning, now.max_warning);
  if (!due) return;
  Tango::AutoTangoMonitor conf_guard(&get_att_conf_monitor());
  std::vector<Tango::Attribute::AttPropDb> not_stored;  // what set_upd_properties would store
  std::string name = get_name();
  att.set_properties(conf, name, false, not_stored);
  slot.info = applied;
  push_att_conf_event(&att);
}

// ---------------------------------------------------------------------------------------
// Change events, on the event thread.

void HexapodTangoDevice::push_events(double now) {
  std::vector<Due> due = due_readings(now);
  const dev::DevState state = device_->state();
  const std::string status = device_->status();
  const bool state_due = !state_pushed_ || state != last_state_;
  const bool status_due = !state_pushed_ || status != last_status_;
  // The axes' ranges follow the pose (the reach from the set point, SPEC of issue 26):
  // they change at rest, after a move ends and after a frame, pivot or user-limit
  // change, and the device's update notification says only that something changed. At
  // rest they are compared at once when a number or the state changes (a number's change
  // may be a change of frames: its bands first, as Tango checks the pushed value against
  // them; the state's, the end of a move) and otherwise every kRestRangesPeriod_s (a
  // pivot or user-limit write changes no number), so a Sardana or ophyd client's
  // ATTR_CONF_EVENT follows within that; during a move only every second (they hold still).
  const bool at_rest = state != dev::DevState::MOVING;
  const bool number_due =
      std::any_of(due.begin(), due.end(), [&](const Due& item) { return slots_[item.index].type.scalar_number(); });
  const double since = now - ranges_refreshed_;
  const bool ranges_due = (at_rest && (number_due || state_due || since >= kRestRangesPeriod_s)) || since >= 1.0;
  if (due.empty() && !state_due && !status_due && !ranges_due) return;

  Tango::AutoTangoMonitor guard(this);
  if (ranges_due) {
    refresh_ranges();
    ranges_refreshed_ = now;
  }
  for (Due& item : due) push_reading(slots_[item.index], item.reading, now);
  push_state_and_status(state, status, state_due, status_due);
  state_pushed_ = true;
  last_state_ = state;
  last_status_ = status;
}

// The readings whose period is up and whose value or quality changed since the last push.
std::vector<HexapodTangoDevice::Due> HexapodTangoDevice::due_readings(double now) {
  std::vector<Due> due;
  for (std::size_t i = 0; i < slots_.size(); ++i) {
    const Slot& slot = slots_[i];
    const double period =
        slot.info.abs_change ? context_.options.event_period_s : context_.options.slow_event_period_s;
    if (slot.pushed && now - slot.last_push < period) continue;
    auto r = device_->read(slot.info.name);
    if (!r) continue;
    if (slot.pushed && r.value().quality == slot.last_quality && !changed(slot, r.value().value)) continue;
    due.push_back({i, std::move(r.value())});
  }
  return due;
}

void HexapodTangoDevice::push_reading(Slot& slot, dev::AttributeReading& reading, double now) {
  timeval t = to_timeval(reading.time);
  const Tango::AttrQuality quality = load(slot.type, reading, slot.push);
  try {
    push(slot, slot.push, t, quality);
  } catch (const Tango::DevFailed& e) {
    spdlog::debug("{}: change event of {} not pushed: {}", device_->name(), slot.info.name, first_desc(e));
  }
  slot.last_value = std::move(reading.value);
  slot.last_quality = reading.quality;
  slot.pushed = true;
  slot.last_push = now;
}

void HexapodTangoDevice::push_state_and_status(dev::DevState state, const std::string& status, bool state_due,
                                               bool status_due) {
  try {
    if (state_due) {
      push_state_ = to_tango(state);
      set_state(push_state_);
      push_change_event("State", &push_state_);
    }
    if (status_due) {
      push_status_text_ = status;
      push_status_ = const_cast<char*>(push_status_text_.c_str());
      push_change_event("Status", &push_status_);
    }
  } catch (const Tango::DevFailed& e) {
    spdlog::debug("{}: State/Status event not pushed: {}", device_->name(), first_desc(e));
  }
}

void HexapodTangoDevice::push(const Slot& slot, ValueBuffers& value, timeval& t, Tango::AttrQuality q) {
  switch (slot.type.kind) {
    case TypeMap::Double:
      if (slot.type.size == 0) push_change_event(slot.info.name, &value.d, t, q);
      else push_change_event(slot.info.name, value.dv.data(), t, q, static_cast<long>(value.dv.size()));
      return;
    case TypeMap::Bool:
      if (slot.type.size == 0) push_change_event(slot.info.name, &value.b, t, q);
      else push_change_event(slot.info.name, value.bv.get(), t, q, value.bv_size);
      return;
    case TypeMap::String:
      push_change_event(slot.info.name, value.sp.data(), t, q, static_cast<long>(value.sp.size()));
      return;
  }
}

}  // namespace hexapod::tango
