// The commands the emulator handles one by one (galil_emulator.cpp's table): the error
// code (TC), the controller's state and records (AB, CN, TM, QZ, QR), the handles and
// their output (WH, DR, IH, CF, CW), the digital outputs (SB, CB, OP) and the program
// memory (DL, XQ, HX, LS, BP).
#include <fmt/format.h>

#include <cmath>

#include "galil_text.hpp"
#include "hexapod/protocol/galil_record.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_assumptions.hpp"
#include "hexapod/sim/galil_emulator.hpp"

namespace hexapod::sim {

using galil_text::split_top;
using galil_text::trim;
using protocol::galil_format_integer;

// ---- Error code and controller state --------------------------------------------------

GalilEmulator::Reply GalilEmulator::run_tc(const Call& call) {
  const int code = error_code_;
  const std::string_view rest = call.args;
  if (rest.empty() || rest == "0" || rest == "?") {  // TC ? is TC0 (Galil's TC)
    error_code_ = 0;
    return Reply{true, galil_format_integer(code), false};
  }
  if (rest == "1") {
    error_code_ = 0;
    std::string text = galil_format_integer(code);
    if (code != 0) text += fmt::format(" {}", protocol::galil_error_text(static_cast<GalilError>(code)));
    return Reply{true, text, false};
  }
  return reject(GalilError::number_out_of_range);
}

GalilEmulator::Reply GalilEmulator::run_ab(const Call& call) {
  if (call.args.empty() || call.args == "0") {
    program_.halt_all();  // AB and AB0 abort the programs too; AB1 only the motion
  } else if (call.args != "1") {
    return reject(GalilError::number_out_of_range);
  }
  (void)controller_.abort_motion();
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_cn(const Call& call) {
  const auto fields = split_top(call.args, ',');
  if (call.args.empty()) return Reply{};
  if (trim(fields[0]) == "?") return Reply{true, galil_format_integer(controller_.limit_polarity()), false};
  const Value v = evaluate(fields[0]);
  if (!v.ok) return reject(GalilError::unrecognized_command);
  const Status s = controller_.set_limit_polarity(static_cast<int>(std::llround(v.number)));
  if (!s.ok()) return reject(s.error);
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_tm(const Call& call) {
  if (call.args == "?") return Reply{true, galil_format_integer(1000), false};
  const Value v = evaluate(call.args);
  if (!v.ok) return reject(GalilError::unrecognized_command);
  if (v.number != 1000) return reject(GalilError::number_out_of_range);  // the sample rate is fixed here
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_qz(const Call&) {
  return Reply{true,
               fmt::format(" {}, {}, {}, {}", assumed::kQzAxes, assumed::kQzGeneralBytes, assumed::kQzPlaneBytes,
                           assumed::kQzAxisBytes),
               false};
}

protocol::GalilDataRecord GalilEmulator::record_now() const {
  protocol::GalilDataRecord record = controller_.data_record();
  record.error_code = static_cast<std::uint8_t>(error_code_);
  return record;
}

void GalilEmulator::stream_records() {
  handles_.stream_records(controller_.sample_count(), [this] {
    const auto bytes = protocol::encode_galil_record(record_now());
    return std::string(bytes.begin(), bytes.end());
  });
}

GalilEmulator::Reply GalilEmulator::run_qr(const Call&) {
  protocol::GalilDataRecord record = record_now();  // with the threads' status (DR's records have none)
  for (int t = 0; t < GalilProgram::kThreads; ++t) {
    if (program_.thread_running(t)) record.thread_status = static_cast<std::uint8_t>(record.thread_status | (1u << t));
  }
  const auto bytes = protocol::encode_galil_record(record);
  return Reply{true, std::string(bytes.begin(), bytes.end()), true};
}

// ---- Handles and their output ------------------------------------------------------------

GalilEmulator::Reply GalilEmulator::run_wh(const Call& call) {
  if (call.handle < 0) return reject(GalilError::unrecognized_command);
  return Reply{true, fmt::format("IH{}", static_cast<char>('A' + call.handle)), false};
}

GalilEmulator::Reply GalilEmulator::run_dr(const Call& call) {
  const auto fields = split_top(call.args, ',');
  const Value period = evaluate(fields[0]);
  if (!period.ok) return reject(GalilError::unrecognized_command);
  if (period.number == 0) {
    handles_.stop_records();
    return Reply{};
  }
  if (period.number < assumed::kMinDrPeriodSamples || period.number > 30000) {
    return reject(GalilError::number_out_of_range);
  }
  int target = call.handle;
  if (fields.size() > 1) {
    const std::string_view h = trim(fields[1]);
    if (h.size() == 1 && h[0] >= 'A' && h[0] <= 'H') {
      target = h[0] - 'A';
    } else {
      const Value v = evaluate(h);
      if (!v.ok || v.number < 0 || v.number > 7) return reject(GalilError::number_out_of_range);
      target = static_cast<int>(v.number);
    }
  }
  if (target < 0) return reject(GalilError::number_out_of_range);
  // Galil's DR sends records only to a UDP handle (TC 133, "Handle must be UDP").
  if (handle_kind(target) != HandleKind::udp) return reject(GalilError::handle_must_be_udp);
  // The period in samples (Galil's DR); the first record goes at once.
  handles_.start_records(target, std::llround(period.number), controller_.sample_count());
  stream_records();
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_ih(const Call& call) {
  // Galil's IH (DMC-40x0 command reference): IHh=>r terminates handle h's connection
  // and frees it, IHS=>r the sender's, IHT=>r all but the sender's; r is -1 for UDP,
  // -2 for TCP, -3 for TCP with a reset. Opening a handle (IHh=ip<port>q, the
  // controller as a client) is not emulated.
  const std::string_view args = call.args;
  if (args.empty()) return reject(GalilError::unrecognized_command);
  const char which = args[0];
  std::string_view rest = trim(args.substr(1));
  if (rest.empty() || rest[0] != '=') return reject(GalilError::unrecognized_command);
  rest = trim(rest.substr(1));
  if (rest.empty() || rest[0] != '>') return reject(GalilError::unrecognized_command);
  const Value r = evaluate(rest.substr(1));
  if (!r.ok) return reject(GalilError::unrecognized_command);
  if (r.number != -1 && r.number != -2 && r.number != -3) return reject(GalilError::number_out_of_range);
  // r names the kind of connection closed; a handle of the other kind is refused (IHh,
  // IHS) or left open (IHT). Assumed: the documents name r by kind, not what a mismatch does.
  const HandleKind kind = r.number == -1 ? HandleKind::udp : HandleKind::tcp;
  const auto close_one = [&](int h) -> Reply {
    if (!handle_open(h)) return Reply{};  // a free handle: nothing to close (assumed)
    if (handle_kind(h) != kind) return reject(GalilError::number_out_of_range);
    handles_.close_by_command(h);
    return Reply{};
  };
  if (which == 'S') {
    if (call.handle < 0) return reject(GalilError::number_out_of_range);  // a program has no handle of its own
    return close_one(call.handle);
  }
  if (which == 'T') {
    for (int h = 0; h < assumed::kHandles; ++h) {
      if (h != call.handle && handle_kind(h) == kind) handles_.close_by_command(h);
    }
    return Reply{};
  }
  if (which >= 'A' && which <= 'H') return close_one(which - 'A');
  return reject(GalilError::unrecognized_command);
}

GalilEmulator::Reply GalilEmulator::run_cf(const Call& call) {
  const std::string_view rest = call.args;
  if (rest.size() == 1 && rest[0] >= 'A' && rest[0] <= 'H') {
    cf_handle_ = rest[0] - 'A';
    return Reply{};
  }
  if (rest == "S") {  // the serial port (not emulated: the output is dropped)
    cf_handle_ = kSerialPort;
    return Reply{};
  }
  if (rest == "?")
    return Reply{true, cf_handle_ == kSerialPort ? std::string("S") : std::string(1, static_cast<char>('A' + cf_handle_)), false};
  return reject(GalilError::number_out_of_range);
}

GalilEmulator::Reply GalilEmulator::run_cw(const Call& call) {
  const auto fields = split_top(call.args, ',');
  if (trim(fields[0]) == "?") return Reply{true, galil_format_integer(cw_), false};
  const Value v = evaluate(fields[0]);
  if (!v.ok) return reject(GalilError::unrecognized_command);
  if (v.number != 1 && v.number != 2) return reject(GalilError::number_out_of_range);
  cw_ = static_cast<int>(v.number);
  return Reply{};
}

// ---- Digital outputs ------------------------------------------------------------------

GalilEmulator::Reply GalilEmulator::run_output_bit(const Call& call) {
  // SB n / CB n: set / clear output n (Galil's command reference; EPICS motorGalil
  // drives brake outputs so).
  const Value v = evaluate(call.args);
  if (call.args.empty() || !v.ok) return reject(GalilError::unrecognized_command);
  const Status s = controller_.set_output(static_cast<int>(std::llround(v.number)), call.name == "SB");
  if (!s.ok()) return reject(s.error);
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_op(const Call& call) {
  // OP n: outputs 1-16 at once, bit 0 = output 1; OP ? (and _OP) reads it back.
  // Further fields address the extended I/O, which is not emulated.
  const auto fields = split_top(call.args, ',');
  if (call.args.empty()) return reject(GalilError::unrecognized_command);
  if (trim(fields[0]) == "?") return Reply{true, galil_format_integer(controller_.output_port()), false};
  for (std::size_t i = 1; i < fields.size(); ++i)
    if (!trim(fields[i]).empty()) return reject(GalilError::number_out_of_range);
  const Value v = evaluate(fields[0]);
  if (!v.ok) return reject(GalilError::unrecognized_command);
  const Status s = controller_.set_output_port(std::llround(v.number));
  if (!s.ok()) return reject(s.error);
  return Reply{};
}

// ---- Program memory and threads ----------------------------------------------------------

GalilEmulator::Reply GalilEmulator::run_ls(const Call&) { return Reply{true, program_.listing(), false}; }

// Burn: nothing outlives an emulator's power cycle (assumed).
GalilEmulator::Reply GalilEmulator::run_bp(const Call&) { return Reply{}; }

GalilEmulator::Reply GalilEmulator::run_dl(const Call& call) {
  if (call.handle < 0 || program_.running()) return reject(GalilError::not_valid_while_running);
  program_.clear();  // arrays and variables stay (DA and variables are the program's own business)
  handles_.input(call.handle).downloading = true;
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_xq(const Call& call) {
  // XQ #LABEL[,thread] (or XQ alone: from the first command, thread 0).
  const auto fields = split_top(call.args, ',');
  const std::string_view label = trim(fields[0]);
  if (!program_.has_entry(label)) return reject(GalilError::undefined_label);
  int thread = 0;
  if (fields.size() > 1) {
    const Value v = evaluate(fields[1]);
    if (!v.ok || v.number < 0 || v.number > 7) return reject(GalilError::number_out_of_range);
    thread = static_cast<int>(v.number);
  }
  const GalilError error = program_.start(label, thread);
  if (error != GalilError::none) return reject(error);
  return Reply{};
}

GalilEmulator::Reply GalilEmulator::run_hx(const Call& call) {
  if (call.args.empty()) {
    program_.halt_all();
    return Reply{};
  }
  const Value v = evaluate(call.args);
  if (!v.ok || v.number < 0 || v.number > 7) return reject(GalilError::number_out_of_range);
  program_.halt(static_cast<int>(v.number));
  return Reply{};
}

// EN, JP, JS, IF, ELSE, RE, WT, AM only mean something inside a program (galil_program.cpp
// runs them).
GalilEmulator::Reply GalilEmulator::run_program_only(const Call&) {
  return reject(GalilError::command_only_valid_from_program);
}

}  // namespace hexapod::sim
