#pragma once
// One axis' PVT buffer (PV, BT) and the motion it gives: segments queued by PV, run
// one servo sample at a time, each on the cubic that matches both end velocities.
// Pure maths: no plant, no command checks (Controller refuses what a DMC-4080 refuses).
//
// Units are the controller's: steps, steps/s, servo samples.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace hexapod::sim {

// One PV segment: the axis moves `distance` in `samples` servo samples, ending at
// `end_velocity`, on the cubic that matches both end velocities.
struct PvtSegment {
  std::int64_t distance = 0;      // steps, relative
  std::int64_t end_velocity = 0;  // steps/s
  int samples = 0;                // duration, 1-2048 servo samples
};

class PvtBuffer {
 public:
  explicit PvtBuffer(double sample_period) : sample_period_(sample_period) {}

  int buffered() const { return static_cast<int>(segments_.size() - next_); }  // not yet run
  bool end_marked() const { return end_marked_; }
  std::int64_t executed() const { return executed_; }  // _BT: segments run since BT

  void add(const PvtSegment& segment) { segments_.push_back(segment); }  // PVa=dp,v,t
  void mark_end() { end_marked_ = true; }                                // PVa=0,0,0
  // PVa=0,0,-1, and the end of a move: the next segments start a new one (_BT keeps its count).
  void clear();
  // BT: segments run by an earlier BT are gone; the move starts at `start_position`, at rest.
  void begin(double start_position);

  // One servo sample of the running move.
  struct Sample {
    enum class Outcome {
      running,       // position and velocity hold the reference
      done,          // ended at its end marker (position and velocity hold the last segment's end)
      buffer_empty,  // ran out of segments before the end marker
    } outcome = Outcome::running;
    bool moved = false;  // position and velocity were set this sample
    double position = 0;  // steps
    double velocity = 0;  // steps/s
  };
  Sample step();

 private:
  double sample_period_;
  std::vector<PvtSegment> segments_;
  std::size_t next_ = 0;
  bool end_marked_ = false;
  std::int64_t executed_ = 0;
  int sample_ = 0;  // samples run of the current segment
  double start_position_ = 0, start_velocity_ = 0;  // of the current segment
};

}  // namespace hexapod::sim
