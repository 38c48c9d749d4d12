#include "hexapod/clients/scan_writer.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fmt/format.h>
#include <fstream>

namespace hexapod::clients {

namespace {

Error file_error(const std::filesystem::path& path, const std::string& what) {
  return Error{"FILE", fmt::format("{}: {}: {}", path.string(), what, std::strerror(errno))};
}

// SPEC's #D form: "Mon Dec  8 12:00:01 2025" (local time, as asctime).
std::string spec_date(double epoch) {
  const auto seconds = static_cast<std::time_t>(epoch);
  std::tm local{};
  localtime_r(&seconds, &local);
  char text[64];
  std::strftime(text, sizeof text, "%a %b %e %H:%M:%S %Y", &local);
  return text;
}

std::string join(const std::vector<std::string>& items, const char* separator) {
  std::string out;
  for (const auto& item : items) out += (out.empty() ? "" : separator) + item;
  return out;
}

// Each value at its own step (`steps[i]`; a missing one: every digit).
std::string join_numbers(const std::vector<double>& values, const std::vector<double>& steps, const char* separator) {
  std::string out;
  for (std::size_t i = 0; i < values.size(); ++i)
    out += (i ? separator : "") + data_number(values[i], i < steps.size() ? steps[i] : 0.0);
  return out;
}

// One data line's numbers: the positions asked for, Time, Seconds, the measured means;
// a fly scan's: time, with `line` its line (fmesh flies several), the axes at the trigger.
std::string point_numbers(const std::vector<double>& positions, const ScanPoint& p, const std::vector<double>& data_steps,
                          const char* separator, bool flown, bool line = false) {
  if (flown) {
    std::vector<double> values = {p.time_s};
    std::vector<double> steps = {kTimeStep};
    if (line) {
      values.push_back(p.line);
      steps.push_back(1);
    }
    values.insert(values.end(), p.data.begin(), p.data.end());
    steps.insert(steps.end(), data_steps.begin(), data_steps.end());
    return join_numbers(values, steps, separator);
  }
  std::vector<double> values = positions;
  std::vector<double> steps(positions.size(), kSetPositionStep);
  values.push_back(p.time_s);
  values.push_back(p.counted_s);
  steps.insert(steps.end(), {kTimeStep, kTimeStep});
  values.insert(values.end(), p.data.begin(), p.data.end());
  for (std::size_t i = 0; i < p.data.size(); ++i) steps.push_back(i < data_steps.size() ? data_steps[i] : 0.0);
  return join_numbers(values, steps, separator);
}

bool has_content(const std::filesystem::path& file) {
  std::error_code ec;
  return std::filesystem::exists(file, ec) && std::filesystem::file_size(file, ec) > 0;
}

// A CSV file to append to: its header row and the highest scan number of its rows (the first column).
struct ExistingCsv {
  std::string header;
  int last_scan = 0;
};
ExistingCsv existing_csv(const std::filesystem::path& file) {
  ExistingCsv out;
  if (!has_content(file)) return out;
  std::ifstream in(file);
  std::getline(in, out.header);
  std::string line;
  while (std::getline(in, line)) {
    try {
      if (!line.empty() && std::isdigit(static_cast<unsigned char>(line[0]))) out.last_scan = std::max(out.last_scan, std::stoi(line));
    } catch (const std::exception&) {
    }
  }
  return out;
}

Error other_columns(const std::filesystem::path& file, const std::string& header) {
  return Error{dev::reason::kBadRequest, fmt::format("{} already holds other columns ({}); choose another file", file.string(), header)};
}

Status write_synced(std::FILE* file, const std::filesystem::path& path, const std::string& text);

class SpecWriter final : public ScanWriter {
 public:
  explicit SpecWriter(std::filesystem::path path) : ScanWriter(std::move(path)) {}

  Status open(const std::string& file_comment) {
    const bool existing = has_content(path_);
    if (existing) scan_existing();
    file_ = std::fopen(path_.c_str(), "a");
    if (!file_) return file_error(path_, "cannot open for appending");
    if (existing) return dev::ok_status();
    const double file_epoch = static_cast<double>(std::time(nullptr));
    std::string header = fmt::format("#F {}\n#E {}\n#D {}\n", std::filesystem::absolute(path_).string(),
                                     static_cast<long long>(file_epoch), spec_date(file_epoch));
    if (!file_comment.empty()) header += "#C " + file_comment + "\n";
    header += "#O0 x  y  z  theta  phi  psi\n";
    return write_and_sync(header);
  }

  Status begin(const ScanHeader& h) override {
    std::string text = fmt::format("\n#S {}  {}\n#D {}\n#T {}  (Seconds)\n", h.number, h.command, spec_date(h.start_epoch),
                                   data_number(h.dwell_s));
    if (!h.motor_positions.empty()) text += "#P0 " + join_numbers(h.motor_positions, h.motor_steps, " ") + "\n";
    for (const auto& c : h.comments) text += "#C " + c + "\n";
    // Labels may hold single spaces in SPEC: two separate them.
    const auto labels = spec_labels(h);
    text += fmt::format("#N {}\n#L {}\n", labels.size(), join(labels, "  "));
    last_scan_ = h.number;
    data_steps_ = h.data_steps;
    flown_ = h.flown;
    return write_and_sync(text);
  }

  Status point(const ScanPoint& p) override {
    return write_and_sync(point_numbers(p.requested, p, data_steps_, " ", flown_, /*line=*/true) + "\n");
  }

  Status comment(const std::string& text) override { return write_and_sync("#C " + text + "\n"); }

  int next_scan_number() const override { return last_scan_ + 1; }

 private:
  // An existing file: continue its scan numbers.
  void scan_existing() {
    std::ifstream in(path_);
    std::string line;
    while (std::getline(in, line)) {
      if (line.rfind("#S ", 0) == 0) {
        try {
          last_scan_ = std::max(last_scan_, std::stoi(line.substr(3)));
        } catch (const std::exception&) {
        }
      }
    }
  }

  int last_scan_ = 0;
  std::vector<double> data_steps_;
  bool flown_ = false;
};

class CsvWriter final : public ScanWriter {
 public:
  explicit CsvWriter(std::filesystem::path path) : ScanWriter(std::move(path)) {}

  Status open() {
    const ExistingCsv existing = existing_csv(path_);
    existing_header_ = existing.header;
    last_scan_ = existing.last_scan;
    file_ = std::fopen(path_.c_str(), "a");
    if (!file_) return file_error(path_, "cannot open for appending");
    return dev::ok_status();
  }

  Status begin(const ScanHeader& h) override {
    scan_ = h.number;
    point_ = 0;
    data_steps_ = h.data_steps;
    flown_ = h.flown;
    const std::string header = join(csv_labels(h), ",");
    if (!existing_header_.empty()) {
      if (existing_header_ != header) return other_columns(path_, existing_header_);
      return dev::ok_status();
    }
    existing_header_ = header;
    return write_and_sync(header + "\n");
  }

  Status point(const ScanPoint& p) override {
    if (flown_) return write_and_sync(fmt::format("{},{},{},{}\n", scan_, p.line, ++point_, point_numbers({}, p, data_steps_, ",", true)));
    return write_and_sync(fmt::format("{},{},{}\n", scan_, ++point_, point_numbers(p.set_pose, p, data_steps_, ",", false)));
  }

  Status comment(const std::string&) override { return dev::ok_status(); }  // CSV has no comment lines

  int next_scan_number() const override { return last_scan_ + 1; }

 private:
  std::string existing_header_;
  int last_scan_ = 0;
  int scan_ = 0;
  int point_ = 0;
  std::vector<double> data_steps_;
  bool flown_ = false;
};

Status write_synced(std::FILE* file, const std::filesystem::path& path, const std::string& text) {
  if (!file) return Error{"FILE", path.string() + ": not open"};
  if (std::fwrite(text.data(), 1, text.size(), file) != text.size() || std::fflush(file) != 0)
    return file_error(path, "cannot write");
  ::fsync(::fileno(file));
  return dev::ok_status();
}

}  // namespace

ScanWriter::~ScanWriter() {
  if (file_) std::fclose(file_);
}

Status ScanWriter::write_and_sync(const std::string& text) { return write_synced(file_, path_, text); }

Result<std::unique_ptr<RecorderWriter>> RecorderWriter::open(const std::filesystem::path& file) {
  std::unique_ptr<RecorderWriter> writer(new RecorderWriter(file));
  const ExistingCsv existing = existing_csv(file);
  writer->existing_header_ = existing.header;
  writer->last_scan_ = existing.last_scan;
  writer->file_ = std::fopen(file.c_str(), "a");
  if (!writer->file_) return file_error(file, "cannot open for appending");
  return writer;
}

RecorderWriter::~RecorderWriter() {
  if (file_) std::fclose(file_);
}

Status RecorderWriter::begin(const std::vector<std::string>& columns) {
  std::vector<std::string> labels = {"scan", "line"};
  labels.insert(labels.end(), columns.begin(), columns.end());
  const std::string header = join(labels, ",");
  if (!existing_header_.empty()) return existing_header_ == header ? dev::ok_status() : Status(other_columns(path_, existing_header_));
  existing_header_ = header;
  return write_synced(file_, path_, header + "\n");
}

Status RecorderWriter::rows(int scan, int line, const Json& rows) {
  std::string text;
  for (const auto& row : rows) {
    text += fmt::format("{},{}", scan, line);
    for (const auto& value : row) text += "," + (value.is_number() ? data_number(value.get<double>()) : std::string());
    text += "\n";
  }
  last_scan_ = std::max(last_scan_, scan);
  return write_synced(file_, path_, text);
}

std::vector<std::string> spec_labels(const ScanHeader& header) {
  std::vector<std::string> labels;
  if (header.flown) {
    labels.push_back("time");
    labels.push_back("line");  // as CSV's: which line of an fmesh (1 for fly and fly2)
    labels.insert(labels.end(), header.data_labels.begin(), header.data_labels.end());
    return labels;
  }
  for (const auto& axis : header.scanned_axes) labels.push_back(axis + "_set");
  labels.push_back("Time");
  labels.push_back("Seconds");
  labels.insert(labels.end(), header.data_labels.begin(), header.data_labels.end());
  return labels;
}

std::vector<std::string> csv_labels(const ScanHeader& header) {
  if (header.flown) {
    std::vector<std::string> labels = {"scan", "line", "point", "time"};
    labels.insert(labels.end(), header.data_labels.begin(), header.data_labels.end());
    return labels;
  }
  std::vector<std::string> labels = {"scan", "point", "x_set", "y_set", "z_set", "theta_set", "phi_set", "psi_set", "Time", "Seconds"};
  labels.insert(labels.end(), header.data_labels.begin(), header.data_labels.end());
  return labels;
}

std::optional<DataFormat> data_format_of(const std::filesystem::path& file) {
  const std::string ext = file.extension().string();
  if (ext == ".spec" || ext == ".dat") return DataFormat::spec;
  if (ext == ".csv") return DataFormat::csv;
  return std::nullopt;
}

Result<std::unique_ptr<ScanWriter>> open_scan_writer(const std::filesystem::path& file, const std::string& file_comment) {
  const auto format = data_format_of(file);
  if (!format)
    return Error{dev::reason::kBadRequest,
                 fmt::format("{}: the data format follows the extension: .spec or .dat (SPEC), .csv", file.string())};
  if (*format == DataFormat::spec) {
    auto writer = std::make_unique<SpecWriter>(file);
    if (auto opened = writer->open(file_comment); !opened) return opened.error();
    return std::unique_ptr<ScanWriter>(std::move(writer));
  }
  auto writer = std::make_unique<CsvWriter>(file);
  if (auto opened = writer->open(); !opened) return opened.error();
  return std::unique_ptr<ScanWriter>(std::move(writer));
}

std::string data_number(double value) {
  if (std::isnan(value)) return "nan";
  if (std::isinf(value)) return value > 0 ? "inf" : "-inf";
  return fmt::format("{}", value);
}

std::string data_number(double value, double step) {
  if (!(step > 0) || !std::isfinite(value)) return data_number(value);
  const int decimals = std::clamp(static_cast<int>(std::lround(-std::log10(step))), 0, 17);
  std::string text = fmt::format("{:.{}f}", value, decimals);
  if (text.find('.') != std::string::npos) {
    text.erase(text.find_last_not_of('0') + 1);
    if (text.back() == '.') text.pop_back();
  }
  if (text == "-0") text = "0";
  return text;
}

double data_step(const std::string& unit) {
  if (unit == "mm") return 1e-4;
  if (unit == "um") return 1e-1;
  if (unit == "deg") return 1e-6;
  if (unit == "urad") return 1e-2;
  if (unit == "s") return kTimeStep;
  return 0.0;
}

}  // namespace hexapod::clients
