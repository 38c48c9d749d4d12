#pragma once
// The hexapod device: six virtual axes x, y, z, theta, phi, psi over a drive.
// It owns the state machine (ON, MOVING, FAULT, ...), validates and plans moves,
// runs the forward-kinematics worker that estimates the pose from the encoders,
// supervises each move until the platform is inside the static thresholds, and
// keeps its properties in a file.
#include <atomic>
#include <condition_variable>
#include <filesystem>
#include <memory>
#include <mutex>
#include <thread>

#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/devices/device.hpp"
#include "hexapod/devices/drive.hpp"
#include "hexapod/devices/estimator.hpp"
#include "hexapod/devices/property_store.hpp"

namespace hexapod::dev {

struct HexapodDeviceOptions {
  std::string name = "sim/hexapod/m3";        // domain/family/member
  double estimate_rate_hz = 1000;             // Hz, forward-kinematics worker rate
  std::filesystem::path properties_file;      // empty: properties are not persisted
  int max_correction_tries = 8;               // per move, before FAULT
  double settle_timeout_s = 10;               // s after the plan ends to be inside the static thresholds
  double recorder_seconds = 60;               // s of estimates the data recorder keeps (at estimate_rate_hz)
};

class HexapodDevice final : public Device {
 public:
  HexapodDevice(config::HexapodConfig config, std::unique_ptr<Drive> drive, HexapodDeviceOptions options);
  ~HexapodDevice() override;
  HexapodDevice(const HexapodDevice&) = delete;
  HexapodDevice& operator=(const HexapodDevice&) = delete;

  // Configures and activates the drive, restores the properties, starts the worker.
  // A drive that fails leaves the device in FAULT with the reason (still served).
  Status start();
  // Stops motion (orderly), then the worker. Idempotent.
  void shutdown();

  const std::string& name() const override { return options_.name; }
  DevState state() const override;
  std::string status() const override;
  std::vector<AttributeInfo> attribute_infos() const override;
  std::vector<CommandInfo> command_infos() const override;
  Result<AttributeReading> read(const std::string& attribute) override;
  // A row that reads the device's memory alone, answered if the device mutex is free.
  std::optional<Result<AttributeReading>> read_at_once(const std::string& attribute) override;
  Status write(const std::string& attribute, const Json& value) override;
  Result<Json> command(const std::string& command, const Json& argument) override;
  void stop_sent() override;
  std::uint64_t stops_sent() const override;
  Result<Json> command_fenced(const std::string& name, const Json& argument, std::uint64_t stops_when_sent) override;
  Status write_fenced(const std::string& attribute, const Json& value, std::uint64_t stops_when_sent) override;
  void set_update_listener(std::function<void()> listener) override;
  bool add_update_observer(std::function<void()> observer) override;

  // The latest estimate (for tests and benchmarks in process).
  Estimate estimate() const;

 private:
  struct Impl;  // the parts (devices/src/device_parts.hpp)
  std::unique_ptr<Impl> impl_;
  HexapodDeviceOptions options_;
};

}  // namespace hexapod::dev
