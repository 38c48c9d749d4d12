#include "line_editor.hpp"

#include <cstdio>
#include <cstdlib>
#include <cstring>
// libedit's readline-compatible API (pkg-config libedit: -I/usr/include/editline).
#include <readline.h>

namespace hexapod::console {

namespace {

// libedit calls back plain C functions: the one editor's state lives here.
LineEditor::Completer g_completer;
std::vector<std::string> g_matches;
std::string g_completed_line;
bool g_have_line = false;
bool g_ended = false;

void on_line(char* line) {
  if (line == nullptr) {
    g_ended = true;
    return;
  }
  g_completed_line = line;
  g_have_line = true;
  std::free(line);
}

// The n-th candidate for `text` (libedit asks with state 0, 1, ... until null).
char* next_match(const char* text, int state) {
  static std::size_t index = 0;
  if (state == 0) index = 0;
  const std::size_t length = std::strlen(text);
  while (index < g_matches.size()) {
    const std::string& candidate = g_matches[index++];
    if (candidate.compare(0, length, text) == 0) return ::strdup(candidate.c_str());
  }
  return nullptr;
}

char** complete(const char* text, int start, int) {
  const std::string before(rl_line_buffer, static_cast<std::size_t>(start));
  g_matches = g_completer ? g_completer(before, text) : std::vector<std::string>{};
  // "x=" waits for its value: no space after it.
  bool all_pairs = !g_matches.empty();
  for (const auto& m : g_matches)
    if (m.empty() || m.back() != '=') all_pairs = false;
  rl_completion_append_character = all_pairs ? '\0' : ' ';
  rl_attempted_completion_over = 1;
  return rl_completion_matches(text, next_match);
}

// Never file names: an empty list when nothing of ours matches.
char* no_match(const char*, int) { return nullptr; }

}  // namespace

LineEditor::LineEditor(std::string history_file, Completer completer) : history_file_(std::move(history_file)) {
  g_completer = std::move(completer);
  rl_readline_name = "hexapod-console";
  rl_initialize();
  rl_attempted_completion_function = complete;
  rl_completion_entry_function = no_match;
  rl_basic_word_break_characters = " \t";
  rl_completer_word_break_characters = const_cast<char*>(" \t");
  using_history();
  stifle_history(2000);
  if (!history_file_.empty()) read_history(history_file_.c_str());
}

LineEditor::~LineEditor() {
  stop();
  save_history();
  g_completer = nullptr;
}

void LineEditor::start(const std::string& prompt) {
  g_have_line = false;
  g_ended = false;
  rl_callback_handler_install(prompt.c_str(), on_line);
  active_ = true;
}

void LineEditor::set_prompt(const std::string& prompt) {
  if (!active_) return;
  rl_set_prompt(prompt.c_str());
  // libedit redraws after what is on the line: clear it first.
  std::fputs("\r\033[K", stdout);
  std::fflush(stdout);
  rl_forced_update_display();
}

void LineEditor::stop() {
  if (!active_) return;
  rl_callback_handler_remove();
  active_ = false;
}

LineEditor::Input LineEditor::feed(std::string& line) {
  if (!active_) return Input::pending;
  rl_callback_read_char();
  if (g_ended) {
    g_ended = false;
    stop();
    return Input::end;
  }
  if (g_have_line) {
    g_have_line = false;
    line = g_completed_line;
    stop();
    return Input::line;
  }
  return Input::pending;
}

void LineEditor::remember(const std::string& line) {
  if (line.find_first_not_of(" \t") == std::string::npos) return;
  if (history_length > 0) {
    const HIST_ENTRY* last = history_get(history_base + history_length - 1);
    if (last != nullptr && last->line != nullptr && line == last->line) return;
  }
  add_history(line.c_str());
  save_history();
}

void LineEditor::save_history() const {
  if (!history_file_.empty()) write_history(history_file_.c_str());
}

}  // namespace hexapod::console
