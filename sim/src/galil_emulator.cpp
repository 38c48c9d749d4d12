// The emulator's front: bytes to lines, lines to commands, a command to its handler, the
// replies' framing, and time. The handlers are in one file per family (galil_emulator.hpp).
#include "hexapod/sim/galil_emulator.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "galil_text.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_assumptions.hpp"
#include "hexapod/sim/galil_mnemonics.hpp"

namespace hexapod::sim {

using galil_text::is_upper;
using galil_text::trim;

GalilEmulator::GalilEmulator(Controller controller)
    : controller_(std::move(controller)),
      cw_(assumed::kPowerUpCw),
      cf_handle_(assumed::kPowerUpCfHandle == 'S' ? kSerialPort : assumed::kPowerUpCfHandle - 'A'),
      mg_decimals_(assumed::kMgDecimals) {}

// ---- Handles ------------------------------------------------------------------

std::optional<int> GalilEmulator::open_handle(HandleKind kind) { return handles_.open(kind); }
void GalilEmulator::close_handle(int handle) { handles_.close(handle); }
bool GalilEmulator::handle_open(int handle) const { return handles_.is_open(handle); }
std::optional<GalilEmulator::HandleKind> GalilEmulator::handle_kind(int handle) const { return handles_.kind(handle); }
void GalilEmulator::on_handle_closed(std::function<void(int handle)> listener) {
  handles_.on_closed_by_command(std::move(listener));
}
std::string GalilEmulator::take_output(int handle) { return handles_.take_output(handle); }
std::vector<std::string> GalilEmulator::take_datagrams(int handle) { return handles_.take_datagrams(handle); }
std::size_t GalilEmulator::output_size(int handle) const { return handles_.output_size(handle); }

void GalilEmulator::send_unsolicited(std::string_view text) {
  if (!handles_.is_open(cf_handle_) || text.empty()) return;
  std::string bytes;
  bytes.reserve(text.size());
  for (char c : text) bytes.push_back(cw_ == 1 ? static_cast<char>(static_cast<unsigned char>(c) | 0x80) : c);
  handles_.push_text(cf_handle_, std::move(bytes));
}

// ---- Bytes and lines ------------------------------------------------------------

void GalilEmulator::receive_download(GalilHandles::Input& input, char c, std::string& replies) {
  // Between DL and '\': each line is the program's, '\' ends the download.
  if (c == '\\') {
    program_.append_line(input.partial);
    input.partial.clear();
    input.downloading = false;
    program_.compile();
    replies.push_back(protocol::kGalilOk);
  } else if (c == '\r' || c == '\n') {
    program_.append_line(input.partial);
    input.partial.clear();
  } else if (input.partial.size() < GalilHandles::kMaxPartialLine) {
    input.partial.push_back(c);
  }
}

std::string GalilEmulator::receive(int handle, std::string_view bytes) {
  if (!handle_open(handle)) return {};
  std::string replies;
  for (char c : bytes) {
    GalilHandles::Input& input = handles_.input(handle);
    if (input.downloading) {
      receive_download(input, c, replies);
      continue;
    }
    if (c == '\n') continue;
    if (c == '\r') {
      const std::string line = std::move(input.partial);
      input.partial.clear();
      replies += execute_line(handle, line);
      // The line closed its own handle (IHS=>r): nothing more is read or answered on it.
      if (!handle_open(handle)) return {};
      continue;
    }
    if (input.partial.size() < GalilHandles::kMaxPartialLine) input.partial.push_back(c);
  }
  return replies;
}

std::string GalilEmulator::execute_line(int handle, std::string_view line) {
  const std::vector<std::string_view> commands = split_galil_commands(line);
  std::string out;
  if (line.size() > protocol::kGalilMaxLineLength) {
    // Nothing of an over-long line runs; each of its commands is answered '?'.
    error_code_ = assumed::kLineTooLongError;
    out.append(commands.size(), protocol::kGalilRejected);
    return out;
  }
  for (std::string_view command : commands) {
    const Reply reply = execute_command(handle, command, false);
    out += format_reply(reply);
    if (!reply.ok && !assumed::kContinueAfterError) break;
    if (handle >= 0 && !handle_open(handle)) break;  // it closed its own handle (IHS=>r): the rest is not run
  }
  return out;
}

std::string GalilEmulator::format_reply(const Reply& reply) const {
  if (!reply.ok) return std::string(1, protocol::kGalilRejected);
  if (reply.binary) return reply.text + protocol::kGalilOk;
  if (reply.text.empty()) return std::string(1, protocol::kGalilOk);
  return protocol::galil_value_reply(reply.text);
}

GalilEmulator::Reply GalilEmulator::reject(protocol::GalilError error) {
  error_code_ = protocol::galil_error_code(error);
  return Reply{false, {}, false};
}

// ---- Commands ---------------------------------------------------------------------

GalilEmulator::Handler GalilEmulator::find_handler(std::string_view name) {
  // The commands outside the families of galil_mnemonics.hpp, one handler each. The
  // flow commands only run in a program (galil_program.cpp); from a host they are refused.
  struct Entry {
    std::string_view name;
    Handler handler;
  };
  static constexpr std::array kHandlers = {
      Entry{"MG", &GalilEmulator::run_mg},           Entry{"TC", &GalilEmulator::run_tc},
      Entry{"AB", &GalilEmulator::run_ab},           Entry{"CN", &GalilEmulator::run_cn},
      Entry{"TM", &GalilEmulator::run_tm},           Entry{"WH", &GalilEmulator::run_wh},
      Entry{"QZ", &GalilEmulator::run_qz},           Entry{"QR", &GalilEmulator::run_qr},
      Entry{"DR", &GalilEmulator::run_dr},           Entry{"IH", &GalilEmulator::run_ih},
      Entry{"CF", &GalilEmulator::run_cf},           Entry{"CW", &GalilEmulator::run_cw},
      Entry{"EY", &GalilEmulator::run_ey},           Entry{"SB", &GalilEmulator::run_output_bit},
      Entry{"CB", &GalilEmulator::run_output_bit},   Entry{"OP", &GalilEmulator::run_op},
      Entry{"PV", &GalilEmulator::run_pv},           Entry{"DM", &GalilEmulator::run_array_command},
      Entry{"DA", &GalilEmulator::run_array_command}, Entry{"LA", &GalilEmulator::run_array_command},
      Entry{"LS", &GalilEmulator::run_ls},           Entry{"BP", &GalilEmulator::run_bp},
      Entry{"DL", &GalilEmulator::run_dl},           Entry{"XQ", &GalilEmulator::run_xq},
      Entry{"HX", &GalilEmulator::run_hx},           Entry{"EN", &GalilEmulator::run_program_only},
      Entry{"JP", &GalilEmulator::run_program_only}, Entry{"WT", &GalilEmulator::run_program_only},
      Entry{"AM", &GalilEmulator::run_program_only}, Entry{"JS", &GalilEmulator::run_program_only},
      Entry{"IF", &GalilEmulator::run_program_only}, Entry{"EL", &GalilEmulator::run_program_only},
      Entry{"RE", &GalilEmulator::run_program_only},
  };
  for (const Entry& entry : kHandlers) {
    if (is_mnemonic(name, entry.name)) return entry.handler;
  }
  return nullptr;
}

GalilEmulator::Reply GalilEmulator::execute_command(int handle, std::string_view raw, bool from_program) {
  std::string_view command = trim(raw);
  if (command.empty()) return Reply{};
  if (command == "\x12\x16") return Reply{true, std::string(assumed::kModel), false};
  if (command.size() >= 2 && is_upper(command[0]) && is_upper(command[1])) {
    const std::string_view name = command.substr(0, 2);
    const std::string_view args = command.substr(2);
    switch (galil_command_family(name)) {
      case GalilCommandFamily::axis_setting: return run_axis_setting(name, args);
      case GalilCommandFamily::axis_list:
        if (name == "ST" && trim(args).empty()) program_.halt_all();  // ST alone also halts programs
        return run_axis_list(name, args);
      case GalilCommandFamily::ecam: return run_ecam(name, args);
      case GalilCommandFamily::other: break;
    }
    if (const Handler handler = find_handler(name)) return (this->*handler)(Call{handle, name, trim(args), from_program});
  }
  if (command.front() == '\'' || command.substr(0, 3) == "REM" || command.substr(0, 2) == "NO") return Reply{};
  return run_variable(command);
}

// ---- What the program's threads reach ----------------------------------------------

std::optional<double> GalilEmulator::evaluate_expression(std::string_view expression) {
  const Value v = evaluate(expression);
  return v.ok ? std::optional<double>(v.number) : std::nullopt;
}

bool GalilEmulator::run_program_line_command(std::string_view command) {
  return execute_command(-1, command, true).ok;
}

bool GalilEmulator::program_running() const { return program_.running(); }

// ---- Time -------------------------------------------------------------------------

void GalilEmulator::advance_samples(std::int64_t samples) {
  for (std::int64_t i = 0; i < samples; ++i) {
    controller_.tick();
    if (program_.running()) program_.step(controller_, *this);
    if (handles_.record_handle()) stream_records();
  }
}

void GalilEmulator::advance(double seconds) {
  if (!(seconds > 0)) return;
  const double samples = seconds * Controller::kSamplesPerSecond + advance_remainder_;
  const double whole = std::floor(samples);
  advance_remainder_ = samples - whole;
  advance_samples(static_cast<std::int64_t>(whole));
}

}  // namespace hexapod::sim
