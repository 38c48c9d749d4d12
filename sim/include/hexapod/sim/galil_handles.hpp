#pragma once
// The DMC-4080's handles as the emulator keeps them: the one pool of 8 (A-H) that TCP
// connections and UDP senders share, each handle's unfinished input line, and the
// output the controller sends a handle unasked: program messages and the data records
// DR streams. Transport-free and command-free: GalilEmulator parses the commands (IH,
// CF, CW, DR) and decides what goes where; this class keeps the queues and their limits.
//
// Output is kept as the pieces a UDP handle sends: each data record a datagram of its
// own, message text joined into one datagram up to kMessageDatagramBytes. A TCP handle
// takes the pieces joined (take_output).
#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "hexapod/sim/galil_assumptions.hpp"

namespace hexapod::sim {

// How the host reaches a handle: a TCP connection, or a UDP sender (address, port).
enum class GalilHandleKind { tcp, udp };

class GalilHandles {
 public:
  static constexpr int kCount = assumed::kHandles;  // A-H
  // Messages are joined into one datagram up to one Ethernet frame's UDP payload
  // (1500 - 20 IP - 8 UDP bytes); a longer message goes alone.
  static constexpr std::size_t kMessageDatagramBytes = 1472;
  // Bytes queued on a handle beyond which new messages and records are dropped: a slow
  // reader loses output, the emulator does not grow.
  static constexpr std::size_t kMaxOutputBytes = 1 << 20;
  static constexpr std::size_t kMaxPartialLine = 4096;  // bytes kept of a line with no CR yet

  // What a handle has received and not yet run.
  struct Input {
    std::string partial;       // bytes of a line not yet ended by CR (at most kMaxPartialLine)
    bool downloading = false;  // between DL and '\': lines go to the program, not the interpreter
  };

  // ---- The pool ----
  // Takes the lowest free handle (0 = A ... 7 = H); empty when all 8 are in use.
  std::optional<int> open(GalilHandleKind kind);
  // Frees the handle (its input and output are dropped); a DR stream to it stops.
  void close(int handle);
  bool is_open(int handle) const;
  std::optional<GalilHandleKind> kind(int handle) const;  // empty when the handle is not open
  // A command closed `handle` (IH): closes it and tells the listener, so that the
  // transport closes its TCP connection or forgets its UDP sender.
  void close_by_command(int handle);
  void on_closed_by_command(std::function<void(int handle)> listener) { closed_by_command_ = std::move(listener); }

  // The input state of an open handle (valid until it closes).
  Input& input(int handle) { return slots_[index(handle)].input; }

  // ---- Output ----
  // Message text (already encoded: CW's bit 7 applied) onto an open handle's queue.
  void push_text(int handle, std::string bytes);
  // A data record, a datagram of its own.
  void push_record(int handle, std::string bytes);
  bool output_full(int handle) const;  // more than kMaxOutputBytes waiting
  std::string take_output(int handle);                // all of it, joined; empties the queue
  std::vector<std::string> take_datagrams(int handle);  // as datagrams; empties the queue
  std::size_t output_size(int handle) const;

  // ---- DR: data records streamed to one handle ----
  // Streams to `handle` every `period_samples`, the first record due at `now`.
  void start_records(int handle, std::int64_t period_samples, std::int64_t now);
  void stop_records() { record_handle_.reset(); }
  std::optional<int> record_handle() const { return record_handle_; }
  // Queues a record from `encode()` (its bytes) for each period due by `now`. A stream
  // to a handle that closed stops; a full queue drops the record, not the schedule.
  template <class Encode>
  void stream_records(std::int64_t now, Encode&& encode) {
    if (!record_handle_) return;
    if (!is_open(*record_handle_)) {
      record_handle_.reset();
      return;
    }
    while (now >= next_record_sample_) {
      next_record_sample_ += record_period_samples_;
      if (output_full(*record_handle_)) continue;  // a slow reader loses records, not memory
      push_record(*record_handle_, encode());
    }
  }

 private:
  struct Slot {
    bool open = false;
    GalilHandleKind kind = GalilHandleKind::tcp;
    Input input;
    std::deque<std::string> output;    // unsolicited text and data records, in order: one datagram each on UDP
    bool output_ends_in_text = false;  // the last piece is message text (more text may join it)
    std::size_t output_bytes = 0;      // bytes in output
  };
  static std::size_t index(int handle) { return static_cast<std::size_t>(handle); }
  void clear_output(Slot& slot);

  std::array<Slot, kCount> slots_{};
  std::function<void(int)> closed_by_command_;
  std::optional<int> record_handle_;  // DR's handle; empty: not streaming
  std::int64_t record_period_samples_ = 0;
  std::int64_t next_record_sample_ = 0;
};

}  // namespace hexapod::sim
