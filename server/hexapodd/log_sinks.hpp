#pragma once
// Where hexapodd's log goes. On a terminal or a plain file: spdlog's lines with their
// own timestamps. Under systemd, whose journal stamps every line itself: the message
// alone behind a "<N>" syslog priority prefix (sd-daemon(3)), which journald reads as
// the line's priority (journalctl -p warning), no colours. Optionally also a file,
// rotated by size (spdlog's rotating sink: hexapodd.log, then hexapodd.1.log ...
// hexapodd.N.log, the highest the oldest).
#include <spdlog/logger.h>

#include <CLI/CLI.hpp>
#include <cstddef>
#include <memory>
#include <string>

namespace hexapod::daemon {

struct LogOptions {
  std::string level = "info";  // trace, debug, info, warn, error, critical, off
  std::string format = "auto";  // auto: journal when standard error is the journal, else plain; plain; journal
  std::string file;             // empty: standard error only
  std::size_t file_max_bytes = 10 * 1024 * 1024;  // a file that would grow past this is rotated
  std::size_t file_count = 5;                     // rotated files kept beside the current one
};

// --log-format, --log-file-size, --log-files (the daemon's --log-level and --log-file
// fill the rest of `options`).
void add_log_format_options(CLI::App& app, LogOptions& options);

// Whether standard error is connected to the journal: JOURNAL_STREAM names its
// device and inode (systemd.exec(5)), as systemd sets it for StandardError=journal.
bool stderr_is_journal();

// The syslog priority of an spdlog level: trace and debug 7, info 6, warn 4, error 3, critical 2.
int syslog_priority(spdlog::level::level_enum level);

// The logger "hexapodd" writing to standard error (and the file). Fails, with the
// reason, when the file cannot be opened.
struct MadeLogger {
  std::shared_ptr<spdlog::logger> logger;
  std::string error;
  bool journal = false;  // the standard-error lines carry "<N>" prefixes
};
MadeLogger make_logger(const LogOptions& options);

}  // namespace hexapod::daemon
