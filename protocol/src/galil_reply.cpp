#include "hexapod/protocol/galil_reply.hpp"

#include <fmt/format.h>

#include <cctype>
#include <charconv>
#include <cmath>

namespace hexapod::protocol {

std::string galil_value_reply(std::string_view value) {
  std::string out;
  out.reserve(value.size() + 3);
  out.append(value);
  out.append(kGalilLineEnd);
  out.push_back(kGalilOk);
  return out;
}

std::string galil_format_number(double value, int decimals) {
  if (!std::isfinite(value)) value = 0.0;
  // Round first so that -0.00001 prints as " 0.0000", not "-0.0000".
  const double scale = std::pow(10.0, decimals);
  double rounded = std::round(value * scale) / scale;
  if (rounded == 0.0) rounded = 0.0;
  if (rounded < 0) return fmt::format("{:.{}f}", rounded, decimals);
  return fmt::format(" {:.{}f}", rounded, decimals);
}

std::string galil_format_integer(std::int64_t value) {
  if (value < 0) return fmt::format("{}", value);
  return fmt::format(" {}", value);
}

std::string galil_format_integers(std::span<const std::int64_t> values) {
  std::string out;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) out.push_back(',');
    out += galil_format_integer(values[i]);
  }
  return out;
}

std::string_view GalilReply::trimmed() const {
  std::string_view s = text;
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

std::optional<std::vector<double>> parse_galil_numbers(std::string_view text) {
  std::vector<double> values;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && (text[i] == ' ' || text[i] == ',' || text[i] == '\t' ||
                               text[i] == '\r' || text[i] == '\n')) {
      ++i;
    }
    if (i >= text.size()) break;
    std::size_t end = i;
    while (end < text.size() && text[end] != ' ' && text[end] != ',' && text[end] != '\t' &&
           text[end] != '\r' && text[end] != '\n') {
      ++end;
    }
    double value = 0;
    const char* first = text.data() + i;
    const char* last = text.data() + end;
    if (*first == '+' && last - first > 1 && first[1] != '-') ++first;
    auto [ptr, ec] = std::from_chars(first, last, value);
    // "nan" and "inf" parse, but no controller sends them: garbage, not a value.
    if (ec != std::errc() || ptr != last || !std::isfinite(value)) return std::nullopt;
    values.push_back(value);
    i = end;
  }
  return values;
}

void GalilReplyReader::feed(std::span<const std::uint8_t> bytes) {
  buffer_.insert(buffer_.end(), bytes.begin(), bytes.end());
}

void GalilReplyReader::feed(std::string_view bytes) {
  feed(std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
}

std::string GalilReplyReader::take_unsolicited() {
  std::string out;
  out.swap(unsolicited_);
  return out;
}

std::optional<GalilReply> GalilReplyReader::next() {
  // A pending binary reply takes its bytes raw: record bytes may have bit 7 set.
  if (!binary_expected_.empty()) {
    const std::size_t size = binary_expected_.front();
    // Unsolicited bytes before the record starts are still unsolicited; the record
    // begins with a byte that has bit 7 set too, so only a '?' can be told apart.
    if (!buffer_.empty() && buffer_.front() == static_cast<std::uint8_t>(kGalilRejected)) {
      buffer_.erase(buffer_.begin());
      binary_expected_.pop_front();
      return GalilReply{GalilReply::Kind::rejected, {}, {}};
    }
    if (buffer_.size() < size + 1) return std::nullopt;
    GalilReply reply;
    reply.kind = GalilReply::Kind::binary;
    reply.bytes.assign(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(size));
    // The terminator follows the record; anything else there is a framing error
    // that the caller sees as a rejected reply with the raw bytes kept.
    const bool terminated = buffer_[size] == static_cast<std::uint8_t>(kGalilOk);
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(size + 1));
    binary_expected_.pop_front();
    if (!terminated) reply.kind = GalilReply::Kind::rejected;
    return reply;
  }

  if (separate_unsolicited_) {
    std::vector<std::uint8_t> solicited;
    solicited.reserve(buffer_.size());
    for (std::uint8_t b : buffer_) {
      if (b & 0x80) {
        unsolicited_.push_back(static_cast<char>(b & 0x7f));
      } else {
        solicited.push_back(b);
      }
    }
    buffer_.swap(solicited);
  }
  if (buffer_.empty()) return std::nullopt;

  const auto take = [this](std::size_t count) { buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(count)); };
  if (buffer_.front() == static_cast<std::uint8_t>(kGalilOk)) {
    take(1);
    return GalilReply{GalilReply::Kind::ok, {}, {}};
  }
  if (buffer_.front() == static_cast<std::uint8_t>(kGalilRejected)) {
    take(1);
    return GalilReply{GalilReply::Kind::rejected, {}, {}};
  }
  // A value reply ends with CR LF followed by ':'; a ':' inside the text does not end it.
  for (std::size_t i = 0; i + 2 < buffer_.size(); ++i) {
    if (buffer_[i] == '\r' && buffer_[i + 1] == '\n' &&
        buffer_[i + 2] == static_cast<std::uint8_t>(kGalilOk)) {
      GalilReply reply;
      reply.kind = GalilReply::Kind::value;
      reply.text.assign(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(i));
      take(i + 3);
      return reply;
    }
  }
  return std::nullopt;
}

}  // namespace hexapod::protocol
