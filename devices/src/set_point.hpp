#pragma once
// The hexapod device's set point and frames: where the user last asked the platform to
// be (a platform pose about the pivot, frames.hpp), the user and object frames the
// axes are read in, and the bookkeeping that keeps both in step with the platform: the
// pivot the estimator must solve about, the frames' epoch, and a pending reconciliation
// with the measured pose. A plain part, called with the device mutex held.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <utility>

#include "command_args.hpp"
#include "device_values.hpp"
#include "hexapod/devices/user_limits.hpp"
#include "hexapod/kinematics/frames.hpp"

namespace hexapod::dev {

class SetPoint {
 public:
  explicit SetPoint(const kin::Vec3& configured_pivot) : frames_(pivot_frames(configured_pivot)) {}

  const Pose& pose() const { return pose_; }  // about pivot(): the platform's place, not the axes
  bool known() const { return known_; }
  void set(const Pose& about_pivot) {
    pose_ = about_pivot;
    known_ = true;
  }

  const kin::Frames& frames() const { return frames_; }  // U in M, O in P: the axes are the pose of O in U
  kin::Vec3 pivot() const { return frames_.pivot(); }
  Pose axes_of(const Pose& about_pivot) const { return kin::axes_from_platform(frames_, about_pivot); }
  Pose platform_of(const Pose& axes) const { return kin::platform_from_axes(frames_, axes); }
  // A pose about another pivot (the plant's, a stored position's) as a pose about ours.
  Pose about_our_pivot(const Pose& pose, const kin::Vec3& its_pivot) const {
    return kin::pose_about(kin::platform_in_machine(pose, its_pivot), pivot());
  }
  // The platform pose an axis request asks for: from `base`'s axes (absolute) or adding
  // to them (relative, in the user or the object frame).
  Pose target_of(const AxisRequest& request, const Pose& base) const;

  // One frame as the properties file restores it, before the first estimate.
  void restore_frame(bool user, const Pose& frame);
  // New frames, at rest: the set point and `estimate_pose` are the same place of the
  // platform about the new pivot; then `persist`; on its failure everything is as it
  // was and the failure returned.
  Status change_frames(const kin::Frames& next, Pose& estimate_pose, const std::function<Status()>& persist);

  // Counts frame changes: an estimate solved about the pivot before one is not published.
  std::uint64_t frames_epoch() const { return frames_epoch_; }
  // The pivot the estimator must solve about from now on, once (worker's next cycle).
  std::optional<kin::Vec3> take_pending_pivot() { return std::exchange(pending_pivot_, std::nullopt); }

  // A set point is the user's last request, valid only while it agrees with the
  // platform: an axis whose measured value is beyond `tolerance` (internal units) from
  // the set point takes the measured value (logged, with both); the others keep theirs,
  // so that the axes a Stop did not concern keep their exact set point, not the noise.
  // `reported` writes a pose for the log.
  void reconcile(const Pose& measured, const PoseVector& tolerance, const std::string& why,
                 const std::string& device_name, const std::function<Json(const Pose&)>& reported);
  // Set by whatever may have reset the platform (start, Init, Reset, a link back): the
  // next valid estimate reconciles the set point with the measured pose.
  std::optional<std::string> reconcile_pending = std::string("start-up");

 private:
  Pose pose_;
  bool known_ = false;
  kin::Frames frames_;
  std::optional<kin::Vec3> pending_pivot_;
  std::uint64_t frames_epoch_ = 0;
};

// A platform pose (about `in`'s pivot) as the axes in the frames `in` (mm, deg).
AxisValues user_axes(const Pose& about_pivot, const kin::Frames& in);

}  // namespace hexapod::dev
