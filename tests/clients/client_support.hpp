#pragma once
// Test support for the client programs: a run to completion with given standard
// input (stdout and stderr captured apart), a program on a pseudo-terminal driven
// key by key, and a reader of SPEC data files. Every wait is bounded.
#include <chrono>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace hexapod::test {

inline std::string client_path(const std::string& name) { return std::string(HEXAPOD_BINARY_DIR) + "/clients/" + name; }

struct ProgramRun {
  int status = -1;  // exit code, 128 + signal, or -1 when it had to be killed at the time limit
  std::string out;
  std::string err;
};

// Runs `program` with `args`, feeding `input` to its standard input, until it exits
// or `limit` passes (then SIGKILL). `environment` adds NAME=VALUE variables to the
// child's. HEXAPOD_TOKEN is never inherited from the test's own environment (a
// token exported in the developer's shell would change what the clients do); the
// support library removes it when the test starts.
ProgramRun run_program(const std::string& program, const std::vector<std::string>& args, const std::string& input = "",
                       std::chrono::milliseconds limit = std::chrono::milliseconds(60000),
                       const std::map<std::string, std::string>& environment = {});

// A program on a pseudo-terminal of `columns` x 24, with HOME set to `home`.
class PtyProgram {
 public:
  PtyProgram(const std::string& program, const std::vector<std::string>& args, const std::string& home, int columns = 160);
  ~PtyProgram();  // SIGKILL if still running
  PtyProgram(const PtyProgram&) = delete;
  PtyProgram& operator=(const PtyProgram&) = delete;

  void send(const std::string& keys);
  // Reads until the output since the last mark contains `text`; true when it did.
  bool expect(const std::string& text, std::chrono::milliseconds timeout = std::chrono::milliseconds(15000));
  // Everything the program wrote since the last mark; mark() moves the mark to the end.
  std::string since_mark() const { return output_.substr(mark_); }
  void mark() { mark_ = output_.size(); }
  const std::string& output() const { return output_; }
  // Reads whatever arrives for `duration`.
  void drain(std::chrono::milliseconds duration);
  std::optional<int> wait(std::chrono::milliseconds timeout);
  void signal(int sig);
  int pid() const { return pid_; }

 private:
  bool read_some(int timeout_ms);
  int pid_ = -1;
  int fd_ = -1;
  std::string output_;
  std::size_t mark_ = 0;
  std::optional<int> status_;
};

// One scan of a SPEC data file.
struct SpecScan {
  int number = 0;
  std::string command;                      // after "#S N  "
  std::vector<std::string> labels;          // #L, split on two spaces
  std::vector<std::vector<double>> rows;    // data lines
  std::vector<std::string> comments;        // #C lines after #S
  std::vector<double> start_positions;      // #P0
  double column(std::size_t row, const std::string& label) const;  // NaN when no such label
};
struct SpecFile {
  std::vector<std::string> header;  // lines before the first #S
  std::vector<SpecScan> scans;
};
SpecFile read_spec(const std::string& path);

// A CSV file: its header row and its rows of numbers.
struct CsvFile {
  std::vector<std::string> labels;
  std::vector<std::vector<double>> rows;
  double column(std::size_t row, const std::string& label) const;
};
CsvFile read_csv(const std::string& path);

std::string read_text(const std::string& path);
void write_text(const std::string& path, const std::string& text);
std::vector<std::string> lines_of(const std::string& text);

}  // namespace hexapod::test
