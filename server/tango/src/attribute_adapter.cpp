// The device model's attributes as Tango attributes (attribute_adapter.hpp).
#include "attribute_adapter.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "tango_device.hpp"

namespace hexapod::tango {

using dev::Json;

bool fill(const TypeMap& type, const Json& value, ValueBuffers& out) {
  if (value.is_null()) return false;
  switch (type.kind) {
    case TypeMap::Double:
      if (type.size == 0) {
        if (!value.is_number()) return false;
        out.d = value.get<double>();
      } else {
        if (!value.is_array()) return false;
        out.dv.clear();
        for (const auto& v : value) out.dv.push_back(v.is_number() ? v.get<double>() : std::nan(""));
      }
      return true;
    case TypeMap::Bool:
      if (type.size == 0) {
        if (!value.is_boolean()) return false;
        out.b = value.get<bool>();
        return true;
      }
      if (!value.is_array() || value.size() != static_cast<std::size_t>(type.size)) return false;
      for (const auto& v : value)
        if (!v.is_boolean()) return false;
      if (!out.bv) out.bv = std::make_unique<Tango::DevBoolean[]>(static_cast<std::size_t>(type.size));
      out.bv_size = type.size;
      for (long i = 0; i < out.bv_size; ++i) out.bv[i] = value[i].get<bool>();
      return true;
    case TypeMap::String:
      out.sv.clear();
      if (type.size == 0) {
        out.sv.push_back(type.json || !value.is_string() ? value.dump() : value.get<std::string>());
      } else {
        if (!value.is_array()) return false;
        for (const auto& v : value) out.sv.push_back(v.is_string() ? v.get<std::string>() : v.dump());
      }
      out.sp.clear();
      for (auto& s : out.sv) out.sp.push_back(const_cast<char*>(s.c_str()));
      return true;
  }
  return false;
}

void fill_invalid(const TypeMap& type, ValueBuffers& out) {
  out.d = 0;
  out.b = false;
  out.dv.assign(std::max(1, type.size), 0.0);
  out.bv_size = std::max(1, type.size);
  out.bv = std::make_unique<Tango::DevBoolean[]>(static_cast<std::size_t>(out.bv_size));  // all false
  out.sv.assign(1, "");
  out.sp.assign(1, const_cast<char*>(out.sv[0].c_str()));
}

Tango::AttrQuality load(const TypeMap& type, const dev::AttributeReading& reading, ValueBuffers& out) {
  Tango::AttrQuality quality = to_tango(reading.quality);
  if (!fill(type, reading.value, out)) quality = Tango::ATTR_INVALID;
  if (quality == Tango::ATTR_INVALID) fill_invalid(type, out);
  return quality;
}

void set_value(const TypeMap& type, Tango::Attribute& att, ValueBuffers& in, timeval& t, Tango::AttrQuality q) {
  switch (type.kind) {
    case TypeMap::Double:
      if (type.size == 0) att.set_value_date_quality(&in.d, t, q);
      else att.set_value_date_quality(in.dv.data(), t, q, static_cast<long>(in.dv.size()));
      return;
    case TypeMap::Bool:
      if (type.size == 0) att.set_value_date_quality(&in.b, t, q);
      else att.set_value_date_quality(in.bv.get(), t, q, in.bv_size);
      return;
    case TypeMap::String: att.set_value_date_quality(in.sp.data(), t, q, static_cast<long>(in.sp.size())); return;
  }
}

bool changed(const Slot& slot, const Json& value) {
  if (slot.info.abs_change && value.is_number() && slot.last_value.is_number())
    return std::abs(value.get<double>() - slot.last_value.get<double>()) >= *slot.info.abs_change;
  return value != slot.last_value;
}

Json written_value(const Slot& slot, Tango::WAttribute& att) {
  switch (slot.type.kind) {
    case TypeMap::Double: {
      if (slot.type.size == 0) {
        Tango::DevDouble v = 0;
        att.get_write_value(v);
        return v;
      }
      const Tango::DevDouble* p = nullptr;
      att.get_write_value(p);
      Json value = Json::array();
      for (long i = 0; p && i < att.get_write_value_length(); ++i) value.push_back(p[i]);
      return value;
    }
    case TypeMap::Bool: {
      if (slot.type.size == 0) {
        Tango::DevBoolean v = false;
        att.get_write_value(v);
        return static_cast<bool>(v);
      }
      const Tango::DevBoolean* p = nullptr;
      att.get_write_value(p);
      Json value = Json::array();
      for (long i = 0; p && i < att.get_write_value_length(); ++i) value.push_back(static_cast<bool>(p[i]));
      return value;
    }
    case TypeMap::String: {
      Tango::DevString v = nullptr;
      att.get_write_value(v);
      const std::string text = v ? v : "";
      if (!slot.type.json) return text;
      Json value = Json::parse(text, nullptr, false);
      if (value.is_discarded())
        throw_error({dev::reason::kInvalidValue, slot.info.name + " takes JSON text, got " + text},
                    "HexapodTangoDevice::write");
      return value;
    }
  }
  return Json();
}

std::optional<std::vector<double>> write_numbers(const Slot& slot, const Json& w_value) {
  if (slot.type.kind != TypeMap::Double) return std::nullopt;
  std::vector<double> wv;
  if (slot.type.size == 0 && w_value.is_number()) {
    wv.push_back(w_value.get<double>());
  } else if (slot.type.size > 0 && w_value.is_array()) {
    for (const auto& v : w_value) {
      if (!v.is_number()) return std::nullopt;
      wv.push_back(v.get<double>());
    }
  } else {
    return std::nullopt;
  }
  return wv;
}

bool within_write_range(Tango::WAttribute& w, const std::vector<double>& values) {
  double min = 0, max = 0;
  const bool has_min = w.is_min_value(), has_max = w.is_max_value();
  if (has_min) w.get_min_value(min);
  if (has_max) w.get_max_value(max);
  for (double v : values)
    if (!std::isfinite(v) || (has_min && v < min) || (has_max && v > max)) return false;
  return true;
}

namespace {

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

// The info's label, description, unit, format, ranges, bands and abs_change (prop copies the strings).
void describe(const dev::AttributeInfo& info, const TypeMap& type, Tango::UserDefaultAttrProp& prop) {
  prop.set_label(info.name.c_str());
  prop.set_description(info.description.c_str());
  if (!info.unit.empty()) prop.set_unit(info.unit.c_str());
  if (type.kind != TypeMap::Double) return;
  if (!info.format.empty()) prop.set_format(info.format.c_str());
  if (info.min_value && info.writable) prop.set_min_value(number_text(*info.min_value).c_str());
  if (info.max_value && info.writable) prop.set_max_value(number_text(*info.max_value).c_str());
  if (info.min_alarm) prop.set_min_alarm(number_text(*info.min_alarm).c_str());
  if (info.max_alarm) prop.set_max_alarm(number_text(*info.max_alarm).c_str());
  if (info.min_warning) prop.set_min_warning(number_text(*info.min_warning).c_str());
  if (info.max_warning) prop.set_max_warning(number_text(*info.max_warning).c_str());
  if (info.abs_change) prop.set_event_abs_change(number_text(*info.abs_change).c_str());
}

}  // namespace

Tango::Attr* make_attribute(std::size_t index, const dev::AttributeInfo& info, const TypeMap& type) {
  const Tango::AttrWriteType rw = info.writable ? Tango::READ_WRITE : Tango::READ;
  Tango::Attr* attr = nullptr;
  if (type.size == 0)
    attr = new SchemaAttr<Tango::Attr>(index, info.name.c_str(), type.tango_type, rw);
  else
    attr = new SchemaAttr<Tango::SpectrumAttr>(index, info.name.c_str(), type.tango_type, rw, type.size);
  Tango::UserDefaultAttrProp prop;
  describe(info, type, prop);
  attr->set_default_properties(prop);
  attr->set_change_event(true, false);  // pushed by the event thread (push_events)
  return attr;
}

}  // namespace hexapod::tango
