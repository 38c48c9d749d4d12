#pragma once
// The DMC-4080 as its host sees it: the command interpreter on top of the
// controller model, with the controller's handles (one per TCP connection or UDP
// sender), its error code (TC), variables and arrays, the program memory and threads
// (DL/XQ) whose MG output is unsolicited, and data-record streaming (DR).
// Transport-free: bytes in, bytes out; galil_server.hpp puts it on TCP and UDP, tests
// call it directly.
//
// The rooms (docs/architecture.md, "The emulator's rooms"): the handle pool and its
// output queues are galil_handles.hpp, the program interpreter galil_program.hpp,
// expressions galil_expression.hpp; this class parses and runs the command set, its
// definitions in one file per family (galil_*commands.cpp, galil_variables.cpp,
// galil_message.cpp).
//
// Framing follows ../shared/spec/galil-dmc.md; the choices it leaves open are in
// galil_assumptions.hpp and docs/galil.md.
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hexapod/sim/controller.hpp"
#include "hexapod/sim/galil_handles.hpp"
#include "hexapod/sim/galil_program.hpp"

namespace hexapod::sim {

class GalilEmulator : private GalilProgramHost {
 public:
  explicit GalilEmulator(Controller controller);

  // ---- Handles (connections) ----
  // How the host reaches a handle: a TCP connection, or a UDP sender (address, port).
  // DR streams only to a UDP handle (Galil: TC 133 otherwise).
  using HandleKind = GalilHandleKind;
  // Takes the lowest free handle (0 = A ... 7 = H) from the one pool of 8 that TCP and
  // UDP share; empty when all 8 are in use.
  std::optional<int> open_handle(HandleKind kind = HandleKind::tcp);
  void close_handle(int handle);
  bool handle_open(int handle) const;
  std::optional<HandleKind> handle_kind(int handle) const;  // empty when the handle is not open
  // Called, with the handle, when a command closes one (IH...=>r), so that the transport
  // closes its TCP connection or forgets its UDP sender. Not called for close_handle.
  void on_handle_closed(std::function<void(int handle)> listener);

  // Bytes received on `handle`; returns the reply bytes to send back on it. Lines
  // end with CR (LF is ignored); a line may hold several `;`-separated commands.
  std::string receive(int handle, std::string_view bytes);
  // One command line without its CR; the replies of all its commands.
  std::string execute_line(int handle, std::string_view line);

  // Output waiting on `handle` besides replies: unsolicited messages (with bit 7
  // set under CW1) and streamed data records. Taking it empties the queue.
  std::string take_output(int handle);
  // The same output cut as a UDP handle sends it: each data record a datagram of its
  // own (the record's bytes, no terminator), the messages between two records (or since
  // the last take) joined into one of at most kMessageDatagramBytes.
  std::vector<std::string> take_datagrams(int handle);
  std::size_t output_size(int handle) const;
  // Messages are joined into one datagram up to one Ethernet frame's UDP payload
  // (1500 - 20 IP - 8 UDP bytes); a longer message goes alone.
  static constexpr std::size_t kMessageDatagramBytes = GalilHandles::kMessageDatagramBytes;

  // ---- Time ----
  // Runs the controller, program threads and DR streaming for `samples` servo samples.
  void advance_samples(std::int64_t samples);
  void advance(double seconds);

  // ---- State the host can see ----
  int error_code() const { return error_code_; }  // _TC
  std::optional<double> variable(const std::string& name) const;
  // As a program or a host would leave it (name=value); for a controller that starts
  // in a given state, e.g. homed in this power cycle.
  void define_variable(const std::string& name, double value);
  bool program_running() const;
  // Program commands the threads executed since power-up (each costs
  // kProgramCommandMicroseconds of controller time: the thread's execution-time model).
  std::int64_t program_commands_executed() const { return program_.commands_executed(); }
  // The execution-time model of a DMC-4080 thread (galil_program.hpp).
  static constexpr double kProgramCommandMicroseconds = GalilProgram::kCommandMicroseconds;
  // Array memory (DM): elements and arrays (assumed from the DMC-40x0's published 24000 / 30).
  static constexpr std::size_t kArrayElements = 24000;
  static constexpr std::size_t kArrays = 30;
  std::optional<double> array_element(const std::string& name, std::int64_t index) const;

  Controller& controller() { return controller_; }
  const Controller& controller() const { return controller_; }

 private:
  struct Reply {
    bool ok = true;
    std::string text;    // value reply text (before CR LF); empty = bare ':'
    bool binary = false;  // text holds raw bytes, answered without CR LF
  };
  struct Value {
    bool ok = false;
    double number = 0.0;
  };
  // One command of the set as its handler gets it.
  struct Call {
    int handle;             // the handle it came on; -1 from a program
    std::string_view name;  // the two-letter mnemonic
    std::string_view args;  // what follows it, blanks trimmed
    bool from_program;
  };
  using Handler = Reply (GalilEmulator::*)(const Call&);

  // ---- galil_emulator.cpp: lines, replies, dispatch, time ----
  Reply execute_command(int handle, std::string_view command, bool from_program);
  static Handler find_handler(std::string_view name);
  Reply reject(protocol::GalilError error);
  std::string format_reply(const Reply& reply) const;
  void receive_download(GalilHandles::Input& input, char c, std::string& replies);
  // GalilProgramHost: what the program's threads reach.
  std::optional<double> evaluate_expression(std::string_view expression) override;
  bool run_program_line_command(std::string_view command) override;
  void send_unsolicited(std::string_view text) override;
  void set_error_code(int code) override { error_code_ = code; }

  // ---- galil_variables.cpp: operands, variables, arrays (name=, DM, DA, LA) ----
  Value evaluate(std::string_view expression) const;
  std::optional<double> operand(std::string_view name) const;
  std::optional<double> axis_operand(std::string_view op, int axis) const;
  Reply run_variable(std::string_view command);
  Reply run_argument_assignment(char argument, std::string_view value);
  Reply run_array_element(std::string_view name, std::string_view value);
  Reply run_array_command(const Call& call);

  // ---- galil_message.cpp: MG ----
  Reply run_mg(const Call& call);
  Reply run_message(std::string_view args, std::string& out_text, bool& line_end);

  // ---- galil_axis_commands.cpp: per-axis settings, axis lists, PV ----
  Reply run_axis_setting(std::string_view name, std::string_view args);
  Reply run_axis_list(std::string_view name, std::string_view args);
  Reply run_pv(const Call& call);

  // ---- galil_ecam_commands.cpp: EA EM EP ET EC EB EG EQ EW, EY ----
  Reply run_ecam(std::string_view name, std::string_view args);
  Reply run_ecam_master(std::string_view args);
  Reply run_ecam_interval(std::string_view args);
  Reply run_ecam_counter(std::string_view args);
  Reply run_ecam_enable(std::string_view args);
  Reply run_ecam_widen(std::string_view args);
  Reply run_ecam_table(std::string_view args);
  Reply run_ecam_axes(std::string_view name, std::string_view args);
  Reply run_ey(const Call& call);
  bool evaluate_integer(std::string_view text, std::int64_t& out) const;

  // ---- galil_commands.cpp: the other commands, one handler each ----
  Reply run_tc(const Call& call);
  Reply run_ab(const Call& call);
  Reply run_cn(const Call& call);
  Reply run_tm(const Call& call);
  Reply run_wh(const Call& call);
  Reply run_qz(const Call& call);
  Reply run_qr(const Call& call);
  protocol::GalilDataRecord record_now() const;  // the data record with TC's code
  void stream_records();                          // DR's records due by now
  Reply run_dr(const Call& call);
  Reply run_ih(const Call& call);
  Reply run_cf(const Call& call);
  Reply run_cw(const Call& call);
  Reply run_output_bit(const Call& call);
  Reply run_op(const Call& call);
  Reply run_ls(const Call& call);
  Reply run_bp(const Call& call);
  Reply run_dl(const Call& call);
  Reply run_xq(const Call& call);
  Reply run_hx(const Call& call);
  Reply run_program_only(const Call& call);

  Controller controller_;
  GalilHandles handles_;
  GalilProgram program_;
  int error_code_ = 0;
  std::map<std::string, double> variables_;
  std::map<std::string, std::vector<double>, std::less<>> arrays_;
  int cw_ = 1;
  static constexpr int kSerialPort = -2;  // CF S: the serial port, not emulated
  int cf_handle_ = kSerialPort;
  int mg_decimals_ = 4;
  std::array<int, kControllerAxes> pv_last_samples_{};  // each axis' last PV t (a t left out reuses it)
  double advance_remainder_ = 0.0;
};

}  // namespace hexapod::sim
