#include "client_support.hpp"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace hexapod::test {

namespace {

using Clock = std::chrono::steady_clock;

int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left > 0 ? static_cast<int>(left) : 0;
}

std::vector<char*> argv_of(const std::string& program, const std::vector<std::string>& args) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(program.c_str()));
  for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  return argv;
}

// The clients read HEXAPOD_TOKEN; the tests say explicitly when they want one.
const bool kTokenVariableCleared = (::unsetenv("HEXAPOD_TOKEN"), true);

int status_of(int raw) { return WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw); }

std::vector<std::string> split(const std::string& text, const std::string& separator) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    const auto at = text.find(separator, start);
    std::string part = text.substr(start, at == std::string::npos ? std::string::npos : at - start);
    while (!part.empty() && part.front() == ' ') part.erase(0, 1);
    while (!part.empty() && part.back() == ' ') part.pop_back();
    if (!part.empty()) parts.push_back(part);
    if (at == std::string::npos) break;
    start = at + separator.size();
  }
  return parts;
}

std::vector<double> numbers_of(const std::string& line, char separator) {
  std::vector<double> values;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, separator)) {
    if (separator == ' ' && field.empty()) continue;
    values.push_back(std::strtod(field.c_str(), nullptr));
  }
  return values;
}

}  // namespace

ProgramRun run_program(const std::string& program, const std::vector<std::string>& args, const std::string& input,
                       std::chrono::milliseconds limit, const std::map<std::string, std::string>& environment) {
  (void)kTokenVariableCleared;
  ProgramRun run;
  // The child's environment is built here: between fork and exec only async-signal-safe calls.
  std::vector<std::string> variables;
  for (char** entry = environ; *entry != nullptr; ++entry) {
    const std::string variable = *entry;
    if (!environment.contains(variable.substr(0, variable.find('=')))) variables.push_back(variable);
  }
  for (const auto& [name, value] : environment) variables.push_back(name + "=" + value);
  std::vector<char*> envp;
  for (auto& variable : variables) envp.push_back(variable.data());
  envp.push_back(nullptr);
  auto argv = argv_of(program, args);
  int in_pipe[2], out_pipe[2], err_pipe[2];
  if (::pipe2(in_pipe, O_CLOEXEC) != 0 || ::pipe2(out_pipe, O_CLOEXEC) != 0 || ::pipe2(err_pipe, O_CLOEXEC) != 0) return run;
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::dup2(in_pipe[0], STDIN_FILENO);
    ::dup2(out_pipe[1], STDOUT_FILENO);
    ::dup2(err_pipe[1], STDERR_FILENO);
    ::execve(program.c_str(), argv.data(), envp.data());
    ::_exit(127);
  }
  ::close(in_pipe[0]);
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  // Small inputs only: the whole of it fits the pipe.
  if (!input.empty()) (void)!::write(in_pipe[1], input.data(), input.size());
  ::close(in_pipe[1]);
  const auto deadline = Clock::now() + limit;
  bool out_open = true, err_open = true;
  while ((out_open || err_open) && Clock::now() < deadline) {
    pollfd fds[2] = {{out_open ? out_pipe[0] : -1, POLLIN, 0}, {err_open ? err_pipe[0] : -1, POLLIN, 0}};
    if (::poll(fds, 2, remaining_ms(deadline)) <= 0) continue;
    char chunk[4096];
    for (int i = 0; i < 2; ++i) {
      if (!(fds[i].revents & (POLLIN | POLLHUP))) continue;
      const ssize_t n = ::read(fds[i].fd, chunk, sizeof chunk);
      if (n <= 0) {
        (i == 0 ? out_open : err_open) = false;
      } else {
        (i == 0 ? run.out : run.err).append(chunk, static_cast<std::size_t>(n));
      }
    }
  }
  ::close(out_pipe[0]);
  ::close(err_pipe[0]);
  int raw = 0;
  while (Clock::now() < deadline) {
    if (::waitpid(pid, &raw, WNOHANG) == pid) {
      run.status = status_of(raw);
      return run;
    }
    ::usleep(2000);
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &raw, 0);
  run.status = -1;
  return run;
}

PtyProgram::PtyProgram(const std::string& program, const std::vector<std::string>& args, const std::string& home,
                       int columns) {
  winsize size{};
  size.ws_row = 24;
  size.ws_col = static_cast<unsigned short>(columns);
  pid_ = ::forkpty(&fd_, nullptr, nullptr, &size);
  if (pid_ == 0) {
    ::setenv("HOME", home.c_str(), 1);
    ::setenv("TERM", "xterm", 1);
    auto argv = argv_of(program, args);
    ::execv(program.c_str(), argv.data());
    ::_exit(127);
  }
}

PtyProgram::~PtyProgram() {
  if (pid_ > 0 && !status_) {
    ::kill(pid_, SIGKILL);
    int raw = 0;
    ::waitpid(pid_, &raw, 0);
  }
  if (fd_ >= 0) ::close(fd_);
}

void PtyProgram::send(const std::string& keys) {
  if (fd_ >= 0) (void)!::write(fd_, keys.data(), keys.size());
}

bool PtyProgram::read_some(int timeout_ms) {
  if (fd_ < 0) return false;
  pollfd p{fd_, POLLIN, 0};
  if (::poll(&p, 1, timeout_ms) <= 0) return false;
  char chunk[4096];
  const ssize_t n = ::read(fd_, chunk, sizeof chunk);
  if (n <= 0) return false;  // EIO once the program has exited
  output_.append(chunk, static_cast<std::size_t>(n));
  return true;
}

bool PtyProgram::expect(const std::string& text, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    if (output_.find(text, mark_) != std::string::npos) return true;
    if (Clock::now() >= deadline) return false;
    if (!read_some(std::min(remaining_ms(deadline), 100)) && fd_ >= 0) {
      int raw = 0;
      if (!status_ && ::waitpid(pid_, &raw, WNOHANG) == pid_) status_ = status_of(raw);
      if (status_) {
        while (read_some(0)) {
        }
        return output_.find(text, mark_) != std::string::npos;
      }
    }
  }
}

void PtyProgram::drain(std::chrono::milliseconds duration) {
  const auto deadline = Clock::now() + duration;
  while (Clock::now() < deadline) read_some(std::min(remaining_ms(deadline), 50));
}

std::optional<int> PtyProgram::wait(std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (!status_ && Clock::now() < deadline) {
    read_some(20);
    int raw = 0;
    if (::waitpid(pid_, &raw, WNOHANG) == pid_) status_ = status_of(raw);
  }
  return status_;
}

void PtyProgram::signal(int sig) {
  if (pid_ > 0 && !status_) ::kill(pid_, sig);
}

double SpecScan::column(std::size_t row, const std::string& label) const {
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == label && row < rows.size() && i < rows[row].size()) return rows[row][i];
  return std::nan("");
}

SpecFile read_spec(const std::string& path) {
  SpecFile file;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("#S ", 0) == 0) {
      SpecScan scan;
      scan.number = std::atoi(line.c_str() + 3);
      const auto command = line.find("  ");
      scan.command = command == std::string::npos ? "" : line.substr(command + 2);
      file.scans.push_back(scan);
      continue;
    }
    if (file.scans.empty()) {
      if (!line.empty()) file.header.push_back(line);
      continue;
    }
    SpecScan& scan = file.scans.back();
    if (line.rfind("#L ", 0) == 0) {
      scan.labels = split(line.substr(3), "  ");
    } else if (line.rfind("#C ", 0) == 0) {
      scan.comments.push_back(line.substr(3));
    } else if (line.rfind("#P0 ", 0) == 0) {
      scan.start_positions = numbers_of(line.substr(4), ' ');
    } else if (!line.empty() && line[0] != '#') {
      scan.rows.push_back(numbers_of(line, ' '));
    }
  }
  return file;
}

double CsvFile::column(std::size_t row, const std::string& label) const {
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] == label && row < rows.size() && i < rows[row].size()) return rows[row][i];
  return std::nan("");
}

CsvFile read_csv(const std::string& path) {
  CsvFile file;
  std::ifstream in(path);
  std::string line;
  if (std::getline(in, line)) {
    std::istringstream header(line);
    for (std::string label; std::getline(header, label, ',');) file.labels.push_back(label);
  }
  while (std::getline(in, line))
    if (!line.empty()) file.rows.push_back(numbers_of(line, ','));
  return file;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  return lines;
}

}  // namespace hexapod::test
