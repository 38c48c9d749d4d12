#include "hexapod/devices/hexapod_device.hpp"

#include <algorithm>

#include "device_lifecycle.hpp"
#include "device_parts.hpp"
#include "hexapod_schema.hpp"
#include "stop_first_drive.hpp"
#include "user_frame_ranges.hpp"

namespace hexapod::dev {

DeviceParts::DeviceParts(config::HexapodConfig c, std::unique_ptr<Drive> d, const HexapodDeviceOptions& o)
    : config(std::move(c)),
      options(o),
      drive(std::make_unique<StopFirstDrive>(std::move(d), fence.stops_in_flight)),  // only its reference is kept
      store(o.properties_file),
      status(o.name, [this] { watch_motion(*this); }),
      place(config.pivot),
      supervisor(config, *drive,
                 {.name = o.name, .max_correction_tries = o.max_correction_tries, .settle_timeout_s = o.settle_timeout_s}),
      recorder(std::size_t(std::max(1.0, o.recorder_seconds * o.estimate_rate_hz)), o.estimate_rate_hz),
      readout(config),
      estimator(config.geometry, config.pivot),
      worker(o.estimate_rate_hz, [this](bool publish) { cycle(*this, publish); }) {
  settings.speed = config.legs.max_speed;
  settings.acceleration = config.legs.max_acceleration;
}

// The facade: the parts and the one device mutex (DeviceParts::mutex).
struct HexapodDevice::Impl : DeviceParts {
  using DeviceParts::DeviceParts;
};

HexapodDevice::HexapodDevice(config::HexapodConfig config, std::unique_ptr<Drive> drive, HexapodDeviceOptions options)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(drive), options)), options_(std::move(options)) {
  declare_hexapod_schema(*impl_);
}

HexapodDevice::~HexapodDevice() { shutdown(); }

Status HexapodDevice::start() {
  Impl& d = *impl_;
  {
    std::lock_guard lock(d.mutex);
    bring_up(d);
  }
  // One estimate before anyone can ask: the device is usable as soon as start() returns.
  cycle(d);
  d.worker.start();
  std::lock_guard lock(d.mutex);
  if (d.status.in_fault()) return Error{reason::kDriveError, d.status.status()};
  return ok_status();
}

void HexapodDevice::shutdown() {
  Impl& d = *impl_;
  if (!d.worker.request_stop()) return;
  {
    std::lock_guard lock(d.mutex);
    bring_down(d);
  }
  d.worker.join();
}

DevState HexapodDevice::state() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->status.state();
}

std::string HexapodDevice::status() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->status.status();
}

Estimate HexapodDevice::estimate() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->latest.estimate;
}

void HexapodDevice::set_update_listener(std::function<void()> listener) { impl_->notifier.set_listener(std::move(listener)); }

bool HexapodDevice::add_update_observer(std::function<void()> observer) {
  impl_->notifier.add_observer(std::move(observer));
  return true;
}

// The axes' ranges and bands are the user frame's (declared in the machine's): they
// follow the frames (user_frame_ranges.hpp); their min_value and max_value follow the
// pose as well.
std::vector<AttributeInfo> HexapodDevice::attribute_infos() const {
  std::vector<AttributeInfo> infos = impl_->schema.attribute_infos();
  std::lock_guard lock(impl_->mutex);
  ranges_in_user_frame(infos, impl_->place.frames());
  impl_->limits.refresh(*impl_);  // after a frame or limit change just written: now
  impl_->limits.apply(infos);     // the reachable intervals from the set point (published_limits.hpp)
  return infos;
}

std::vector<CommandInfo> HexapodDevice::command_infos() const { return impl_->schema.command_infos(); }

Result<AttributeReading> HexapodDevice::read(const std::string& attribute) {
  Impl& d = *impl_;
  const AttributeSpec* spec = d.schema.attribute(attribute);
  if (!spec)
    return Error{reason::kUnknownAttribute, "no attribute '" + attribute + "' on " + d.options.name +
                                                " (try: list, or x y z theta phi psi position leg_lengths ...)"};
  std::lock_guard lock(d.mutex);
  return spec->read();
}

std::optional<Result<AttributeReading>> HexapodDevice::read_at_once(const std::string& attribute) {
  Impl& d = *impl_;
  const AttributeSpec* spec = d.schema.attribute(attribute);
  if (!spec) return read(attribute);  // the unknown attribute's error, no lock taken
  if (!spec->at_once) return std::nullopt;
  // Only the device mutex can make such a row wait: taken if free, else the lane waits.
  std::unique_lock lock(d.mutex, std::try_to_lock);
  if (!lock.owns_lock()) return std::nullopt;
  return spec->read();
}

Status HexapodDevice::write(const std::string& attribute, const Json& value) {
  return write_fenced(attribute, value, impl_->fence.stops_sent.load());
}

Status HexapodDevice::write_fenced(const std::string& attribute, const Json& value, std::uint64_t stops_when_sent) {
  Impl& d = *impl_;
  const AttributeSpec* spec = d.schema.attribute(attribute);
  if (!spec) return Error{reason::kUnknownAttribute, "no attribute '" + attribute + "' on " + d.options.name};
  if (!spec->write) return Error{reason::kReadOnly, "attribute '" + attribute + "' is read-only"};
  const ScopedWriteFence fence(stops_when_sent);
  return spec->write(value);
}

Result<Json> HexapodDevice::command(const std::string& command, const Json& argument) {
  return command_fenced(command, argument, impl_->fence.stops_sent.load());
}

Result<Json> HexapodDevice::command_fenced(const std::string& command, const Json& argument,
                                           std::uint64_t stops_when_sent) {
  Impl& d = *impl_;
  const CommandSpec* spec = d.schema.command(command);
  if (!spec)
    return Error{reason::kUnknownCommand,
                 "no command '" + command + "' on " + d.options.name + " (commands: " + d.schema.command_names() + ")"};
  if (spec->info.stops) return spec->run(argument);  // stop_now: the drive first, then the mutex
  std::unique_lock lock(d.mutex);
  return run_command(d, *spec, argument, lock, stops_when_sent);
}

void HexapodDevice::stop_sent() { ++impl_->fence.stops_sent; }

std::uint64_t HexapodDevice::stops_sent() const { return impl_->fence.stops_sent.load(); }

}  // namespace hexapod::dev
