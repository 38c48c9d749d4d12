#pragma once
// Test support: a child process (hexapodd, galil-sim) started with arguments, its
// standard output read line by line, stopped with a signal; and a line-oriented
// TCP client on 127.0.0.1. Every wait is bounded.
#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace hexapod::test {

class ChildProcess {
 public:
  // Starts `program` with `args`; stderr goes to `stderr_file` (for the test log).
  ChildProcess(const std::string& program, const std::vector<std::string>& args, const std::string& stderr_file = "");
  ~ChildProcess();  // SIGKILL if still running
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // The next line of standard output, or nothing when `timeout` passes or it ended.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  // Reads lines until one contains `marker`; returns it.
  std::optional<std::string> wait_for(const std::string& marker, std::chrono::milliseconds timeout);

  void signal(int sig);
  // Waits for the exit; its status (exit code, or 128 + signal), nothing on timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout);
  bool running();
  int pid() const { return pid_; }

 private:
  int pid_ = -1;
  int stdout_fd_ = -1;
  std::string buffer_;
  std::optional<int> exit_status_;
};

class LineClient {
 public:
  LineClient() = default;
  ~LineClient();
  LineClient(LineClient&& other) noexcept;
  LineClient& operator=(LineClient&&) = delete;
  LineClient(const LineClient&) = delete;

  bool connect(int port, std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));
  bool send_line(const std::string& line);   // appends "\n"
  bool send_raw(const std::string& bytes);
  std::optional<std::string> read_line(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));
  // Sends and returns the next line that is not an event.
  std::optional<std::string> request(const std::string& line,
                                     std::chrono::milliseconds timeout = std::chrono::milliseconds(5000));
  void close();
  bool connected() const { return fd_ >= 0; }
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
  std::string buffer_;
};

// hexapodd (or any program printing "listening on HOST:PORT") started on an
// ephemeral port; the port it printed.
std::optional<int> listening_port(ChildProcess& process, std::chrono::milliseconds timeout);

// A fresh directory under the build tree for a test's files.
std::string scratch_dir(const std::string& name);

}  // namespace hexapod::test
