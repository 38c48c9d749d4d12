// Fuzz target: the Galil reply reader and the binary data-record decoder
// (protocol/galil_reply.hpp, galil_record.hpp): what a controller, a broken cable or
// a wrong device on the controller's port may send to the daemon.
//
// The whole input is first decoded as a data record (QR/DR). Then it drives a
// GalilReplyReader: byte 0 chooses whether bit 7 marks unsolicited output (bit 0),
// how many binary replies are expected first (bits 1-2) and the chunk size in which
// the bytes arrive (bits 3-7); then one byte per expected binary reply gives its size
// (0-8: a record of that many axes, else the byte minus 9); the rest is the stream.
//
// Invariants beyond "no crash, no leak, no undefined behaviour":
// - a record that decodes re-encodes to exactly the bytes it came from, and decodes
//   again to the same record; a refusal has the status its bytes call for;
// - the reader never yields more text replies than the stream has ':' and '?'
//   bytes, nor more binary replies than were expected; every byte fed is accounted
//   for exactly once (a reply, unsolicited text, or still pending);
// - with bit 7 separation, no reply text and no unsolicited text has bit 7 set;
// - how the bytes are chunked does not change the replies;
// - parse_galil_numbers gives one finite number per field, or nothing.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_check.hpp"
#include "hexapod/protocol/galil_record.hpp"
#include "hexapod/protocol/galil_reply.hpp"

namespace {

using hexapod::protocol::GalilReply;
using hexapod::protocol::GalilReplyReader;
using hexapod::protocol::GalilRecordStatus;
namespace proto = hexapod::protocol;

void check_record(std::span<const std::uint8_t> bytes) {
  const auto decoded = proto::decode_galil_record(bytes);
  if (!decoded.ok()) {
    if (bytes.size() < 4) {
      FUZZ_CHECK(decoded.status == GalilRecordStatus::too_short, "fewer than 4 bytes not too_short");
    } else if ((bytes[0] & proto::kGalilHeaderAlways) == 0) {
      FUZZ_CHECK(decoded.status == GalilRecordStatus::bad_header, "header bit 7 clear but not bad_header");
    } else {
      FUZZ_CHECK(decoded.status == GalilRecordStatus::size_mismatch || decoded.status == GalilRecordStatus::too_short,
                 "refused with status " + std::string(proto::to_string(decoded.status)));
    }
    return;
  }
  const auto& record = decoded.record;
  FUZZ_CHECK(record.axes.size() <= static_cast<std::size_t>(proto::kGalilRecordMaxAxes), "more than 8 axes");
  FUZZ_CHECK(decoded.bytes_used == proto::galil_record_size(static_cast<int>(record.axes.size())),
             "size field and axis count disagree");
  FUZZ_CHECK(decoded.bytes_used <= bytes.size(), "decoded past the end of the input");
  const std::vector<std::uint8_t> encoded = proto::encode_galil_record(record);
  FUZZ_CHECK(encoded.size() == decoded.bytes_used &&
                 std::equal(encoded.begin(), encoded.end(), bytes.begin()),
             "a decoded record does not re-encode to its bytes");
  const auto again = proto::decode_galil_record(encoded);
  FUZZ_CHECK(again.ok() && again.record == record, "a re-encoded record decodes differently");
}

// A value reply as the Galil backend reads it: numbers, all finite, at most one per field.
void check_numbers(std::string_view text) {
  const auto numbers = proto::parse_galil_numbers(text);
  if (!numbers) return;
  std::size_t fields = 0;
  bool in_field = false;
  for (char c : text) {
    const bool separator = c == ' ' || c == ',' || c == '\t' || c == '\r' || c == '\n';
    if (!separator && !in_field) ++fields;
    in_field = !separator;
  }
  FUZZ_CHECK(numbers->size() == fields, "parse_galil_numbers gave " + std::to_string(numbers->size()) +
                                            " numbers for " + std::to_string(fields) + " fields");
  for (double v : *numbers) FUZZ_CHECK(std::isfinite(v), "parse_galil_numbers gave a non-finite number");
}

struct ReaderRun {
  std::vector<GalilReply> replies;
  std::string unsolicited;
  std::size_t pending = 0;
};

bool same_reply(const GalilReply& a, const GalilReply& b) {
  return a.kind == b.kind && a.text == b.text && a.bytes == b.bytes;
}

// Feeds `stream` in chunks of `chunk` bytes (0: all at once), taking every reply
// after each chunk, and checks the per-reply invariants.
ReaderRun run_reader(bool separate, const std::vector<std::size_t>& binary_sizes,
                     std::span<const std::uint8_t> stream, std::size_t chunk) {
  GalilReplyReader reader(separate);
  for (std::size_t size : binary_sizes) reader.expect_binary(size);
  ReaderRun run;
  std::size_t binary_left = binary_sizes.size();
  std::size_t consumed = 0;  // bytes that went into replies
  std::size_t fed = 0;
  const auto drain = [&] {
    while (true) {
      const bool binary_mode = binary_left > 0;
      auto reply = reader.next();
      if (!reply) break;
      if (binary_mode) {
        const std::size_t expected = binary_sizes[binary_sizes.size() - binary_left];
        --binary_left;
        // A record, or '?' instead of one (no bytes), or a record without ':' (rejected).
        FUZZ_CHECK(reply->kind == GalilReply::Kind::binary || reply->kind == GalilReply::Kind::rejected,
                   "an expected binary reply came back as text");
        FUZZ_CHECK(reply->bytes.size() == expected || (reply->kind == GalilReply::Kind::rejected && reply->bytes.empty()),
                   "a binary reply of the wrong size");
        consumed += reply->bytes.size() + 1;
        if (reply->kind == GalilReply::Kind::binary) check_record(reply->bytes);
      } else {
        FUZZ_CHECK(reply->kind != GalilReply::Kind::binary, "a binary reply nobody expected");
        FUZZ_CHECK(reply->bytes.empty(), "a text reply with binary bytes");
        if (reply->kind == GalilReply::Kind::value) {
          FUZZ_CHECK(reply->text.find("\r\n:") == std::string::npos, "a value reply holds its own terminator");
          // Empty text ("\r\n:" alone) is garbage the caller refuses; it is not framing.
          FUZZ_CHECK(reply->text.empty() || (reply->text[0] != ':' && reply->text[0] != '?'),
                     "a value reply that starts like another reply");
          if (separate) {
            for (unsigned char c : reply->text) FUZZ_CHECK(c < 0x80, "bit 7 set in a solicited reply");
          }
          check_numbers(reply->text);
          consumed += reply->text.size() + 3;
        } else {
          FUZZ_CHECK(reply->text.empty(), "a ':' or '?' reply with text");
          consumed += 1;
        }
      }
      run.replies.push_back(std::move(*reply));
    }
    run.unsolicited += reader.take_unsolicited();
    FUZZ_CHECK(fed == consumed + run.unsolicited.size() + reader.pending_bytes(),
               "bytes lost or counted twice: fed " + std::to_string(fed) + ", replies " + std::to_string(consumed) +
                   ", unsolicited " + std::to_string(run.unsolicited.size()) + ", pending " +
                   std::to_string(reader.pending_bytes()));
  };
  const std::size_t step = chunk == 0 ? stream.size() : chunk;
  for (std::size_t at = 0; at < stream.size(); at += step) {
    const auto part = stream.subspan(at, std::min(step, stream.size() - at));
    reader.feed(part);
    fed += part.size();
    drain();
  }
  drain();
  if (separate) {
    for (unsigned char c : run.unsolicited) FUZZ_CHECK(c < 0x80, "bit 7 left set in unsolicited text");
  } else {
    FUZZ_CHECK(run.unsolicited.empty(), "unsolicited text without separation");
  }
  run.pending = reader.pending_bytes();

  std::size_t terminators = 0;
  for (std::uint8_t b : stream) terminators += (b == ':' || b == '?') ? 1 : 0;
  // Expected binary replies come first; the rest each took a ':' or '?' of the stream.
  const std::size_t binary = std::min(run.replies.size(), binary_sizes.size());
  FUZZ_CHECK(run.replies.size() - binary <= terminators,
             std::to_string(run.replies.size() - binary) + " text replies from " + std::to_string(terminators) +
                 " terminators");
  return run;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> input(data, size);
  check_record(input);
  check_numbers(hexapod::fuzz::as_text(data, size));
  if (size == 0) return 0;

  const std::uint8_t control = input[0];
  const bool separate = (control & 0x01) != 0;
  const std::size_t binary_count = (control >> 1) & 0x03;
  const std::size_t chunk = control >> 3;  // 0-31 bytes, 0 = at once
  std::size_t at = 1;
  std::vector<std::size_t> binary_sizes;
  for (std::size_t i = 0; i < binary_count && at < size; ++i, ++at) {
    const std::uint8_t b = input[at];
    binary_sizes.push_back(b <= proto::kGalilRecordMaxAxes ? proto::galil_record_size(b) : b - 9u);
  }
  const auto stream = input.subspan(at);

  const ReaderRun whole = run_reader(separate, binary_sizes, stream, 0);
  if (chunk > 0) {
    const ReaderRun chunked = run_reader(separate, binary_sizes, stream, chunk);
    FUZZ_CHECK(chunked.replies.size() == whole.replies.size(), "chunking changed the number of replies");
    for (std::size_t i = 0; i < whole.replies.size(); ++i)
      FUZZ_CHECK(same_reply(whole.replies[i], chunked.replies[i]), "chunking changed reply " + std::to_string(i));
    FUZZ_CHECK(chunked.unsolicited == whole.unsolicited, "chunking changed the unsolicited text");
    FUZZ_CHECK(chunked.pending == whole.pending, "chunking changed what is left pending");
  }
  return 0;
}
