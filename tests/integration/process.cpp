#include "process.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <charconv>
#include <filesystem>
#include <string_view>
#include <system_error>

namespace hexapod::test {

using Clock = std::chrono::steady_clock;

namespace {
int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left > 0 ? static_cast<int>(left) : 0;
}

// Pops one line (without its LF/CRLF) from `buffer`, if it holds a whole one.
std::optional<std::string> pop_line(std::string& buffer) {
  const auto nl = buffer.find('\n');
  if (nl == std::string::npos) return std::nullopt;
  std::string line = buffer.substr(0, nl);
  buffer.erase(0, nl + 1);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return line;
}

// Reads from `fd` into `buffer` until a line is whole or the deadline passes.
std::optional<std::string> read_line_from(int fd, std::string& buffer, Clock::time_point deadline) {
  for (;;) {
    if (auto line = pop_line(buffer)) return line;
    if (fd < 0) return std::nullopt;
    pollfd p{fd, POLLIN, 0};
    const int ready = ::poll(&p, 1, remaining_ms(deadline));
    if (ready <= 0) return std::nullopt;
    char chunk[4096];
    const ssize_t n = ::read(fd, chunk, sizeof chunk);
    if (n <= 0) return std::nullopt;
    buffer.append(chunk, static_cast<std::size_t>(n));
  }
}
}  // namespace

ChildProcess::ChildProcess(const std::string& program, const std::vector<std::string>& args,
                           const std::string& stderr_file) {
  int pipe_fds[2];
  if (::pipe2(pipe_fds, O_CLOEXEC) != 0) return;
  pid_ = ::fork();
  if (pid_ == 0) {
    ::dup2(pipe_fds[1], STDOUT_FILENO);
    if (!stderr_file.empty()) {
      const int err = ::open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (err >= 0) ::dup2(err, STDERR_FILENO);
    }
    std::vector<char*> argv;
    argv.push_back(const_cast<char*>(program.c_str()));
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execv(program.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(pipe_fds[1]);
  stdout_fd_ = pipe_fds[0];
}

ChildProcess::~ChildProcess() {
  if (running()) {
    ::kill(pid_, SIGKILL);
    wait(std::chrono::milliseconds(5000));
  }
  if (stdout_fd_ >= 0) ::close(stdout_fd_);
}

std::optional<std::string> ChildProcess::read_line(std::chrono::milliseconds timeout) {
  return read_line_from(stdout_fd_, buffer_, Clock::now() + timeout);
}

std::optional<std::string> ChildProcess::wait_for(const std::string& marker, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    auto line = read_line_from(stdout_fd_, buffer_, deadline);
    if (!line) return std::nullopt;
    if (line->find(marker) != std::string::npos) return line;
  }
  return std::nullopt;
}

void ChildProcess::signal(int sig) {
  if (pid_ > 0 && !exit_status_) ::kill(pid_, sig);
}

std::optional<int> ChildProcess::wait(std::chrono::milliseconds timeout) {
  if (exit_status_) return exit_status_;
  if (pid_ <= 0) return std::nullopt;
  const auto deadline = Clock::now() + timeout;
  do {
    int status = 0;
    const pid_t r = ::waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return exit_status_;
    }
    ::usleep(5000);
  } while (Clock::now() < deadline);
  return std::nullopt;
}

bool ChildProcess::running() {
  if (pid_ <= 0 || exit_status_) return false;
  return !wait(std::chrono::milliseconds(0)).has_value();
}

LineClient::~LineClient() { close(); }

LineClient::LineClient(LineClient&& other) noexcept : fd_(other.fd_), buffer_(std::move(other.buffer_)) {
  other.fd_ = -1;
}

bool LineClient::connect(int port, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<std::uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0) {
      int one = 1;
      ::setsockopt(fd_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
      return true;
    }
    ::close(fd_);
    fd_ = -1;
    ::usleep(20000);
  }
  return false;
}

bool LineClient::send_raw(const std::string& bytes) {
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return false;
    sent += static_cast<std::size_t>(n);
  }
  return true;
}

bool LineClient::send_line(const std::string& line) { return send_raw(line + "\n"); }

std::optional<std::string> LineClient::read_line(std::chrono::milliseconds timeout) {
  return read_line_from(fd_, buffer_, Clock::now() + timeout);
}

std::optional<std::string> LineClient::request(const std::string& line, std::chrono::milliseconds timeout) {
  if (!send_line(line)) return std::nullopt;
  const auto deadline = Clock::now() + timeout;
  for (;;) {
    auto reply = read_line_from(fd_, buffer_, deadline);
    if (!reply) return std::nullopt;
    if (reply->rfind("{\"event\"", 0) == 0 || reply->rfind("EVENT", 0) == 0) continue;
    return reply;
  }
}

void LineClient::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

std::optional<int> listening_port(ChildProcess& process, std::chrono::milliseconds timeout) {
  auto line = process.wait_for("listening", timeout);
  if (!line) return std::nullopt;
  // "... listening on 127.0.0.1:40123": the digits after the last ':'.
  std::string_view text = *line;
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.remove_suffix(1);
  const auto colon = text.rfind(':');
  if (colon == std::string_view::npos) return std::nullopt;
  int port = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data() + colon + 1, end, port);
  if (ec != std::errc{} || ptr != end || port <= 0) return std::nullopt;
  return port;
}

std::string scratch_dir(const std::string& name) {
  const auto dir = std::filesystem::path(HEXAPOD_BINARY_DIR) / "test-scratch" / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

}  // namespace hexapod::test
