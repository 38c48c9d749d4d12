#pragma once
// Galil DMC reply framing, both ways.
//
// A command without data answers `:`; one with data answers the value text, CR LF,
// then `:`; a rejected command answers `?`. Data replies start with a space.
// Unsolicited output (program MG, runtime errors) may share the stream: with `CW1`
// every unsolicited byte has bit 7 set, which is how GalilReplyReader separates it.
// A binary reply (QR) is the record's bytes followed by `:`; the reader must be told
// to expect it, since its bytes may have bit 7 set.
#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace hexapod::protocol {

inline constexpr char kGalilOk = ':';
inline constexpr char kGalilRejected = '?';
inline constexpr std::string_view kGalilLineEnd = "\r\n";
inline constexpr std::size_t kGalilMaxLineLength = 80;  // characters before the CR

// ---- Formatting (controller side) -------------------------------------------

// "<value>\r\n:".
std::string galil_value_reply(std::string_view value);
// A number as MG prints it with `decimals` digits: " 500.0000", "-1.2500".
std::string galil_format_number(double value, int decimals = 4);
// An integer as TP/TD print it: " 1000", "-5".
std::string galil_format_integer(std::int64_t value);
// Several integers, comma separated as TP for several axes: " 1, 2,-3".
std::string galil_format_integers(std::span<const std::int64_t> values);

// ---- Parsing (client side) --------------------------------------------------

struct GalilReply {
  enum class Kind { ok, value, rejected, binary };
  Kind kind = Kind::ok;
  std::string text;                 // value replies: the text before CR LF, leading space kept
  std::vector<std::uint8_t> bytes;  // binary replies: the record, without the final ':'
  bool ok() const { return kind != Kind::rejected; }
  std::string_view trimmed() const;  // text without surrounding spaces
};

// Numbers of a value reply: " 1, 2,-3" or " 1.0000 2.0000" -> {1, 2, -3}.
// Empty when any field is not a finite number ("nan", "inf" and overflows included).
std::optional<std::vector<double>> parse_galil_numbers(std::string_view text);

class GalilReplyReader {
 public:
  // With `separate_unsolicited` (the controller in CW1), bytes with bit 7 set are
  // unsolicited output: they are collected apart, with bit 7 cleared.
  explicit GalilReplyReader(bool separate_unsolicited = true)
      : separate_unsolicited_(separate_unsolicited) {}

  void feed(std::span<const std::uint8_t> bytes);
  void feed(std::string_view bytes);

  // The reply to the next command sent is `size` binary bytes, then ':'.
  void expect_binary(std::size_t size) { binary_expected_.push_back(size); }

  // The next complete reply, in command order; empty until one is complete.
  std::optional<GalilReply> next();

  // Unsolicited text received so far (bit 7 cleared), and forget it.
  std::string take_unsolicited();

  // Bytes received but not yet part of a complete reply.
  std::size_t pending_bytes() const { return buffer_.size(); }

 private:
  bool separate_unsolicited_;
  std::vector<std::uint8_t> buffer_;
  std::deque<std::size_t> binary_expected_;
  std::string unsolicited_;
};

}  // namespace hexapod::protocol
