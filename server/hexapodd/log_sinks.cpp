#include "log_sinks.hpp"

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/rotating_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <vector>

namespace hexapod::daemon {

namespace {

// "%*" in a pattern: "<N>", the line's syslog priority.
class PriorityFlag final : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&, spdlog::memory_buf_t& dest) override {
    const char text[] = {'<', static_cast<char>('0' + syslog_priority(msg.level)), '>'};
    dest.append(text, text + sizeof text);
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<PriorityFlag>(); }
};

}  // namespace

void add_log_format_options(CLI::App& app, LogOptions& options) {
  app.add_option("--log-format", options.format,
                 "standard error's lines: plain (with timestamps), journal (\"<N>\" priority, no timestamp: "
                 "for systemd's journal), auto (journal when standard error is the journal)")
      ->check(CLI::IsMember({"auto", "plain", "journal"}))
      ->capture_default_str();
  app.add_option("--log-file-size", options.file_max_bytes, "bytes after which --log-file is rotated")
      ->check(CLI::Range(std::size_t{4096}, std::size_t{1} << 40))
      ->capture_default_str();
  app.add_option("--log-files", options.file_count, "rotated --log-file files to keep (hexapodd.1.log ... hexapodd.N.log)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1000}))
      ->capture_default_str();
}

bool stderr_is_journal() {
  const char* stream = std::getenv("JOURNAL_STREAM");
  if (stream == nullptr) return false;
  unsigned long long device = 0, inode = 0;
  if (std::sscanf(stream, "%llu:%llu", &device, &inode) != 2) return false;
  struct stat info {};
  if (::fstat(STDERR_FILENO, &info) != 0) return false;
  return static_cast<unsigned long long>(info.st_dev) == device && static_cast<unsigned long long>(info.st_ino) == inode;
}

int syslog_priority(spdlog::level::level_enum level) {
  switch (level) {
    case spdlog::level::trace:
    case spdlog::level::debug: return 7;
    case spdlog::level::info: return 6;
    case spdlog::level::warn: return 4;
    case spdlog::level::err: return 3;
    case spdlog::level::critical: return 2;
    case spdlog::level::off:
    case spdlog::level::n_levels: break;
  }
  return 6;
}

MadeLogger make_logger(const LogOptions& options) {
  MadeLogger made;
  made.journal = options.format == "journal" || (options.format == "auto" && stderr_is_journal());
  std::vector<spdlog::sink_ptr> sinks;
  if (made.journal) {
    auto err = std::make_shared<spdlog::sinks::stderr_sink_mt>();
    auto formatter = std::make_unique<spdlog::pattern_formatter>();
    formatter->add_flag<PriorityFlag>('*').set_pattern("%*%v");
    err->set_formatter(std::move(formatter));
    sinks.push_back(err);
  } else {
    sinks.push_back(std::make_shared<spdlog::sinks::stderr_color_sink_mt>());
  }
  if (!options.file.empty()) {
    try {
      sinks.push_back(std::make_shared<spdlog::sinks::rotating_file_sink_mt>(options.file, options.file_max_bytes,
                                                                            options.file_count));
    } catch (const spdlog::spdlog_ex& e) {
      made.error = "cannot open log file " + options.file + ": " + e.what();
      return made;
    }
  }
  made.logger = std::make_shared<spdlog::logger>("hexapodd", sinks.begin(), sinks.end());
  made.logger->set_level(spdlog::level::from_str(options.level));
  made.logger->flush_on(spdlog::level::info);
  return made;
}

}  // namespace hexapod::daemon
