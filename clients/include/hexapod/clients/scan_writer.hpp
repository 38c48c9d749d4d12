#pragma once
// Scan data files, written as the points are measured: each point is appended,
// flushed and synced before the next move, so a crash loses nothing measured.
// The format follows the file's extension: .spec or .dat for the SPEC data-file
// format (#F #E #D #C #O, then per scan #S #D #T #P #N #L, data lines, #C), .csv
// for comma-separated values with a header row. An existing SPEC file is appended
// to, its scan numbers continued; an existing CSV file must have the same columns.
// Fly scans write one row per trigger (ScanHeader::flown), and their recorder rows
// go to a CSV file of their own (RecorderWriter).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "hexapod/clients/connection.hpp"

namespace hexapod::clients {

enum class DataFormat { spec, csv };
// From the extension: .spec/.dat -> spec, .csv -> csv; nothing for others.
std::optional<DataFormat> data_format_of(const std::filesystem::path& file);

struct ScanHeader {
  int number = 1;                         // #S number (SPEC); the "scan" column (CSV)
  std::string command;                    // "ascan  z -0.1 0.1 4 0.1"
  double dwell_s = 0;                     // s, #T
  double start_epoch = 0;                 // s since the Unix epoch, when the scan started
  std::vector<std::string> motor_names;   // #O0: x y z theta phi psi
  std::vector<double> motor_positions;    // #P0: where they were at the start (mm, deg)
  std::vector<double> motor_steps;        // per motor: the decimal step its #P0 number is rounded to (see data_step)
  std::vector<std::string> scanned_axes;  // the axes the scan moves, in its order
  std::vector<std::string> data_labels;   // the measured columns ("x", "leg_lengths_1", ...)
  std::vector<double> data_steps;         // per data label: the decimal step its numbers are rounded to;
                                          // 0 (or no entry): every digit
  std::vector<std::string> comments;      // #C lines after the header
  bool flown = false;                     // a fly scan: rows are triggers (time, then data), nothing requested
};

// One measured point.
struct ScanPoint {
  std::vector<double> requested;  // mm or deg, per scanned axis
  std::vector<double> set_pose;   // mm, deg: the six axes' set positions at this point (x y z theta phi psi)
  double time_s = 0;              // s from the scan's start to the start of the readings
  double counted_s = 0;           // s the readings took (the dwell)
  std::vector<double> data;       // per data label: the mean over the dwell (fly scans: the axes at the trigger)
  int line = 1;                   // fly scans: the flown line (fmesh: one per step of its outer axis)
};

// The columns of each format. SPEC (#L): the scanned axes' requested positions
// ("z_set"), "Time", "Seconds", the data. CSV: "scan", "point", the six set
// positions ("x_set" ... "psi_set", the same for every scan so one file holds a
// campaign), "Time", "Seconds", the data. Fly scans: SPEC "time", "line", the data (the
// six axes at each trigger); CSV "scan", "line", "point", "time", the data. Their time is
// s from the line's first trigger, on the device's clock.
std::vector<std::string> spec_labels(const ScanHeader& header);
std::vector<std::string> csv_labels(const ScanHeader& header);

class ScanWriter {
 public:
  virtual ~ScanWriter();
  virtual Status begin(const ScanHeader& header) = 0;
  // One line of values; flushed and synced before it returns.
  virtual Status point(const ScanPoint& point) = 0;
  virtual Status comment(const std::string& text) = 0;
  const std::filesystem::path& path() const { return path_; }
  // The number the next scan in this file gets (SPEC: one after the last #S).
  virtual int next_scan_number() const = 0;

 protected:
  explicit ScanWriter(std::filesystem::path path) : path_(std::move(path)) {}
  Status write_and_sync(const std::string& text);
  std::FILE* file_ = nullptr;
  std::filesystem::path path_;

 public:
  ScanWriter(const ScanWriter&) = delete;
  ScanWriter& operator=(const ScanWriter&) = delete;
};

// The recorder's rows of flown lines (RecordedData, docs/fly-scans.md) as CSV: "scan",
// "line", then the recorder's columns. Appends to a file with the same header.
class RecorderWriter {
 public:
  static Result<std::unique_ptr<RecorderWriter>> open(const std::filesystem::path& file);
  ~RecorderWriter();
  // Before the first rows of a scan: `columns` as RecordedData names them.
  Status begin(const std::vector<std::string>& columns);
  // Rows of RecordedData (numbers; null is written as an empty field).
  Status rows(int scan, int line, const Json& rows);
  int next_scan_number() const { return last_scan_ + 1; }
  const std::filesystem::path& path() const { return path_; }
  RecorderWriter(const RecorderWriter&) = delete;
  RecorderWriter& operator=(const RecorderWriter&) = delete;

 private:
  explicit RecorderWriter(std::filesystem::path path) : path_(std::move(path)) {}
  std::filesystem::path path_;
  std::FILE* file_ = nullptr;
  std::string existing_header_;
  int last_scan_ = 0;
};

// Opens (creating or appending) a data file. `file_comment` goes into a new SPEC
// file's header (#C), e.g. which device and daemon the data came from.
Result<std::unique_ptr<ScanWriter>> open_scan_writer(const std::filesystem::path& file, const std::string& file_comment);

// A number as data files hold it: the shortest text that reads back the same double.
std::string data_number(double value);
// `value` rounded to `step` (a power of ten: 1e-4 writes at most four decimals),
// without trailing zeros, "-0" written "0"; `step` 0: data_number(value).
std::string data_number(double value, double step);

// The step a measured quantity in `unit` is written to: a tenth of the platform's
// resolution or finer, so the file shows what the hexapod resolves and no float
// noise (753.9998, not 753.9997999999999). mm: 1e-4 (0.1 um, one encoder count of
// the M3 legs, a tenth of the axes' 1 um); um: 0.1; deg: 1e-6 (17 nrad, under a
// tenth of the finest 0.5 urad); urad: 0.01; s: 1e-6. Other units: 0 (every digit).
double data_step(const std::string& unit);

// Requested and set positions (mm, deg) are written to 1e-9: what was asked, far
// below any resolution, without float noise. Time and Seconds to 1 us.
inline constexpr double kSetPositionStep = 1e-9;
inline constexpr double kTimeStep = 1e-6;

}  // namespace hexapod::clients
