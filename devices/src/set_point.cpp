#include "set_point.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>

namespace hexapod::dev {

Pose SetPoint::target_of(const AxisRequest& request, const Pose& base) const {
  const PoseVector base_axes = axes_of(base).vector();
  PoseVector v = base_axes;
  PoseVector delta = PoseVector::Zero();
  for (int a = 0; a < 6; ++a) {
    if (!request.values[a]) continue;
    (request.relative ? delta[a] : v[a]) = from_protocol(a, *request.values[a]);
  }
  if (request.relative)
    v = request.in_object ? kin::move_in_object(Pose::from_vector(base_axes), Pose::from_vector(delta)).vector()
                          : base_axes + delta;
  return platform_of(Pose::from_vector(v));
}

void SetPoint::restore_frame(bool user, const Pose& frame) {
  (user ? frames_.user : frames_.object) = frame;
  pending_pivot_ = pivot();
}

Status SetPoint::change_frames(const kin::Frames& next, Pose& estimate_pose, const std::function<Status()>& persist) {
  const kin::Frames before = frames_;
  const kin::Vec3 from = pivot(), to = next.pivot();
  auto carry = [](const Pose& p, const kin::Vec3& a, const kin::Vec3& b) {
    return kin::pose_about(kin::platform_in_machine(p, a), b);
  };
  frames_ = next;
  pose_ = carry(pose_, from, to);
  estimate_pose = carry(estimate_pose, from, to);
  pending_pivot_ = to;
  ++frames_epoch_;
  if (const Status saved = persist(); !saved) {
    frames_ = before;
    pose_ = carry(pose_, to, from);
    estimate_pose = carry(estimate_pose, to, from);
    pending_pivot_ = from;
    ++frames_epoch_;
    return saved;
  }
  return ok_status();
}

void SetPoint::reconcile(const Pose& measured, const PoseVector& tolerance, const std::string& why,
                         const std::string& device_name, const std::function<Json(const Pose&)>& reported) {
  reconcile_pending.reset();
  if (!known_) {
    set(measured);
    spdlog::info("{}: set point = measured pose {} ({})", device_name, reported(pose_).dump(), why);
    return;
  }
  PoseVector set = pose_.vector();
  const PoseVector m = measured.vector();
  std::string replaced;
  for (int a = 0; a < 6; ++a) {
    if (std::abs(m[a] - set[a]) <= tolerance[a]) continue;
    replaced += fmt::format("{}{} {:.7g} -> {:.7g} {}", replaced.empty() ? "" : ", ", kin::kAxisNames[a],
                            to_protocol(a, set[a]), to_protocol(a, m[a]), unit_of(a));
    set[a] = m[a];
  }
  if (replaced.empty()) return;
  pose_ = Pose::from_vector(set);
  spdlog::warn("{}: set point replaced by the measured pose after {}: {}", device_name, why, replaced);
}

AxisValues user_axes(const Pose& about_pivot, const kin::Frames& in) {
  const PoseVector v = kin::axes_from_platform(in, about_pivot).vector();
  AxisValues out{};
  for (int a = 0; a < 6; ++a) out[a] = to_protocol(a, v[a]);
  return out;
}

}  // namespace hexapod::dev
