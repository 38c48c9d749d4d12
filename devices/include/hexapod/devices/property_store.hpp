#pragma once
// A device's persistent properties (configuration, never a pending motion) in one
// JSON file. Writes are atomic (temporary file, fsync, rename) and keep the previous
// good version beside it as FILE.bak; a failed write leaves the old file intact, and a
// corrupt file never replaces a good .bak.
#include <filesystem>

#include "hexapod/devices/device.hpp"

namespace hexapod::dev {

struct LoadedProperties {
  Json values = Json::object();   // the stored properties
  std::filesystem::path from;     // the file they came from (FILE or FILE.bak); empty: none exists yet
  std::string warning;            // why FILE was not used, when they came from FILE.bak
};

class PropertyStore {
 public:
  explicit PropertyStore(std::filesystem::path file);

  // The stored properties and where they came from. A corrupt FILE falls back to
  // FILE.bak (and is kept as FILE.corrupt for inspection); an error only when both
  // exist and are unreadable.
  Result<LoadedProperties> load() const;
  Status save(const Json& properties) const;
  const std::filesystem::path& file() const { return file_; }

 private:
  std::filesystem::path file_;
};

}  // namespace hexapod::dev
