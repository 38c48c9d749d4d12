#include "hexapod/sim/galil_handles.hpp"

#include <iterator>
#include <utility>

namespace hexapod::sim {

std::optional<int> GalilHandles::open(GalilHandleKind kind) {
  for (int h = 0; h < kCount; ++h) {
    Slot& slot = slots_[index(h)];
    if (!slot.open) {
      slot = Slot{};
      slot.open = true;
      slot.kind = kind;
      return h;
    }
  }
  return std::nullopt;
}

void GalilHandles::close(int handle) {
  if (handle < 0 || handle >= kCount) return;
  slots_[index(handle)] = Slot{};
  if (record_handle_ == handle) record_handle_.reset();
}

bool GalilHandles::is_open(int handle) const { return handle >= 0 && handle < kCount && slots_[index(handle)].open; }

std::optional<GalilHandleKind> GalilHandles::kind(int handle) const {
  if (!is_open(handle)) return std::nullopt;
  return slots_[index(handle)].kind;
}

void GalilHandles::close_by_command(int handle) {
  close(handle);
  if (closed_by_command_) closed_by_command_(handle);
}

bool GalilHandles::output_full(int handle) const {
  return is_open(handle) && slots_[index(handle)].output_bytes > kMaxOutputBytes;
}

void GalilHandles::push_text(int handle, std::string bytes) {
  if (!is_open(handle) || bytes.empty() || output_full(handle)) return;
  Slot& slot = slots_[index(handle)];
  slot.output_bytes += bytes.size();
  if (slot.output_ends_in_text && slot.output.back().size() + bytes.size() <= kMessageDatagramBytes) {
    slot.output.back() += bytes;
  } else {
    slot.output.push_back(std::move(bytes));
    slot.output_ends_in_text = true;
  }
}

void GalilHandles::push_record(int handle, std::string bytes) {
  if (!is_open(handle) || output_full(handle)) return;
  Slot& slot = slots_[index(handle)];
  slot.output_bytes += bytes.size();
  slot.output.push_back(std::move(bytes));  // a datagram of its own on UDP
  slot.output_ends_in_text = false;
}

void GalilHandles::clear_output(Slot& slot) {
  slot.output.clear();
  slot.output_bytes = 0;
  slot.output_ends_in_text = false;
}

std::string GalilHandles::take_output(int handle) {
  if (!is_open(handle)) return {};
  Slot& slot = slots_[index(handle)];
  std::string out;
  out.reserve(slot.output_bytes);
  for (const std::string& piece : slot.output) out += piece;
  clear_output(slot);
  return out;
}

std::vector<std::string> GalilHandles::take_datagrams(int handle) {
  if (!is_open(handle)) return {};
  Slot& slot = slots_[index(handle)];
  std::vector<std::string> out(std::make_move_iterator(slot.output.begin()), std::make_move_iterator(slot.output.end()));
  clear_output(slot);
  return out;
}

std::size_t GalilHandles::output_size(int handle) const {
  return is_open(handle) ? slots_[index(handle)].output_bytes : 0;
}

void GalilHandles::start_records(int handle, std::int64_t period_samples, std::int64_t now) {
  record_handle_ = handle;
  record_period_samples_ = period_samples;
  next_record_sample_ = now;
}

}  // namespace hexapod::sim
