#pragma once
// The DMC-4080's program memory and its 8 threads: the lines DL downloads, compiled
// into commands and labels; XQ starts a thread at a label, HX halts it; each servo
// sample a running thread runs the commands its time budget allows. The interpreter
// itself runs the flow commands (IF/ELSE/ENDIF, JP, JS/EN/RE with arguments ^a..^h,
// WT, AM) and the automatic subroutines #CMDERR and #LIMSWI; every other command goes
// to the command set through GalilProgramHost (MG from a program is unsolicited there).
//
// The execution-time model: each command costs kCommandMicroseconds of controller
// time, a thread gets 1/1024 s per sample (at most two samples' worth saved up).
// Following ../shared/spec/galil-dmc.md; its open choices are in docs/galil.md.
#include <array>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hexapod/protocol/galil_errors.hpp"
#include "hexapod/sim/controller.hpp"

namespace hexapod::sim {

// What a running thread reaches outside the interpreter.
class GalilProgramHost {
 public:
  virtual ~GalilProgramHost() = default;
  // The value of an expression (with the running command's ^a..^h), or none.
  virtual std::optional<double> evaluate_expression(std::string_view expression) = 0;
  // Runs one command of the command set from a program; false when it was refused
  // (the command set has set TC).
  virtual bool run_program_line_command(std::string_view command) = 0;
  // Text for the CF handle (a program error's "?line text").
  virtual void send_unsolicited(std::string_view text) = 0;
  virtual void set_error_code(int code) = 0;  // TC
};

class GalilProgram {
 public:
  static constexpr int kThreads = 8;
  static constexpr std::size_t kMaxLines = 2000;  // lines kept of a download
  // The execution-time model of a DMC-4080 thread: one program command takes this long
  // (assumed; docs/galil.md, "The language": no published per-command figure was found
  // to check it against, so the benchmark compares with the thesis' measured times).
  static constexpr double kCommandMicroseconds = 40.0;
  // A subroutine's arguments ^a..^h.
  using Arguments = std::array<std::optional<double>, 8>;

  // ---- Program memory (DL, LS) ----
  void clear();                             // DL: an empty program
  void append_line(std::string_view line);  // one downloaded line (blanks trimmed; empty or beyond kMaxLines: dropped)
  void compile();                           // the commands and labels of the lines (after DL's '\')
  std::string listing() const;              // LS: "0 line\r\n1 line..." (" " when empty)
  const std::vector<std::string>& lines() const { return lines_; }

  // ---- Threads (XQ, HX; ST and AB halt them too) ----
  // Whether XQ can start at `label`: a label of the program ("#NAME"), or empty for the
  // first command (of a program that has one).
  bool has_entry(std::string_view label) const;
  // XQ: starts `thread` (0-7) afresh at `label` (as has_entry): undefined_label when it
  // cannot, number_out_of_range for a thread outside 0-7.
  GalilError start(std::string_view label, int thread);
  void halt(int thread);
  void halt_all();
  bool running() const;
  bool thread_running(int thread) const;

  // ---- Time ----
  // One servo sample of every running thread (and #LIMSWI when an axis stopped on a
  // limit switch since the last sample).
  void step(const Controller& controller, GalilProgramHost& host);

  // ---- What the host sees ----
  double js_return() const { return js_return_; }           // _JS: the value the last EN,,value returned
  std::int64_t error_line() const { return error_line_; }   // _ED: the program line of the last error
  std::int64_t commands_executed() const { return commands_executed_; }
  // ^a..^h of the subroutine the command a thread runs now is in; null between commands
  // (a host's command has none) and at a thread's top level.
  Arguments* current_arguments() { return current_arguments_; }
  const Arguments* current_arguments() const { return current_arguments_; }

 private:
  // A JS call (or an automatic subroutine, #CMDERR / #LIMSWI): where EN or RE returns,
  // and the arguments ^a..^h.
  struct Frame {
    std::size_t return_pc = 0;
    Arguments args{};
    bool error_handler = false;  // #CMDERR
  };
  struct Thread {
    bool running = false;
    std::size_t pc = 0;           // index into code_
    std::int64_t wait_until = 0;  // sample count
    AxisMask wait_motion = 0;
    std::vector<Frame> frames;
    double budget_us = 0;         // controller time left in this sample
  };
  // One command of the downloaded program, with its line for error reports.
  struct Command {
    std::size_t line = 0;
    std::string text;
  };
  // Everything one command of a thread needs.
  struct Context {
    int number;
    Thread& thread;
    const Command& command;
    const Controller& controller;
    GalilProgramHost& host;
  };

  std::optional<std::size_t> find_label(std::string_view label) const;
  void step_thread(int number, Thread& t, const Controller& controller, GalilProgramHost& host);
  void run_command(const Context& c);
  void run_return(const Context& c, std::string_view name, std::string_view args);
  void run_jump(const Context& c, std::string_view name, std::string_view args);
  void skip_block(Thread& t, bool to_else);
  bool call(Thread& t, std::string_view label, const std::vector<double>& args, std::size_t return_pc);
  void program_error(const Context& c);  // #CMDERR, or "?line text" and the thread halts
  void check_limit_subroutine(const Controller& controller);

  std::vector<std::string> lines_;
  std::vector<Command> code_;
  std::map<std::string, std::size_t, std::less<>> labels_;  // "#AUTO" -> index into code_
  std::array<Thread, kThreads> threads_{};
  Arguments* current_arguments_ = nullptr;
  double js_return_ = 0;
  std::int64_t error_line_ = -1;
  std::int64_t commands_executed_ = 0;
  std::array<StopCode, kRealAxes> limit_seen_{};
};

// Splits a line at `;` outside double quotes.
std::vector<std::string_view> split_galil_commands(std::string_view line);

}  // namespace hexapod::sim
