// Fuzz target: the DMC command interpreter of the Galil emulator
// (sim/galil_emulator.hpp), fed what a host may send to galil-sim: any bytes, in
// lines ended by CR. A line that starts with byte 0x01 is not sent: it advances the
// controller by 8 x (its second byte) servo samples (at most 16384 per input); one
// that starts with 0x02 switches to connection handle (second byte) % 3, opening it
// (handle C as a UDP sender's, so that DR streams; A and B are TCP ones); 0x03 closes
// that handle (as a dropped TCP connection does).
//
// Invariants beyond "no crash, no leak, no undefined behaviour":
// - every command of a line gets exactly one reply, in order, that the daemon's
//   GalilReplyReader parses with nothing left over (':' , '?', value CR LF ':', or
//   a QR record then ':'); a line over 80 characters is one '?' per command, TC 5;
//   a line that closes its own handle (IHS=>r) is answered with nothing;
// - a line whose last command is refused leaves a non-zero TC;
// - every QR reply and every DR record decodes as an 8-axis record that re-encodes
//   to the same bytes;
// - what a handle queues stays bounded.
// The framing check is skipped for lines with a string ("..."), whose MG output may
// itself look like a terminator, and from the first DL on (downloaded lines are not
// answered line by line).
#include <algorithm>
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>

#include "fuzz_check.hpp"
#include "hexapod/config/hexapod_config.hpp"
#include "hexapod/protocol/galil_record.hpp"
#include "hexapod/protocol/galil_reply.hpp"
#include "hexapod/sim/galil_emulator.hpp"

namespace {

namespace proto = hexapod::protocol;
using hexapod::sim::GalilEmulator;

constexpr std::size_t kRecordBytes = proto::galil_record_size(proto::kGalilRecordMaxAxes);
constexpr std::int64_t kMaxSamplesPerInput = 16384;
constexpr std::size_t kMaxPartialLine = 4096;          // GalilHandles::kMaxPartialLine: this much of a line is kept
constexpr std::size_t kOutputBound = (1u << 20) + 8192;  // its per-handle queue bound plus one last message

const hexapod::config::HexapodConfig& m3() {
  static const hexapod::config::HexapodConfig config = [] {
    auto loaded = hexapod::config::load_hexapod_config(HEXAPOD_SOURCE_DIR "/config/m3.json");
    if (!loaded.ok()) throw std::runtime_error(loaded.error);
    return *loaded.config;
  }();
  return config;
}

void check_record(std::string_view bytes) {
  const std::span<const std::uint8_t> span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  const auto decoded = proto::decode_galil_record(span);
  FUZZ_CHECK(decoded.ok() && decoded.record.axes.size() == static_cast<std::size_t>(proto::kGalilRecordMaxAxes),
             "a record from the emulator does not decode: " + std::string(proto::to_string(decoded.status)));
  const auto encoded = proto::encode_galil_record(decoded.record);
  FUZZ_CHECK(std::string_view(reinterpret_cast<const char*>(encoded.data()), encoded.size()) == bytes,
             "an emulator record does not re-encode to its bytes");
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// The replies to one line sent outside a download, command by command.
void check_framing(const GalilEmulator& emulator, std::string_view sent, const std::string& reply) {
  // What the interpreter sees of the line: LF dropped, at most kMaxPartialLine bytes.
  std::string line;
  for (char c : sent)
    if (c != '\n' && line.size() < kMaxPartialLine) line.push_back(c);
  const auto commands = hexapod::sim::split_galil_commands(line);
  if (line.size() > proto::kGalilMaxLineLength) {
    FUZZ_CHECK(reply == std::string(commands.size(), proto::kGalilRejected),
               "an over-long line was not refused command by command: " + reply);
    FUZZ_CHECK(emulator.error_code() == 5, "an over-long line did not set TC 5");
    return;
  }
  proto::GalilReplyReader reader(false);
  reader.feed(reply);
  std::optional<proto::GalilReply> last;
  for (std::string_view command : commands) {
    const bool qr = trim(command).substr(0, 2) == "QR";
    if (qr) reader.expect_binary(kRecordBytes);
    last = reader.next();
    FUZZ_CHECK(last.has_value(), "command '" + std::string(command) + "' of line '" + line + "' got no reply: " + reply);
    FUZZ_CHECK(qr == (last->kind == proto::GalilReply::Kind::binary), "QR without a record, or a record without QR");
    if (qr) check_record(std::string_view(reinterpret_cast<const char*>(last->bytes.data()), last->bytes.size()));
  }
  FUZZ_CHECK(reader.pending_bytes() == 0 && !reader.next(),
             "more replies than commands to line '" + line + "': " + reply);
  if (last && !last->ok()) FUZZ_CHECK(emulator.error_code() != 0, "a refusal left TC at 0 after '" + line + "'");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  GalilEmulator emulator{hexapod::sim::Controller(hexapod::sim::Plant(m3()))};
  int handle = *emulator.open_handle();
  bool downloaded = false;  // a DL was sent: lines may be program text from now on
  bool programs = false;    // an XQ was sent: handles may hold unsolicited text
  std::int64_t samples_left = kMaxSamplesPerInput;

  const std::string_view input = hexapod::fuzz::as_text(data, size);
  std::size_t start = 0;
  while (start < input.size()) {
    std::size_t end = input.find('\r', start);
    const bool ended = end != std::string_view::npos;
    if (!ended) end = input.size();
    const std::string_view line = input.substr(start, end - start);
    start = end + 1;

    if (!line.empty() && line[0] == '\x01') {
      const std::int64_t samples = std::min<std::int64_t>(
          samples_left, 8 * (line.size() > 1 ? static_cast<unsigned char>(line[1]) : 1));
      samples_left -= samples;
      emulator.advance_samples(samples);
    } else if (!line.empty() && line[0] == '\x02') {
      const int wanted = line.size() > 1 ? static_cast<unsigned char>(line[1]) % 3 : 0;
      while (!emulator.handle_open(wanted)) {
        int lowest_free = 0;
        while (emulator.handle_open(lowest_free)) ++lowest_free;
        const auto kind = lowest_free == 2 ? GalilEmulator::HandleKind::udp : GalilEmulator::HandleKind::tcp;
        if (!emulator.open_handle(kind)) break;
      }
      handle = wanted;
    } else if (!line.empty() && line[0] == '\x03') {
      emulator.close_handle(line.size() > 1 ? static_cast<unsigned char>(line[1]) % 3 : handle);
    } else {
      downloaded = downloaded || line.find("DL") != std::string_view::npos;
      programs = programs || line.find("XQ") != std::string_view::npos;
      std::string bytes(line);
      if (ended) bytes.push_back('\r');
      const bool open = emulator.handle_open(handle);
      const std::string reply = emulator.receive(handle, bytes);
      if (!open) {
        FUZZ_CHECK(reply.empty(), "a closed handle answered");
      } else if (!emulator.handle_open(handle)) {
        FUZZ_CHECK(reply.empty(), "a handle that closed itself (IHS=>r) answered");
      } else if (!downloaded) {
        if (ended && line.find('"') == std::string_view::npos) check_framing(emulator, line, reply);
        if (!ended) FUZZ_CHECK(reply.empty(), "a line without CR was answered");
      }
    }

    for (int h = 0; h < 3; ++h) {
      FUZZ_CHECK(emulator.output_size(h) <= kOutputBound, "handle output grows without bound");
      if (programs) continue;
      // Without programs a handle's output is DR records only.
      const std::string out = emulator.take_output(h);
      FUZZ_CHECK(out.size() % kRecordBytes == 0, "DR output of " + std::to_string(out.size()) + " bytes is not whole records");
      for (std::size_t at = 0; at < out.size(); at += kRecordBytes)
        check_record(std::string_view(out).substr(at, kRecordBytes));
    }
  }
  return 0;
}
