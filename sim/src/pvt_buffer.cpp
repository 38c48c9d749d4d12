#include "hexapod/sim/pvt_buffer.hpp"

namespace hexapod::sim {

void PvtBuffer::clear() {
  segments_.clear();
  next_ = 0;
  end_marked_ = false;
}

void PvtBuffer::begin(double start_position) {
  segments_.erase(segments_.begin(), segments_.begin() + static_cast<std::ptrdiff_t>(next_));
  next_ = 0;
  executed_ = 0;
  sample_ = 0;
  start_position_ = start_position;
  start_velocity_ = 0.0;
}

PvtBuffer::Sample PvtBuffer::step() {
  Sample out;
  if (next_ >= segments_.size()) {
    out.outcome = end_marked_ ? Sample::Outcome::done : Sample::Outcome::buffer_empty;
    return out;
  }
  const PvtSegment& segment = segments_[next_];
  ++sample_;
  const double dt = sample_period_;
  const double duration = segment.samples * dt;
  const double t = sample_ * dt;
  const double v0 = start_velocity_;
  const double v1 = static_cast<double>(segment.end_velocity);
  const double dp = static_cast<double>(segment.distance);
  // The cubic with p(0) = 0, p(T) = dp, p'(0) = v0, p'(T) = v1.
  const double c2 = (3.0 * dp - (2.0 * v0 + v1) * duration) / (duration * duration);
  const double c3 = (-2.0 * dp + (v0 + v1) * duration) / (duration * duration * duration);
  out.moved = true;
  if (sample_ >= segment.samples) {
    out.position = start_position_ + dp;
    out.velocity = v1;
    start_position_ = out.position;
    start_velocity_ = v1;
    sample_ = 0;
    ++next_;
    ++executed_;
    if (next_ >= segments_.size() && end_marked_) out.outcome = Sample::Outcome::done;
    return out;
  }
  out.position = start_position_ + v0 * t + c2 * t * t + c3 * t * t * t;
  out.velocity = v0 + 2.0 * c2 * t + 3.0 * c3 * t * t;
  return out;
}

}  // namespace hexapod::sim
