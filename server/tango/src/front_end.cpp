// The Tango front end: a DeviceClass, DeviceImpls, attributes and commands generated
// from the devices' schemas, change events from their update observers, and the JSON
// port's lock mirrored into Tango's and back (docs/tango.md says what each maps to).
#include "hexapod/tango/front_end.hpp"

#include <spdlog/spdlog.h>
#include <arpa/inet.h>
#include <sys/time.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <fmt/format.h>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include <tango.h>
#include <dserverclass.h>

namespace hexapod::tango {

using dev::Json;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

double wall_now() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

timeval to_timeval(double t) {
  if (!(t > 0)) t = wall_now();
  timeval tv{};
  tv.tv_sec = static_cast<time_t>(t);
  tv.tv_usec = static_cast<suseconds_t>((t - static_cast<double>(tv.tv_sec)) * 1e6);
  return tv;
}

[[noreturn]] void throw_error(const dev::Error& error, const char* origin) {
  Tango::Except::throw_exception(error.reason.c_str(), error.desc.c_str(), origin);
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

// How an AttributeInfo's type maps to Tango: "double" -> DevDouble scalar, "double[N]"
// -> a DevDouble spectrum of N, "bool" -> DevBoolean, "string" and "json" (JSON text) ->
// DevString, "string[N]" -> a DevString spectrum. "state" is Tango's own State.
struct TypeMap {
  enum Kind { Double, Bool, String } kind = String;
  long tango_type = Tango::DEV_STRING;
  int size = 0;  // 0: scalar, N: spectrum of N
  bool json = false;
};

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
  } else if (base == "bool" && t.size == 0) {
    t.kind = TypeMap::Bool;
    t.tango_type = Tango::DEV_BOOLEAN;
  } else if (base == "string" || (base == "json" && t.size == 0)) {
    t.json = base == "json";
  } else {
    return std::nullopt;
  }
  return t;
}

// Tango's own State and Status stand for the device's.
bool is_tango_own(const std::string& name) {
  const std::string n = lower(name);
  return n == "state" || n == "status";
}

std::string number_text(double v) { return fmt::format("{}", v); }

// ---------------------------------------------------------------------------------------
// What the class, its devices and the event thread share.
struct Shared {
  Options options;
  const dev::Registry* registry = nullptr;
  server::DeviceLocks* locks = nullptr;
  std::function<void()> on_shutdown;
  std::once_flag shutdown_once;
  std::function<void()> stop_events;  // ends the event thread (before Tango deletes the devices)

  std::mutex push_mutex;  // held by the event thread through a round of pushes; taken before `mutex`
  std::mutex mutex;  // the devices below, the lock mirror
  std::condition_variable wake;
  bool dirty = false;
  bool stopping = false;
  std::vector<class HexapodTangoDevice*> devices;
  struct TangoLock {
    double expires = 0;  // s since the epoch: Tango's lock validity from the last lock or relock
  };
  std::map<std::string, TangoLock> tango_locks;  // by registry device name

  void notify() {
    {
      std::lock_guard lock(mutex);
      dirty = true;
    }
    wake.notify_one();
  }
  std::shared_ptr<dev::Device> find(const std::string& name) const {
    for (const auto& d : registry->devices())
      if (lower(d->name()) == lower(name)) return d;
    return nullptr;
  }
};

Shared* g_shared = nullptr;  // DServer::class_factory has no argument: the one front end of the process

// One attribute of one device: its info, read and push buffers, and what was last pushed.
struct Slot {
  dev::AttributeInfo info;  // as declared; its ranges and bands as last given to Tango (refresh_ranges)
  TypeMap type;
  // read buffers (Tango reads them after read() returns, under the device's monitor)
  double d = 0;
  std::vector<double> dv;
  Tango::DevBoolean b = false;
  std::vector<std::string> sv;
  std::vector<Tango::DevString> sp;
  // push buffers and the last pushed value, on the event thread
  double pd = 0;
  std::vector<double> pdv;
  Tango::DevBoolean pb = false;
  std::vector<std::string> psv;
  std::vector<Tango::DevString> psp;
  Json last_value;
  dev::Quality last_quality = dev::Quality::VALID;
  bool pushed = false;
  double last_push = 0;
};

// Fills the buffers of a slot with a reading's value; false when the value is null or
// not of the slot's shape (then the reading goes out as ATTR_INVALID).
bool fill(const Slot& slot, const Json& value, double& d, std::vector<double>& dv, Tango::DevBoolean& b,
          std::vector<std::string>& sv, std::vector<Tango::DevString>& sp) {
  if (value.is_null()) return false;
  switch (slot.type.kind) {
    case TypeMap::Double:
      if (slot.type.size == 0) {
        if (!value.is_number()) return false;
        d = value.get<double>();
      } else {
        if (!value.is_array()) return false;
        dv.clear();
        for (const auto& v : value) dv.push_back(v.is_number() ? v.get<double>() : std::nan(""));
      }
      return true;
    case TypeMap::Bool:
      if (!value.is_boolean()) return false;
      b = value.get<bool>();
      return true;
    case TypeMap::String:
      sv.clear();
      if (slot.type.size == 0) {
        sv.push_back(slot.type.json || !value.is_string() ? value.dump() : value.get<std::string>());
      } else {
        if (!value.is_array()) return false;
        for (const auto& v : value) sv.push_back(v.is_string() ? v.get<std::string>() : v.dump());
      }
      sp.clear();
      for (auto& s : sv) sp.push_back(const_cast<char*>(s.c_str()));
      return true;
  }
  return false;
}

bool same(std::optional<double> a, std::optional<double> b) {
  if (!a || !b) return !a && !b;
  return std::abs(*a - *b) <= 1e-12 * (1 + std::abs(*b));
}

// ---------------------------------------------------------------------------------------
class HexapodTangoDevice : public TANGO_BASE_CLASS {
 public:
  HexapodTangoDevice(Tango::DeviceClass* cl, const std::string& name, std::shared_ptr<dev::Device> device,
                     Shared& shared)
      : TANGO_BASE_CLASS(cl, name.c_str(), device->name().c_str()), device_(std::move(device)), shared_(shared) {
    init_device();
  }
  ~HexapodTangoDevice() override {
    std::lock_guard busy(shared_.push_mutex);  // not while the event thread pushes
    std::lock_guard lock(shared_.mutex);
    std::erase(shared_.devices, this);
  }

  void init_device() override {
    if (slots_.empty()) add_attributes();
    set_state(to_tango(device_->state()));
  }

  void delete_device() override {
    // Tango's shutdown path (a signal, Kill): motion stops before the ORB does.
    if (!Tango::Util::instance()->is_svr_shutting_down()) return;
    if (shared_.stop_events) shared_.stop_events();
    if (shared_.on_shutdown) std::call_once(shared_.shutdown_once, shared_.on_shutdown);
  }

  // A client's attribute configuration (set_attribute_config): cppTango 9.3.4 stores it
  // in the database even under -nodb, where there is none, and the process dies of a
  // segmentation fault (a PyTango script, a Taurus dialog could stop the daemon mid-move).
  // Refused there, saying why; with a database as usual.
  void set_attribute_config(const Tango::AttributeConfigList& c) override {
    refuse_configuration_without_database();
    TANGO_BASE_CLASS::set_attribute_config(c);
  }
  void set_attribute_config_3(const Tango::AttributeConfigList_3& c) override {
    refuse_configuration_without_database();
    TANGO_BASE_CLASS::set_attribute_config_3(c);
  }
  void set_attribute_config_4(const Tango::AttributeConfigList_3& c, const Tango::ClntIdent& who) override {
    refuse_configuration_without_database();
    TANGO_BASE_CLASS::set_attribute_config_4(c, who);
  }
  void set_attribute_config_5(const Tango::AttributeConfigList_5& c, const Tango::ClntIdent& who) override {
    refuse_configuration_without_database();
    TANGO_BASE_CLASS::set_attribute_config_5(c, who);
  }
  static void refuse_configuration_without_database() {
    if (!Tango::Util::_UseDb)
      throw_error({dev::reason::kNotAllowed, "attribute configuration cannot be changed on a device server without "
                                             "a Tango database (cppTango 9.3.4 would store it in the database it "
                                             "does not have); ranges and bands are the device's"},
                  "HexapodTangoDevice::set_attribute_config");
  }

  Tango::DevState dev_state() override {
    const Tango::DevState s = to_tango(device_->state());
    set_state(s);
    return s;
  }
  Tango::ConstDevString dev_status() override {
    status_ = device_->status();
    return status_.c_str();
  }

  void read_slot(std::size_t index, Tango::Attribute& att) {
    Slot& slot = slots_[index];
    auto r = device_->read(slot.info.name);
    if (!r) throw_error(r.error(), "HexapodTangoDevice::read");
    const dev::AttributeReading& reading = r.value();
    timeval t = to_timeval(reading.time);
    Tango::AttrQuality quality = to_tango(reading.quality);
    if (!fill(slot, reading.value, slot.d, slot.dv, slot.b, slot.sv, slot.sp)) quality = Tango::ATTR_INVALID;
    if (quality == Tango::ATTR_INVALID) {
      // No value goes out with ATTR_INVALID; Tango still wants one set.
      slot.d = 0;
      slot.b = false;
      slot.dv.assign(std::max(1, slot.type.size), 0.0);
      slot.sv.assign(1, "");
      slot.sp.assign(1, const_cast<char*>(slot.sv[0].c_str()));
    }
    set_value(slot, att, slot.d, slot.dv, slot.b, slot.sp, t, quality);
    if (slot.info.writable && !reading.w_value.is_null()) {
      if (auto* w = dynamic_cast<Tango::WAttribute*>(&att)) set_write_value(slot, *w, reading.w_value);
    }
  }

  // The set point as Tango's write value. cppTango checks it against min_value and
  // max_value (and refuses NaN) and would fail the whole read: a read never fails
  // because of a write limit. Outside them the ranges are refreshed (the frames may just
  // have changed) and, still outside (a client's own min_value, a set point outside
  // the device's range), the write value is left as it was.
  void set_write_value(const Slot& slot, Tango::WAttribute& w, const Json& w_value) {
    if (slot.type.kind != TypeMap::Double) return;
    std::vector<double> wv;
    if (slot.type.size == 0 && w_value.is_number()) {
      wv.push_back(w_value.get<double>());
    } else if (slot.type.size > 0 && w_value.is_array()) {
      for (const auto& v : w_value) {
        if (!v.is_number()) return;
        wv.push_back(v.get<double>());
      }
    } else {
      return;
    }
    if (!within_write_range(w, wv)) refresh_ranges();
    if (!within_write_range(w, wv)) {
      spdlog::debug("{}: set point of {} outside Tango's min_value/max_value: not given as its write value",
                    device_->name(), slot.info.name);
      return;
    }
    try {
      if (slot.type.size == 0) w.set_write_value(wv[0]);
      else w.set_write_value(wv, static_cast<long>(wv.size()));
    } catch (const Tango::DevFailed& e) {
      spdlog::debug("{}: write value of {} not set: {}", device_->name(), slot.info.name,
                    e.errors.length() ? e.errors[0].desc.in() : "");
    }
  }

  static bool within_write_range(Tango::WAttribute& w, const std::vector<double>& values) {
    double min = 0, max = 0;
    const bool has_min = w.is_min_value(), has_max = w.is_max_value();
    if (has_min) w.get_min_value(min);
    if (has_max) w.get_max_value(max);
    for (double v : values)
      if (!std::isfinite(v) || (has_min && v < min) || (has_max && v > max)) return false;
    return true;
  }

  // Once per read request, at rest (frames change only then): Tango's ranges and bands
  // as the device has them now.
  void read_attr_hardware(std::vector<long>&) override {
    if (device_->state() != dev::DevState::MOVING) refresh_ranges();
  }

  // Tango's min_value/max_value, min_alarm/max_alarm and min_warning/max_warning of the
  // scalar numbers, when the device's change (the axes' follow the frames: the user
  // frame's, none where an axis has no range of its own). Tango checks writes against
  // the range and readings against the bands, so stale ones would refuse good writes
  // and flag good readings. Set as a client's set_attribute_config sets them (cppTango
  // 9.3.4's single-property setters leave an unset alarm still checked), in memory only:
  // a database keeps what Jive stored (it applies at the next start, until the frames
  // change), never a frame's ranges that a later start in other frames would load.
  // Under the device's monitor.
  void refresh_ranges() {
    std::vector<dev::AttributeInfo> infos;
    try {
      infos = device_->attribute_infos();
    } catch (const std::exception& e) {
      spdlog::warn("{}: attribute list failed: {}", device_->name(), e.what());
      return;
    }
    for (Slot& slot : slots_) {
      if (slot.type.kind != TypeMap::Double || slot.type.size != 0) continue;
      const auto info = std::find_if(infos.begin(), infos.end(), [&](const auto& i) { return i.name == slot.info.name; });
      if (info == infos.end()) continue;
      dev::AttributeInfo applied = slot.info;  // once Tango has it
      Tango::AttributeConfig_5 conf;
      bool due = false;
      auto put = [&due](CORBA::String_member& field, std::optional<double>& was, std::optional<double> now) {
        if (same(was, now)) return;
        field = CORBA::string_dup(now ? number_text(*now).c_str() : Tango::AlrmValueNotSpec);
        was = now;
        due = true;
      };
      try {
        Tango::Attribute& att = get_device_attr()->get_attr_by_name(slot.info.name.c_str());
        att.get_properties(conf);
        if (slot.info.writable) {
          put(conf.min_value, applied.min_value, info->min_value);
          put(conf.max_value, applied.max_value, info->max_value);
        }
        put(conf.att_alarm.min_alarm, applied.min_alarm, info->min_alarm);
        put(conf.att_alarm.max_alarm, applied.max_alarm, info->max_alarm);
        put(conf.att_alarm.min_warning, applied.min_warning, info->min_warning);
        put(conf.att_alarm.max_warning, applied.max_warning, info->max_warning);
        if (!due) continue;
        Tango::AutoTangoMonitor conf_guard(&get_att_conf_monitor());
        std::vector<Tango::Attribute::AttPropDb> not_stored;  // what set_upd_properties would store
        std::string name = get_name();
        att.set_properties(conf, name, false, not_stored);
        slot.info = applied;
        push_att_conf_event(&att);
      } catch (const Tango::DevFailed& e) {
        spdlog::warn("{}: Tango range of {} not updated: {}", device_->name(), slot.info.name,
                     e.errors.length() ? e.errors[0].desc.in() : "");
      }
    }
  }

  void write_slot(std::size_t index, Tango::WAttribute& att) {
    const Slot& slot = slots_[index];
    if (auto refusal = shared_.locks->refusal(device_->name(), kTangoSession, "write " + slot.info.name))
      throw_error(*refusal, "HexapodTangoDevice::write");
    Json value;
    switch (slot.type.kind) {
      case TypeMap::Double:
        if (slot.type.size == 0) {
          Tango::DevDouble v = 0;
          att.get_write_value(v);
          value = v;
        } else {
          const Tango::DevDouble* p = nullptr;
          att.get_write_value(p);
          value = Json::array();
          for (long i = 0; p && i < att.get_write_value_length(); ++i) value.push_back(p[i]);
        }
        break;
      case TypeMap::Bool: {
        Tango::DevBoolean v = false;
        att.get_write_value(v);
        value = static_cast<bool>(v);
        break;
      }
      case TypeMap::String: {
        Tango::DevString v = nullptr;
        att.get_write_value(v);
        const std::string text = v ? v : "";
        if (slot.type.json) {
          value = Json::parse(text, nullptr, false);
          if (value.is_discarded())
            throw_error({dev::reason::kInvalidValue, slot.info.name + " takes JSON text, got " + text},
                        "HexapodTangoDevice::write");
        } else {
          value = text;
        }
        break;
      }
    }
    if (auto written = device_->write(slot.info.name, value); !written)
      throw_error(written.error(), "HexapodTangoDevice::write");
    // A frame (or anything else that moves the ranges) may have changed: a client's
    // get_attribute_config right after the write sees the ranges that hold now.
    if (device_->state() != dev::DevState::MOVING) refresh_ranges();
    shared_.notify();  // the state changed (MOVING): events go out now
  }

  // On the event thread: every attribute whose value or quality changed (beyond its
  // abs_change, at most once per slow_event_period_s for those without one), and State
  // and Status when they changed.
  void push_events(double now) {
    struct Due {
      std::size_t index;
      dev::AttributeReading reading;
    };
    std::vector<Due> due;
    for (std::size_t i = 0; i < slots_.size(); ++i) {
      Slot& slot = slots_[i];
      const double period = slot.info.abs_change ? shared_.options.event_period_s : shared_.options.slow_event_period_s;
      if (slot.pushed && now - slot.last_push < period) continue;
      auto r = device_->read(slot.info.name);
      if (!r) continue;
      if (slot.pushed && r.value().quality == slot.last_quality && !changed(slot, r.value().value)) continue;
      due.push_back({i, std::move(r.value())});
    }
    const dev::DevState state = device_->state();
    const std::string status = device_->status();
    const bool state_due = !state_pushed_ || state != last_state_;
    const bool status_due = !state_pushed_ || status != last_status_;
    if (due.empty() && !state_due && !status_due) return;

    Tango::AutoTangoMonitor guard(this);
    // At rest a number's change may be a change of frames: its bands first (Tango checks
    // the pushed value against them), and every second whatever happens.
    const bool number_due = std::any_of(due.begin(), due.end(), [&](const Due& item) {
      return slots_[item.index].type.kind == TypeMap::Double && slots_[item.index].type.size == 0;
    });
    if ((number_due && state != dev::DevState::MOVING) || now - ranges_refreshed_ >= 1.0) {
      refresh_ranges();
      ranges_refreshed_ = now;
    }
    for (Due& item : due) {
      Slot& slot = slots_[item.index];
      timeval t = to_timeval(item.reading.time);
      Tango::AttrQuality quality = to_tango(item.reading.quality);
      if (!fill(slot, item.reading.value, slot.pd, slot.pdv, slot.pb, slot.psv, slot.psp)) quality = Tango::ATTR_INVALID;
      try {
        push(slot, slot.pd, slot.pdv, slot.pb, slot.psp, t, quality);
      } catch (const Tango::DevFailed& e) {
        spdlog::debug("{}: change event of {} not pushed: {}", device_->name(), slot.info.name,
                      e.errors.length() ? e.errors[0].desc.in() : "");
      }
      slot.last_value = std::move(item.reading.value);
      slot.last_quality = item.reading.quality;
      slot.pushed = true;
      slot.last_push = now;
    }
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
      spdlog::debug("{}: State/Status event not pushed: {}", device_->name(),
                    e.errors.length() ? e.errors[0].desc.in() : "");
    }
    state_pushed_ = true;
    last_state_ = state;
    last_status_ = status;
  }

  const std::shared_ptr<dev::Device>& device() const { return device_; }

 private:
  void add_attributes();

  static bool changed(const Slot& slot, const Json& value) {
    if (slot.info.abs_change && value.is_number() && slot.last_value.is_number())
      return std::abs(value.get<double>() - slot.last_value.get<double>()) >= *slot.info.abs_change;
    return value != slot.last_value;
  }

  void set_value(const Slot& slot, Tango::Attribute& att, double& d, std::vector<double>& dv, Tango::DevBoolean& b,
                 std::vector<Tango::DevString>& sp, timeval& t, Tango::AttrQuality q) {
    switch (slot.type.kind) {
      case TypeMap::Double:
        if (slot.type.size == 0) att.set_value_date_quality(&d, t, q);
        else att.set_value_date_quality(dv.data(), t, q, static_cast<long>(dv.size()));
        return;
      case TypeMap::Bool: att.set_value_date_quality(&b, t, q); return;
      case TypeMap::String: att.set_value_date_quality(sp.data(), t, q, static_cast<long>(sp.size())); return;
    }
  }

  void push(const Slot& slot, double& d, std::vector<double>& dv, Tango::DevBoolean& b,
            std::vector<Tango::DevString>& sp, timeval& t, Tango::AttrQuality q) {
    if (q == Tango::ATTR_INVALID) {
      d = 0;
      b = false;
      dv.assign(std::max(1, slot.type.size), 0.0);
      const_cast<Slot&>(slot).psv.assign(1, "");
      sp.assign(1, const_cast<char*>(slot.psv[0].c_str()));
    }
    switch (slot.type.kind) {
      case TypeMap::Double:
        if (slot.type.size == 0) push_change_event(slot.info.name, &d, t, q);
        else push_change_event(slot.info.name, dv.data(), t, q, static_cast<long>(dv.size()));
        return;
      case TypeMap::Bool: push_change_event(slot.info.name, &b, t, q); return;
      case TypeMap::String: push_change_event(slot.info.name, sp.data(), t, q, static_cast<long>(sp.size())); return;
    }
  }

  std::shared_ptr<dev::Device> device_;
  Shared& shared_;
  std::vector<Slot> slots_;  // fixed once init_device has run: the attributes keep their index
  std::string status_;
  Tango::DevState push_state_ = Tango::UNKNOWN;
  std::string push_status_text_;
  Tango::DevString push_status_ = nullptr;
  bool state_pushed_ = false;
  double ranges_refreshed_ = 0;  // s since the epoch: the event thread's last refresh_ranges
  dev::DevState last_state_ = dev::DevState::UNKNOWN;
  std::string last_status_;
};

// A generated attribute: its slot in the device (dynamic attributes: each device its own
// ranges and limits).
template <class Base>
class SchemaAttr : public Base {
 public:
  template <class... Args>
  SchemaAttr(std::size_t index, Args&&... args) : Base(std::forward<Args>(args)...), index_(index) {}
  void read(Tango::DeviceImpl* d, Tango::Attribute& att) override {
    static_cast<HexapodTangoDevice*>(d)->read_slot(index_, att);
  }
  void write(Tango::DeviceImpl* d, Tango::WAttribute& att) override {
    static_cast<HexapodTangoDevice*>(d)->write_slot(index_, att);
  }
  bool is_allowed(Tango::DeviceImpl*, Tango::AttReqType) override { return true; }

 private:
  std::size_t index_;
};

void HexapodTangoDevice::add_attributes() {
  for (const dev::AttributeInfo& info : device_->attribute_infos()) {
    if (is_tango_own(info.name)) continue;
    const auto type = map_type(info.type);
    if (!type) {
      spdlog::warn("{}: attribute {} of type {} has no Tango form: not served over Tango", device_->name(), info.name,
                   info.type);
      continue;
    }
    Slot slot;
    slot.info = info;
    slot.type = *type;
    const std::size_t index = slots_.size();
    const Tango::AttrWriteType rw = info.writable ? Tango::READ_WRITE : Tango::READ;
    Tango::Attr* attr = nullptr;
    if (type->size == 0)
      attr = new SchemaAttr<Tango::Attr>(index, info.name.c_str(), type->tango_type, rw);
    else
      attr = new SchemaAttr<Tango::SpectrumAttr>(index, info.name.c_str(), type->tango_type, rw, type->size);
    Tango::UserDefaultAttrProp prop;
    prop.set_label(info.name.c_str());
    prop.set_description(info.description.c_str());
    if (!info.unit.empty()) prop.set_unit(info.unit.c_str());
    if (!info.format.empty() && type->kind == TypeMap::Double) prop.set_format(info.format.c_str());
    if (type->kind == TypeMap::Double) {
      std::vector<std::string> texts;  // UserDefaultAttrProp copies the strings
      if (info.min_value && info.writable) prop.set_min_value(number_text(*info.min_value).c_str());
      if (info.max_value && info.writable) prop.set_max_value(number_text(*info.max_value).c_str());
      if (info.min_alarm) prop.set_min_alarm(number_text(*info.min_alarm).c_str());
      if (info.max_alarm) prop.set_max_alarm(number_text(*info.max_alarm).c_str());
      if (info.min_warning) prop.set_min_warning(number_text(*info.min_warning).c_str());
      if (info.max_warning) prop.set_max_warning(number_text(*info.max_warning).c_str());
      if (info.abs_change) prop.set_event_abs_change(number_text(*info.abs_change).c_str());
    }
    attr->set_default_properties(prop);
    // Pushed by the event thread (push_events); Tango does not check the criteria itself.
    attr->set_change_event(true, false);
    slots_.push_back(std::move(slot));
    add_attribute(attr);
  }
  set_change_event("State", true, false);
  set_change_event("Status", true, false);
}

// ---------------------------------------------------------------------------------------
// A generated command: DevVarDoubleArray of six for {axis: value}, DevVarDoubleArray for
// doubles, DevString (JSON) for an object; a DevString for text and objects (JSON),
// DevVarStringArray of reasons for CheckMove-like commands.
class SchemaCommand : public Tango::Command {
 public:
  SchemaCommand(const dev::CommandInfo& info, Shared& shared)
      : Tango::Command(info.name.c_str(), in_type(info), out_type(info), in_desc(info).c_str(), out_desc(info).c_str(),
                       Tango::OPERATOR),
        info_(info),
        shared_(shared) {}

  bool is_allowed(Tango::DeviceImpl*, const CORBA::Any&) override { return true; }

  CORBA::Any* execute(Tango::DeviceImpl* d, const CORBA::Any& in) override {
    auto& tango_device = *static_cast<HexapodTangoDevice*>(d);
    const auto& device = tango_device.device();
    Json argument;
    switch (info_.arg) {
      case dev::ArgType::Void: break;
      case dev::ArgType::AxisValues:
      case dev::ArgType::Doubles: {
        const Tango::DevVarDoubleArray* values = nullptr;
        extract(in, values);
        const std::size_t expected = info_.arg == dev::ArgType::AxisValues ? 6 : static_cast<std::size_t>(info_.arg_count);
        if (expected > 0 && values->length() != expected)
          throw_error({dev::reason::kInvalidValue,
                       fmt::format("{} takes {} numbers{}, got {}", info_.name, expected,
                                   info_.arg == dev::ArgType::AxisValues ? " (x, y, z mm, theta, phi, psi deg)" : "",
                                   values->length())},
                      "SchemaCommand::execute");
        argument = Json::array();
        for (CORBA::ULong i = 0; i < values->length(); ++i) argument.push_back((*values)[i]);
        break;
      }
      case dev::ArgType::Object:
      case dev::ArgType::NameAndAxisValues: {
        // JSON text; empty is no argument, and text that is not JSON is a string ("p1" or p1).
        const char* text = nullptr;
        extract(in, text);
        const std::string given = text ? text : "";
        if (!given.empty()) {
          argument = Json::parse(given, nullptr, false);
          if (argument.is_discarded()) argument = given;
        }
        break;
      }
    }
    // A JSON client's lock holds back what moves; Stop and Abort pass, questions too.
    if (info_.moves && !info_.stops)
      if (auto refusal = shared_.locks->refusal(device->name(), kTangoSession, "command " + info_.name))
        throw_error(*refusal, "SchemaCommand::execute");
    auto result = device->command(info_.name, argument);
    if (!result) throw_error(result.error(), "SchemaCommand::execute");
    shared_.notify();
    const Json& value = result.value();
    switch (info_.result) {
      case dev::ResultType::Text:
        return insert(static_cast<const char*>(value.is_string() ? value.get_ref<const std::string&>().c_str()
                                                                 : value.dump().c_str()));
      case dev::ResultType::Object: return insert(static_cast<const char*>(value.dump().c_str()));
      case dev::ResultType::Reasons: {
        auto* reasons = new Tango::DevVarStringArray();
        const Json list = value.contains("reasons") && value["reasons"].is_array() ? value["reasons"] : Json::array();
        reasons->length(static_cast<CORBA::ULong>(list.size()));
        for (std::size_t i = 0; i < list.size(); ++i)
          (*reasons)[static_cast<CORBA::ULong>(i)] =
              CORBA::string_dup(list[i].is_string() ? list[i].get_ref<const std::string&>().c_str() : list[i].dump().c_str());
        return insert(reasons);
      }
    }
    return insert();
  }

 private:
  static Tango::CmdArgType in_type(const dev::CommandInfo& info) {
    switch (info.arg) {
      case dev::ArgType::Void: return Tango::DEV_VOID;
      case dev::ArgType::AxisValues:
      case dev::ArgType::Doubles: return Tango::DEVVAR_DOUBLEARRAY;
      case dev::ArgType::Object:
      case dev::ArgType::NameAndAxisValues: return Tango::DEV_STRING;
    }
    return Tango::DEV_VOID;
  }
  static Tango::CmdArgType out_type(const dev::CommandInfo& info) {
    return info.result == dev::ResultType::Reasons ? Tango::DEVVAR_STRINGARRAY : Tango::DEV_STRING;
  }
  static std::string out_desc(const dev::CommandInfo& info) {
    switch (info.result) {
      case dev::ResultType::Text: return "text";
      case dev::ResultType::Object: return "JSON " + info.out_type;
      case dev::ResultType::Reasons: return "why not, one reason each (empty: reachable)";
    }
    return info.out_type;
  }
  static std::string in_desc(const dev::CommandInfo& info) {
    if (info.arg == dev::ArgType::AxisValues) return "x, y, z (mm), theta, phi, psi (deg)";
    if (info.arg == dev::ArgType::Object || info.arg == dev::ArgType::NameAndAxisValues) return "JSON " + info.in_type + " (text that is not JSON: a string)";
    return info.in_type;
  }

  dev::CommandInfo info_;
  Shared& shared_;
};

// The admin device's LockDevice, UnLockDevice and ReLockDevices, wrapped: a Tango lock
// is refused while a JSON client holds the device, and a Tango lock holds the JSON port's.
class LockCommand : public Tango::Command {
 public:
  enum class Kind { Lock, Unlock, Relock };
  LockCommand(Tango::Command* original, Kind kind, Shared& shared)
      : Tango::Command(original->get_name().c_str(), original->get_in_type(), original->get_out_type(),
                       original->get_in_type_desc().c_str(), original->get_out_type_desc().c_str(),
                       original->get_disp_level()),
        original_(original),
        kind_(kind),
        shared_(shared) {}
  ~LockCommand() override { delete original_; }

  bool is_allowed(Tango::DeviceImpl* d, const CORBA::Any& in) override { return original_->is_allowed(d, in); }

  CORBA::Any* execute(Tango::DeviceImpl* d, const CORBA::Any& in) override {
    std::vector<std::string> names;
    if (kind_ == Kind::Relock) {
      const Tango::DevVarStringArray* list = nullptr;
      extract(in, list);
      for (CORBA::ULong i = 0; i < list->length(); ++i) names.emplace_back((*list)[i].in());
    } else {
      const Tango::DevVarLongStringArray* list = nullptr;
      extract(in, list);
      for (CORBA::ULong i = 0; i < list->svalue.length(); ++i) names.emplace_back(list->svalue[i].in());
    }
    if (kind_ == Kind::Lock) {
      for (const auto& name : names) {
        const auto device = shared_.find(name);
        if (!device) continue;
        if (auto holder = shared_.locks->holder(device->name()); holder && holder->session != kTangoSession)
          throw_error({dev::reason::kLocked, fmt::format("{} is locked by {} on the JSON port: ask them to unlock it, "
                                                         "or wait until they disconnect",
                                                         device->name(), holder->describe())},
                      "LockDevice");
      }
    }
    CORBA::Any* out = original_->execute(d, in);
    for (const auto& name : names) sync(name);
    return out;
  }

 private:
  // Mirrors Tango's lock of `name` (just changed, on this thread) into the JSON port's.
  void sync(const std::string& name) {
    const auto device = shared_.find(name);
    if (!device) return;
    Tango::DeviceImpl* impl = nullptr;
    try {
      impl = Tango::Util::instance()->get_device_by_name(device->name());
    } catch (const Tango::DevFailed&) {
      return;
    }
    std::lock_guard lock(shared_.mutex);
    if (impl->is_device_locked() && impl->valid_lock()) {
      std::string who = "a Tango client";
      if (const Tango::client_addr* locker = impl->get_locker())
        who = fmt::format("a Tango client (pid {}) at {}", static_cast<long>(locker->client_pid), locker->client_ip);
      (void)shared_.locks->lock(device->name(), server::LockHolder{kTangoSession, who, wall_now()});
      shared_.tango_locks[device->name()].expires = wall_now() + impl->get_lock_validity();
    } else if (shared_.tango_locks.erase(device->name()) > 0) {
      (void)shared_.locks->unlock(device->name(), kTangoSession);
    }
  }

  Tango::Command* original_;
  Kind kind_;
  Shared& shared_;
};

// The admin device's ZmqEventSubscriptionChange, wrapped, for a server without a database.
// A client (cppTango 9.3 and later, so PyTango and Taurus) subscribes to the server's
// heartbeat under the channel name this command returns, fqdn prefix + admin device name
// ("tango://host:port/dserver/hexapodd/nodb"), and takes the channel for dead when no
// heartbeat comes for 10 s. cppTango 9.3.4 publishes the heartbeat of a database-less
// server as ".../dserver/hexapodd/nodb#dbase=no.heartbeat" (ZmqEventSupplier) but returns
// the channel name without "#dbase=no": the client's ZMQ filter never matches, and 12 s
// after a subscription it reports API_EventTimeout and its events stop. The channel name
// returned here is the one the heartbeat is published under.
class EventSubscriptionCommand : public Tango::Command {
 public:
  explicit EventSubscriptionCommand(Tango::Command* original)
      : Tango::Command(original->get_name().c_str(), original->get_in_type(), original->get_out_type(),
                       original->get_in_type_desc().c_str(), original->get_out_type_desc().c_str(),
                       original->get_disp_level()),
        original_(original) {}
  ~EventSubscriptionCommand() override { delete original_; }

  bool is_allowed(Tango::DeviceImpl* d, const CORBA::Any& in) override { return original_->is_allowed(d, in); }

  CORBA::Any* execute(Tango::DeviceImpl* d, const CORBA::Any& in) override {
    CORBA::Any* out = original_->execute(d, in);
    const Tango::DevVarStringArray* request = nullptr;
    const Tango::DevVarLongStringArray* reply = nullptr;
    // A subscription: {device, attribute, "subscribe", event, ...} -> {[lib version, ...],
    // [endpoints ..., event topic, channel name]} (the last two since 9.3).
    if (!(in >>= request) || request->length() < 4 || lower((*request)[2].in()) != "subscribe") return out;
    if (!(*out >>= reply) || reply->lvalue.length() == 0 || reply->lvalue[0] < 930 || reply->svalue.length() < 2)
      return out;
    const std::string channel = reply->svalue[reply->svalue.length() - 1].in();
    if (channel.find('#') != std::string::npos) return out;
    auto* patched = new Tango::DevVarLongStringArray(*reply);
    patched->svalue[patched->svalue.length() - 1] = Tango::string_dup((channel + MODIFIER_DBASE_NO).c_str());
    delete out;
    return insert(patched);
  }

 private:
  Tango::Command* original_;
};

// ---------------------------------------------------------------------------------------
class HexapodTangoClass : public Tango::DeviceClass {
 public:
  HexapodTangoClass(std::string& name, Shared& shared) : Tango::DeviceClass(name), shared_(shared) {
    set_type(name.c_str());
  }

  void command_factory() override {
    const auto& devices = shared_.registry->devices();
    if (devices.empty()) return;
    for (const dev::CommandInfo& info : devices.front()->command_infos()) {
      if (is_tango_own(info.name)) continue;  // State and Status: Tango's own
      auto* command = new SchemaCommand(info, shared_);
      // Init is the device's Init, in place of Tango's (delete_device + init_device).
      const auto same = std::find_if(command_list.begin(), command_list.end(),
                                     [&](Tango::Command* c) { return c->get_lower_name() == lower(info.name); });
      if (same != command_list.end()) {
        delete *same;
        *same = command;
      } else {
        command_list.push_back(command);
      }
    }
  }

  void device_factory(const Tango::DevVarStringArray* names) override {
    std::vector<std::string> served;
    for (CORBA::ULong i = 0; i < names->length(); ++i) {
      const std::string name = (*names)[i].in();
      auto device = shared_.find(name);
      if (!device) {
        spdlog::error("tango: {} is registered for class {} but the daemon has no such device: not served", name,
                      get_name());
        continue;
      }
      auto* impl = new HexapodTangoDevice(this, name, device, shared_);
      device_list.push_back(impl);
      if (Tango::Util::_UseDb && !Tango::Util::_FileDb) export_device(impl);
      else export_device(impl, impl->get_name().c_str());
      {
        std::lock_guard lock(shared_.mutex);
        shared_.devices.push_back(impl);
      }
      served.push_back(lower(device->name()));
    }
    for (const auto& d : shared_.registry->devices())
      if (std::find(served.begin(), served.end(), lower(d->name())) == served.end())
        spdlog::warn("tango: {} is not served over Tango: register it (tango_admin --add-server hexapodd/{} {} {})",
                     d->name(), shared_.options.instance, get_name(), d->name());
  }

 private:
  Shared& shared_;
};

}  // namespace hexapod::tango

// The class factory every Tango server defines: the one class, generated.
void Tango::DServer::class_factory() {
  std::string name = hexapod::tango::g_shared->options.class_name;
  add_class(new hexapod::tango::HexapodTangoClass(name, *hexapod::tango::g_shared));
}

namespace hexapod::tango {

void block_signals() {
  sigset_t set;
  sigemptyset(&set);
  for (int s : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) sigaddset(&set, s);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

struct FrontEnd::Impl {
  Shared shared;
  std::thread events;
  std::mutex join_mutex;
  int port = 0;

  // Pushes change events when a device says it has new readings (at most the estimate
  // rate), and every 100 ms otherwise: for devices without observers, and Tango locks
  // that expired without an unlock (a client that died).
  void event_loop() {
    omni_thread::ensure_self self;
    while (true) {
      double now = 0;
      {
        std::unique_lock lock(shared.mutex);
        shared.wake.wait_for(lock, std::chrono::milliseconds(100), [&] { return shared.dirty || shared.stopping; });
        if (shared.stopping) break;
        shared.dirty = false;
        now = wall_now();
        for (auto it = shared.tango_locks.begin(); it != shared.tango_locks.end();) {
          if (now > it->second.expires) {
            (void)shared.locks->unlock(it->first, kTangoSession);
            it = shared.tango_locks.erase(it);
          } else {
            ++it;
          }
        }
      }
      // A device being deleted (Tango's shutdown, DevRestart) waits for this round to end.
      std::lock_guard busy(shared.push_mutex);
      std::vector<HexapodTangoDevice*> devices;
      {
        std::lock_guard lock(shared.mutex);
        devices = shared.devices;
      }
      for (HexapodTangoDevice* d : devices) {
        try {
          d->push_events(now);
        } catch (const Tango::DevFailed& e) {
          spdlog::debug("tango: events of {}: {}", d->device()->name(), e.errors.length() ? e.errors[0].desc.in() : "");
        }
      }
    }
  }

  void stop_events() {
    {
      std::lock_guard lock(shared.mutex);
      shared.stopping = true;
    }
    shared.wake.notify_all();
    std::lock_guard join(join_mutex);
    if (events.joinable() && events.get_id() != std::this_thread::get_id()) events.join();
  }
};

namespace {

// Tango::Util::init's arguments: Tango keeps argv, so they live as long as the process.
struct UtilArguments {
  std::vector<std::string> args;
  std::vector<char*> argv;
  bool initialised = false;
};
UtilArguments& util_arguments() {
  static UtilArguments a;
  return a;
}

dev::Error tango_refused(const std::string& desc) {
  return dev::Error{dev::reason::kInternal, "Tango refused to start: " + desc};
}

}  // namespace

dev::Status FrontEnd::init(const Options& options, const std::vector<std::string>& device_names) {
  UtilArguments& a = util_arguments();
  if (a.initialised) return dev::ok_status();
  in_addr probe{};
  if (inet_pton(AF_INET, options.address.c_str(), &probe) != 1)
    return dev::Error{dev::reason::kInvalidValue,
                      "tango address '" + options.address +
                          "' must be an IPv4 literal (a host name can hang omniORB's start; ZMQ binds to it)"};
  std::string names;
  for (const auto& d : device_names) names += (names.empty() ? "" : ",") + d;
  a.args = {"hexapodd", options.nodb() ? "nodb" : options.instance};
  if (options.nodb()) {
    a.args.insert(a.args.end(), {"-nodb", "-dlist", names});
  }
  a.args.insert(a.args.end(), {"-ORBendPoint", fmt::format("giop:tcp:{}:{}", options.address,
                                                           options.nodb() ? std::to_string(options.port) : "")});
  for (auto& arg : a.args) a.argv.push_back(arg.data());
  a.argv.push_back(nullptr);
  try {
    int argc = static_cast<int>(a.args.size());
    (void)Tango::Util::init(argc, a.argv.data());
  } catch (const Tango::DevFailed& e) {
    std::string desc;
    for (CORBA::ULong i = 0; i < e.errors.length(); ++i)
      desc += (desc.empty() ? "" : "; ") + std::string(e.errors[i].desc.in());
    return tango_refused(desc);
  } catch (const CORBA::Exception& e) {
    return tango_refused(std::string("CORBA ") + e._name());
  }
  a.initialised = true;
  return dev::ok_status();
}

dev::Result<std::unique_ptr<FrontEnd>> FrontEnd::start(const Options& options, const dev::Registry& registry,
                                                       server::DeviceLocks& locks, std::function<void()> on_shutdown) {
  if (g_shared) return dev::Error{dev::reason::kNotAllowed, "one Tango front end per process"};
  if (!util_arguments().initialised) {
    std::vector<std::string> names;
    for (const auto& d : registry.devices()) names.push_back(d->name());
    if (auto initialised = init(options, names); !initialised) return initialised.error();
  }
  std::unique_ptr<FrontEnd> front(new FrontEnd());
  front->impl_ = std::make_unique<Impl>();
  Impl& s = *front->impl_;
  s.shared.options = options;
  s.shared.registry = &registry;
  s.shared.locks = &locks;
  s.shared.on_shutdown = std::move(on_shutdown);
  s.port = options.nodb() ? options.port : 0;

  g_shared = &s.shared;
  try {
    Tango::Util::instance()->server_init(false);
  } catch (const Tango::DevFailed& e) {
    std::string desc;
    for (CORBA::ULong i = 0; i < e.errors.length(); ++i)
      desc += (desc.empty() ? "" : "; ") + std::string(e.errors[i].desc.in());
    g_shared = nullptr;
    return tango_refused(desc);
  } catch (const CORBA::Exception& e) {
    g_shared = nullptr;
    return tango_refused(std::string("CORBA ") + e._name());
  }
  for (const auto& d : registry.devices()) d->add_update_observer([shared = &s.shared] { shared->notify(); });

  // The admin device's lock commands share the JSON port's lock; without a database its
  // event subscriptions name the heartbeat channel as it is published.
  auto& admin_commands = Tango::DServerClass::instance()->get_command_list();
  for (auto& command : admin_commands) {
    const std::string name = command->get_lower_name();
    if (name == "lockdevice") command = new LockCommand(command, LockCommand::Kind::Lock, s.shared);
    else if (name == "unlockdevice") command = new LockCommand(command, LockCommand::Kind::Unlock, s.shared);
    else if (name == "relockdevices") command = new LockCommand(command, LockCommand::Kind::Relock, s.shared);
    else if (name == "zmqeventsubscriptionchange" && options.nodb()) command = new EventSubscriptionCommand(command);
  }
  s.shared.stop_events = [&s] { s.stop_events(); };
  s.events = std::thread([&s] { s.event_loop(); });
  return front;
}

FrontEnd::~FrontEnd() {
  if (!impl_) return;
  impl_->stop_events();
  g_shared = nullptr;
}

void FrontEnd::run() {
  sigset_t hangup;
  sigemptyset(&hangup);
  sigaddset(&hangup, SIGHUP);
  pthread_sigmask(SIG_UNBLOCK, &hangup, nullptr);
  try {
    Tango::Util::instance()->server_run();
  } catch (const Tango::DevFailed& e) {
    spdlog::error("tango: server loop ended: {}", e.errors.length() ? e.errors[0].desc.in() : "");
  } catch (const CORBA::Exception& e) {
    spdlog::error("tango: server loop ended: CORBA {}", e._name());
  }
  impl_->stop_events();
  if (impl_->shared.on_shutdown) std::call_once(impl_->shared.shutdown_once, impl_->shared.on_shutdown);
}

std::string FrontEnd::url(const std::string& device) const {
  if (impl_->shared.options.nodb())
    return fmt::format("tango://{}:{}/{}#dbase=no", impl_->shared.options.address, impl_->port, device);
  return device;
}

}  // namespace hexapod::tango
