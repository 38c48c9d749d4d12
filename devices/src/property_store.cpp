#include "hexapod/devices/property_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace hexapod::dev {

namespace fs = std::filesystem;

PropertyStore::PropertyStore(fs::path file) : file_(std::move(file)) {}

namespace {
std::optional<Json> read_json(const fs::path& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::stringstream text;
  text << in.rdbuf();
  Json j = Json::parse(text.str(), nullptr, false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  return j;
}

fs::path with_suffix(const fs::path& p, const char* suffix) { return fs::path(p.string() + suffix); }

Error io_error(const std::string& what, const fs::path& path, int err) {
  return Error{reason::kInternal, what + " " + path.string() + ": " + std::strerror(err) +
                                      " (the previous properties file is unchanged)"};
}
}  // namespace

Result<LoadedProperties> PropertyStore::load() const {
  std::error_code ec;
  const fs::path backup = with_suffix(file_, ".bak");
  const bool exists = fs::exists(file_, ec);
  const bool backup_exists = fs::exists(backup, ec);
  if (!exists && !backup_exists) return LoadedProperties{};
  if (exists) {
    if (auto j = read_json(file_)) return LoadedProperties{*j, file_, ""};
  }
  std::string warning = exists ? "properties file " + file_.string() + " is unreadable or not a JSON object"
                               : "properties file " + file_.string() + " is missing";
  if (exists) {
    // Kept for whoever wants to see what went wrong; the next save replaces FILE.
    fs::copy_file(file_, with_suffix(file_, ".corrupt"), fs::copy_options::overwrite_existing, ec);
    warning += " (kept as " + with_suffix(file_, ".corrupt").string() + ")";
  }
  if (backup_exists) {
    if (auto j = read_json(backup)) return LoadedProperties{*j, backup, warning + ": restored from " + backup.string()};
  }
  return Error{reason::kInternal, warning + ", and " + backup.string() +
                                      (backup_exists ? " is unreadable too" : " does not exist") +
                                      ": fix or remove them"};
}

Status PropertyStore::save(const Json& properties) const {
  std::error_code ec;
  if (file_.has_parent_path()) fs::create_directories(file_.parent_path(), ec);
  const fs::path tmp = with_suffix(file_, ".tmp");
  const std::string text = properties.dump(2) + "\n";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return io_error("cannot create", tmp, errno);
  std::size_t written = 0;
  while (written < text.size()) {
    const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const int err = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      return io_error("cannot write", tmp, err);
    }
    written += static_cast<std::size_t>(n);
  }
  // Closed whether or not the flush worked (a failed fsync must not leak the fd).
  const int flushed = ::fsync(fd) == 0 ? 0 : errno;
  const int closed = ::close(fd) == 0 ? 0 : errno;
  if (flushed != 0 || closed != 0) {
    ::unlink(tmp.c_str());
    return io_error("cannot flush", tmp, flushed != 0 ? flushed : closed);
  }
  if (fs::exists(file_, ec) && read_json(file_)) {
    // Keep the version being replaced, when it is a good one: a corrupt file must not
    // take the place of the last good copy. A failure here only loses the backup.
    fs::copy_file(file_, with_suffix(file_, ".bak"), fs::copy_options::overwrite_existing, ec);
  }
  if (::rename(tmp.c_str(), file_.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return io_error("cannot replace", file_, err);
  }
  // The rename itself reaches the disk with the directory's own flush; without it a
  // power cut could bring back the previous version after a save was reported.
  const fs::path dir = file_.has_parent_path() ? file_.parent_path() : fs::path(".");
  if (const int dir_fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dir_fd >= 0) {
    (void)::fsync(dir_fd);
    ::close(dir_fd);
  }
  return ok_status();
}

}  // namespace hexapod::dev
