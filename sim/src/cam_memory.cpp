#include "hexapod/sim/cam_memory.hpp"

#include <algorithm>
#include <cmath>

namespace hexapod::sim {

std::optional<std::int64_t> CamMemory::point(int index, int axis) const {
  if (index < 0 || index >= kTablePoints || axis < 0 || axis >= kRealAxes) return std::nullopt;
  return table_[static_cast<std::size_t>(index)][static_cast<std::size_t>(axis)];
}

void CamMemory::set_point(int index, int axis, std::int64_t steps) {
  shape_known_ = false;
  table_[static_cast<std::size_t>(index)][static_cast<std::size_t>(axis)] = steps;
}

void CamMemory::widen(int segment, std::int64_t width) {
  shape_known_ = false;
  widths_[static_cast<std::size_t>(segment)] = width;
}

int CamMemory::last_index() const {
  if (shape_known_) return last_index_;
  uniform_ = std::all_of(widths_.begin(), widths_.end(), [](std::int64_t w) { return w == 0; });
  const std::int64_t master_cycle = master ? cycle[static_cast<std::size_t>(*master)] : 0;
  int last = 0;
  if (master_cycle > 0) {
    // The table covers one master cycle.
    std::int64_t covered = 0;
    while (covered < master_cycle && last < kSegments) {
      const std::int64_t width = widths_[static_cast<std::size_t>(last)];
      covered += width > 0 ? width : std::max<std::int64_t>(interval, 1);
      ++last;
    }
  } else {
    for (int i = 0; i < kTablePoints; ++i) {
      for (const auto& entry : table_[static_cast<std::size_t>(i)]) {
        if (entry) last = i;
      }
    }
  }
  last_index_ = last;
  shape_known_ = true;
  return last;
}

double CamMemory::point_master(int index) const {
  (void)last_index();  // refreshes `uniform_`
  if (uniform_) return static_cast<double>(start) + static_cast<double>(index) * static_cast<double>(interval);
  double position = static_cast<double>(start);
  for (int i = 0; i < index && i < kSegments; ++i) {
    const std::int64_t width = widths_[static_cast<std::size_t>(i)];
    position += static_cast<double>(width > 0 ? width : interval);
  }
  return position;
}

double CamMemory::slave_target(int axis, double master_position) const {
  if (axis < 0 || axis >= kRealAxes || interval <= 0) return 0.0;
  const std::int64_t master_cycle = master ? cycle[static_cast<std::size_t>(*master)] : 0;
  double cycles = 0.0;
  double phase = master_position;
  if (master_cycle > 0) {
    cycles = std::floor(master_position / static_cast<double>(master_cycle));
    phase = master_position - cycles * static_cast<double>(master_cycle);
  }
  const auto value = [&](int i) {
    const auto& entry = table_[static_cast<std::size_t>(i)][static_cast<std::size_t>(axis)];
    return entry ? static_cast<double>(*entry) : 0.0;
  };
  const int last = last_index();
  double slave = 0.0;
  if (phase <= point_master(0)) {
    slave = value(0);
  } else if (phase >= point_master(last)) {
    slave = value(last);
  } else {
    // Uniform segments need no search; widened ones are walked.
    int segment = 0;
    if (uniform_) {
      segment = std::clamp(
          static_cast<int>(std::floor((phase - static_cast<double>(start)) / static_cast<double>(interval))), 0,
          last - 1);
    } else {
      while (segment < last - 1 && point_master(segment + 1) <= phase) ++segment;
    }
    const double x0 = point_master(segment);
    const double x1 = point_master(segment + 1);
    const double fraction = (phase - x0) / (x1 - x0);
    slave = value(segment) + (value(segment + 1) - value(segment)) * fraction;
  }
  return slave + cycles * static_cast<double>(signed_change(axis));
}

std::int64_t CamMemory::signed_change(int axis) const {
  if (axis < 0 || axis >= kRealAxes) return 0;
  const std::int64_t change = cycle[static_cast<std::size_t>(axis)];
  const int last = last_index();
  const auto& first_point = table_[0][static_cast<std::size_t>(axis)];
  const auto& last_point = table_[static_cast<std::size_t>(last)][static_cast<std::size_t>(axis)];
  // EM gives the size of the change; the table's own ends give its direction.
  const bool falling = first_point && last_point && *last_point < *first_point;
  return falling ? -change : change;
}

}  // namespace hexapod::sim
