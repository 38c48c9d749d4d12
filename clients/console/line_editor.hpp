#pragma once
// Line editing, history and completion for the interactive console, over
// libedit's readline-compatible callback interface: the console waits on the
// terminal and the daemon's socket together, so the prompt can show a state
// change while a person is typing.
#include <functional>
#include <string>
#include <vector>

namespace hexapod::console {

class LineEditor {
 public:
  // What may complete the word under the cursor, given the line before it.
  using Completer = std::function<std::vector<std::string>(const std::string& line_before_word, const std::string& word)>;

  // `history_file` empty: no history file. The history is read here, saved by save_history().
  LineEditor(std::string history_file, Completer completer);
  ~LineEditor();
  LineEditor(const LineEditor&) = delete;
  LineEditor& operator=(const LineEditor&) = delete;

  // Shows `prompt` and starts reading a line.
  void start(const std::string& prompt);
  // Replaces the prompt of the line being read and redraws it.
  void set_prompt(const std::string& prompt);
  // Stops reading (the terminal goes back to normal) so a command can print.
  void stop();

  enum class Input { pending, line, end };
  // Takes the characters the terminal holds; `line` is set when one is complete.
  Input feed(std::string& line);

  // Adds a line to the history (not blank, not the same as the last) and saves the file.
  void remember(const std::string& line);
  void save_history() const;

 private:
  std::string history_file_;
  bool active_ = false;
};

}  // namespace hexapod::console
