#pragma once
// A device's persistent properties (configuration and memorized set values) in one
// JSON file. Writes are atomic (temporary file, fsync, rename) and keep the previous
// version beside it as FILE.bak; a failed write leaves the old file intact.
#include <filesystem>

#include "hexapod/devices/device.hpp"

namespace hexapod::dev {

class PropertyStore {
 public:
  explicit PropertyStore(std::filesystem::path file);

  // The stored properties; an empty object when no file exists yet. A corrupt file
  // falls back to FILE.bak, and is an error only when both are unreadable.
  Result<Json> load() const;
  Status save(const Json& properties) const;
  const std::filesystem::path& file() const { return file_; }

 private:
  std::filesystem::path file_;
};

}  // namespace hexapod::dev
