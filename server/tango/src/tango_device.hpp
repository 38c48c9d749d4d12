#pragma once
// One Tango device per device of the registry: State and Status are the device's, its
// attributes are slots generated from its AttributeInfos at init_device (attribute_adapter),
// reads and writes go to the device, and the event thread pushes its change events
// (push_events). Tango's ranges and bands follow the device's (refresh_ranges).
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include <tango.h>

#include "attribute_adapter.hpp"
#include "context.hpp"

namespace hexapod::tango {

class HexapodTangoDevice : public TANGO_BASE_CLASS {
 public:
  HexapodTangoDevice(Tango::DeviceClass* cl, const std::string& name, std::shared_ptr<dev::Device> device,
                     Context& context);
  ~HexapodTangoDevice() override;

  void init_device() override;
  void delete_device() override;

  // A client's attribute configuration (set_attribute_config): cppTango 9.3.4 stores it
  // in the database even under -nodb, where there is none, and the process dies of a
  // segmentation fault (a PyTango script, a Taurus dialog could stop the daemon mid-move).
  // Refused there, saying why; with a database as usual.
  void set_attribute_config(const Tango::AttributeConfigList& c) override;
  void set_attribute_config_3(const Tango::AttributeConfigList_3& c) override;
  void set_attribute_config_4(const Tango::AttributeConfigList_3& c, const Tango::ClntIdent& who) override;
  void set_attribute_config_5(const Tango::AttributeConfigList_5& c, const Tango::ClntIdent& who) override;

  // The device's state; at rest Tango's ranges are brought up to date first (refresh_ranges).
  Tango::DevState dev_state() override;
  Tango::ConstDevString dev_status() override;
  // Once per read request, at rest (frames change only then): Tango's ranges and bands
  // as the device has them now.
  void read_attr_hardware(std::vector<long>&) override;

  // A client's read and write of slot `index` (SchemaAttr), under the device's monitor.
  void read_slot(std::size_t index, Tango::Attribute& att);
  void write_slot(std::size_t index, Tango::WAttribute& att);

  // On the event thread: every attribute whose value or quality changed (beyond its
  // abs_change, at most once per slow_event_period_s for those without one), and State
  // and Status when they changed.
  void push_events(double now);

  const std::shared_ptr<dev::Device>& device() const { return device_; }

 private:
  struct Due {  // a reading to push
    std::size_t index;
    dev::AttributeReading reading;
  };

  void add_attributes();
  void set_write_value(const Slot& slot, Tango::WAttribute& w, const dev::Json& w_value);
  void refresh_ranges();
  void refresh_range(Slot& slot, const dev::AttributeInfo& now);
  std::vector<Due> due_readings(double now);
  void push_reading(Slot& slot, dev::AttributeReading& reading, double now);
  void push_state_and_status(dev::DevState state, const std::string& status, bool state_due, bool status_due);
  void push(const Slot& slot, ValueBuffers& value, timeval& t, Tango::AttrQuality q);

  std::shared_ptr<dev::Device> device_;
  Context& context_;
  std::vector<Slot> slots_;  // fixed once init_device has run: the attributes keep their index
  std::string status_;
  Tango::DevState push_state_ = Tango::UNKNOWN;
  std::string push_status_text_;
  Tango::DevString push_status_ = nullptr;
  bool state_pushed_ = false;
  static constexpr double kRestRangesPeriod_s = 0.1;  // at rest, the ranges compared at least this often
  double ranges_refreshed_ = 0;  // s since the epoch: the event thread's last refresh_ranges
  dev::DevState last_state_ = dev::DevState::UNKNOWN;
  std::string last_status_;
};

}  // namespace hexapod::tango
