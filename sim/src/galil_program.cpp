#include "hexapod/sim/galil_program.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "galil_text.hpp"

namespace hexapod::sim {
namespace {

using galil_text::is_alnum;
using galil_text::split_top;
using galil_text::starts_with_word;
using galil_text::trim;

// "JS#L(a,b),cond" / "JP#L,cond": the label, its arguments' text and the condition's.
struct JumpTarget {
  std::string_view label, arguments, condition;
  bool ok = true;
};

// From `i` at an opening parenthesis: the index of its closing one (brackets nest too),
// or args.size() when it is not closed.
std::size_t closing_parenthesis(std::string_view args, std::size_t i) {
  int depth = 0;
  for (; i < args.size(); ++i) {
    if (args[i] == '(' || args[i] == '[') ++depth;
    if (args[i] == ')' || args[i] == ']') --depth;
    if (depth == 0) break;
  }
  return i;
}

JumpTarget parse_jump(std::string_view args) {
  JumpTarget out;
  std::size_t i = 0;
  while (i < args.size() && args[i] == ' ') ++i;
  const std::size_t start = i;
  if (i >= args.size() || args[i] != '#') return JumpTarget{{}, {}, {}, false};
  ++i;
  while (i < args.size() && is_alnum(args[i])) ++i;
  out.label = args.substr(start, i - start);
  if (i < args.size() && args[i] == '(') {
    const std::size_t open = i;
    i = closing_parenthesis(args, i);
    if (i >= args.size()) return JumpTarget{{}, {}, {}, false};
    out.arguments = args.substr(open + 1, i - open - 1);
    ++i;
  }
  while (i < args.size() && args[i] == ' ') ++i;
  if (i < args.size()) {
    if (args[i] != ',') return JumpTarget{{}, {}, {}, false};
    out.condition = trim(args.substr(i + 1));
  }
  return out;
}

}  // namespace

std::vector<std::string_view> split_galil_commands(std::string_view line) {
  std::vector<std::string_view> parts;
  bool quoted = false;
  std::size_t start = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    if (line[i] == '"') quoted = !quoted;
    if (!quoted && line[i] == ';') {
      parts.push_back(line.substr(start, i - start));
      start = i + 1;
    }
  }
  parts.push_back(line.substr(start));
  return parts;
}

// ---- Program memory -----------------------------------------------------------------

void GalilProgram::clear() {
  lines_.clear();
  compile();
}

void GalilProgram::append_line(std::string_view line) {
  line = trim(line);
  if (!line.empty() && lines_.size() < kMaxLines) lines_.emplace_back(line);
}

void GalilProgram::compile() {
  code_.clear();
  labels_.clear();
  for (std::size_t line = 0; line < lines_.size(); ++line) {
    const std::string_view text = trim(lines_[line]);
    if (text.empty() || text.front() == '\'' || text.substr(0, 3) == "REM") continue;
    for (std::string_view command : split_galil_commands(text)) {
      command = trim(command);
      if (command.empty()) continue;
      if (command.front() == '\'') break;  // a comment runs to the end of the line
      if (command.substr(0, 2) == "NO") continue;
      if (command.front() == '#') {
        std::size_t end = 1;
        while (end < command.size() && is_alnum(command[end])) ++end;
        labels_.emplace(std::string(command.substr(0, end)), code_.size());
        continue;
      }
      code_.push_back(Command{line, std::string(command)});
    }
  }
}

std::string GalilProgram::listing() const {
  std::string text;
  for (std::size_t i = 0; i < lines_.size(); ++i) {
    if (i > 0) text += "\r\n";
    text += fmt::format("{} {}", i, lines_[i]);
  }
  return text.empty() ? std::string(" ") : text;
}

std::optional<std::size_t> GalilProgram::find_label(std::string_view label) const {
  const auto it = labels_.find(trim(label));
  if (it == labels_.end()) return std::nullopt;
  return it->second;
}

// ---- Threads --------------------------------------------------------------------------

bool GalilProgram::has_entry(std::string_view label) const {
  label = trim(label);
  if (label.empty()) return !code_.empty();
  return label[0] == '#' && find_label(label).has_value();
}

GalilError GalilProgram::start(std::string_view label, int thread) {
  if (!has_entry(label)) return GalilError::undefined_label;
  if (thread < 0 || thread >= kThreads) return GalilError::number_out_of_range;
  Thread& t = threads_[static_cast<std::size_t>(thread)];
  t = Thread{};
  t.running = true;
  t.pc = trim(label).empty() ? 0 : *find_label(label);
  return GalilError::none;
}

void GalilProgram::halt(int thread) {
  if (thread >= 0 && thread < kThreads) threads_[static_cast<std::size_t>(thread)].running = false;
}

void GalilProgram::halt_all() {
  for (Thread& t : threads_) t.running = false;
}

bool GalilProgram::running() const {
  return std::any_of(threads_.begin(), threads_.end(), [](const Thread& t) { return t.running; });
}

bool GalilProgram::thread_running(int thread) const {
  return thread >= 0 && thread < kThreads && threads_[static_cast<std::size_t>(thread)].running;
}

// ---- Time -------------------------------------------------------------------------------

void GalilProgram::step(const Controller& controller, GalilProgramHost& host) {
  check_limit_subroutine(controller);
  for (std::size_t n = 0; n < threads_.size(); ++n) {
    if (threads_[n].running) step_thread(static_cast<int>(n), threads_[n], controller, host);
  }
}

void GalilProgram::step_thread(int number, Thread& t, const Controller& controller, GalilProgramHost& host) {
  // Each command costs kCommandMicroseconds; a sample gives 1/1024 s.
  t.budget_us = std::min(t.budget_us + 1e6 / Controller::kSamplesPerSecond, 2e6 / Controller::kSamplesPerSecond);
  while (t.running && t.budget_us >= kCommandMicroseconds) {
    if (t.wait_until > controller.sample_count()) break;
    if (t.wait_motion != 0) {
      if (controller.any_moving(t.wait_motion)) break;
      t.wait_motion = 0;
    }
    if (t.pc >= code_.size()) {
      t.running = false;
      break;
    }
    const Command& command = code_[t.pc++];
    t.budget_us -= kCommandMicroseconds;
    ++commands_executed_;
    // The command's ^a..^h are those of the subroutine it runs in, for this command only.
    current_arguments_ = t.frames.empty() ? nullptr : &t.frames.back().args;
    run_command(Context{number, t, command, controller, host});
    current_arguments_ = nullptr;
  }
  if (!t.running || t.wait_until > controller.sample_count() || t.wait_motion != 0) t.budget_us = 0;
}

bool GalilProgram::call(Thread& t, std::string_view label, const std::vector<double>& args, std::size_t return_pc) {
  const auto at = find_label(label);
  if (!at) return false;
  Frame frame;
  frame.return_pc = return_pc;
  for (std::size_t i = 0; i < args.size() && i < frame.args.size(); ++i) frame.args[i] = args[i];
  t.frames.push_back(frame);
  t.pc = *at;
  return true;
}

void GalilProgram::skip_block(Thread& t, bool to_else) {
  // From an IF whose condition is false (to its ELSE or ENDIF), or from an ELSE reached
  // at the end of the true branch (to its ENDIF); IFs in between nest.
  int depth = 0;
  for (std::size_t i = t.pc; i < code_.size(); ++i) {
    const std::string_view c = code_[i].text;
    if (starts_with_word(c, "ENDIF")) {
      if (depth == 0) {
        t.pc = i + 1;
        return;
      }
      --depth;
    } else if (starts_with_word(c, "ELSE")) {
      if (depth == 0 && to_else) {
        t.pc = i + 1;
        return;
      }
    } else if (c.substr(0, 2) == "IF" && (c.size() == 2 || c[2] == '(' || c[2] == ' ')) {
      ++depth;
    }
  }
  t.pc = code_.size();
}

void GalilProgram::program_error(const Context& c) {
  Thread& t = c.thread;
  error_line_ = static_cast<std::int64_t>(c.command.line);
  // #CMDERR, when the program has one, runs instead of halting (thread 0; Galil's
  // automatic subroutine); EN in it returns after the failing command (assumed).
  const bool in_handler =
      std::any_of(t.frames.begin(), t.frames.end(), [](const Frame& f) { return f.error_handler; });
  if (c.number == 0 && !in_handler && call(t, "#CMDERR", {}, t.pc)) {
    t.frames.back().error_handler = true;
    return;
  }
  c.host.send_unsolicited(fmt::format("?{} {}\r\n", c.command.line, lines_[c.command.line]));
  t.running = false;
}

void GalilProgram::check_limit_subroutine(const Controller& controller) {
  // #LIMSWI runs in thread 0, while it runs a program, when an axis stops on a limit
  // switch (Galil's automatic subroutine; it ends with RE).
  for (int a = 0; a < kRealAxes; ++a) {
    const StopCode code = controller.axis(a).stop_code;
    const bool on_limit = code == StopCode::forward_limit || code == StopCode::reverse_limit;
    const bool new_stop = on_limit && limit_seen_[static_cast<std::size_t>(a)] != code;
    limit_seen_[static_cast<std::size_t>(a)] = code;
    Thread& t = threads_[0];
    if (new_stop && t.running) (void)call(t, "#LIMSWI", {}, t.pc);
  }
}

// ---- The flow commands --------------------------------------------------------------

void GalilProgram::run_command(const Context& c) {
  const std::string_view text = c.command.text;
  Thread& t = c.thread;
  const std::string_view name = text.substr(0, std::min<std::size_t>(2, text.size()));
  const std::string_view args = trim(text.substr(name.size()));
  if (starts_with_word(text, "ENDIF")) return;
  if (starts_with_word(text, "ELSE")) return skip_block(t, false);
  if (name == "IF") {
    const auto condition = c.host.evaluate_expression(args);
    if (!condition) return program_error(c);
    if (*condition == 0) skip_block(t, true);
    return;
  }
  if (name == "EN" || name == "RE") return run_return(c, name, args);
  if (name == "JP" || name == "JS") return run_jump(c, name, args);
  if (name == "WT") {
    const auto ms = c.host.evaluate_expression(args);
    if (ms) t.wait_until = c.controller.sample_count() + std::llround(*ms / 1000.0 * Controller::kSamplesPerSecond);
    return;
  }
  if (name == "AM") {
    AxisMask mask = 0;
    for (char letter : args) {
      if (const auto a = axis_from_letter(letter)) mask = static_cast<AxisMask>(mask | axis_bit(*a));
    }
    t.wait_motion = mask == 0 ? kAllAxes : mask;
    return;
  }
  if (!c.host.run_program_line_command(text)) program_error(c);
}

void GalilProgram::run_return(const Context& c, std::string_view name, std::string_view args) {
  // EN ends the thread, or returns from a subroutine: EN,,value sets _JS.
  Thread& t = c.thread;
  if (t.frames.empty()) {
    t.running = false;
    return;
  }
  const auto fields = split_top(args, ',');
  if (name == "EN" && fields.size() >= 3 && !trim(fields[2]).empty()) {
    const auto v = c.host.evaluate_expression(fields[2]);
    if (!v) return program_error(c);
    js_return_ = *v;
  }
  t.pc = t.frames.back().return_pc;
  t.frames.pop_back();
}

void GalilProgram::run_jump(const Context& c, std::string_view name, std::string_view args) {
  Thread& t = c.thread;
  const JumpTarget target = parse_jump(args);
  if (!target.ok) return program_error(c);
  if (!target.condition.empty()) {
    const auto condition = c.host.evaluate_expression(target.condition);
    if (!condition) return program_error(c);
    if (*condition == 0) return;
  }
  if (name == "JP") {
    const auto at = find_label(target.label);
    if (!at) {
      c.host.set_error_code(protocol::galil_error_code(GalilError::undefined_label));
      return program_error(c);
    }
    t.pc = *at;
    return;
  }
  std::vector<double> values;
  if (!target.arguments.empty()) {
    for (std::string_view argument : split_top(target.arguments, ',')) {
      const auto v = c.host.evaluate_expression(argument);
      if (!v) return program_error(c);
      values.push_back(*v);
    }
  }
  if (values.size() > 8 || !call(t, target.label, values, t.pc)) {
    c.host.set_error_code(protocol::galil_error_code(GalilError::undefined_label));
    program_error(c);
  }
}

}  // namespace hexapod::sim
