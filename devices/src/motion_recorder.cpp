#include "motion_recorder.hpp"

#include <fmt/format.h>

#include <algorithm>

#include "device_parts.hpp"

namespace hexapod::dev {

Json MotionRecorder::status_json(bool fly_scan) const {
  const auto oldest = ring_.oldest_time(), newest = ring_.newest_time();
  return Json{{"on", recording_},
              {"fly_scan", fly_scan},
              {"rows", ring_.size()},
              {"capacity", ring_.capacity()},
              {"seconds", double(ring_.capacity()) / std::max(1.0, rate_hz_)},
              {"oldest", oldest ? Json(*oldest) : Json(nullptr)},
              {"newest", newest ? Json(*newest) : Json(nullptr)}};
}

Json MotionRecorder::record(const RecordArgs& args, bool fly_scan) {
  if (args.clear) ring_.clear();
  if (args.on) recording_ = *args.on;
  return status_json(fly_scan);
}

Json MotionRecorder::columns() {
  Json c = Json::array({"time", "plan_time"});
  for (std::string_view a : kin::kAxisNames) c.push_back(std::string(a));
  for (std::string_view a : kin::kAxisNames) c.push_back(std::string(a) + "_set");
  for (int i = 1; i <= 6; ++i) c.push_back(fmt::format("leg{}", i));
  for (int i = 1; i <= 6; ++i) c.push_back(fmt::format("leg{}_error", i));
  return c;
}

Json MotionRecorder::recorded(const RecorderQuery& q, const Readout& readout) const {
  std::vector<RecorderRow> rows = ring_.rows(q.from, q.to, q.every);
  Json next = nullptr;
  if (rows.size() > kMaxRows) {
    next = rows[kMaxRows].time;
    rows.resize(kMaxRows);
  }
  Json out_rows = Json::array();
  for (const auto& r : rows) out_rows.push_back(readout.recorder_row(r));
  Json units = Json::array({"s", "s"});
  for (int k = 0; k < 2; ++k)
    for (int a = 0; a < 6; ++a) units.push_back(unit_of(a));
  for (int i = 0; i < 12; ++i) units.push_back("mm");
  return Json{{"columns", columns()}, {"units", units}, {"rows", out_rows}, {"next", next}};
}

std::optional<RecorderRow> row_now(const DeviceParts& d) {
  if (!d.recorder.recording() && !d.fly.running()) return std::nullopt;
  const std::optional<double> t = d.supervisor.running_plan_time(d.estimate());
  return make_row(d, t ? *t : -1, d.supervisor.reference_pose(d.estimate()));
}

RecorderRow make_row(const DeviceParts& d, double plan_time, const std::optional<Pose>& reference) {
  const Estimate& e = d.estimate();
  RecorderRow row;
  row.time = e.legs.time;
  row.plan_time = plan_time;
  row.plan = plan_time >= 0 ? d.supervisor.plan_serial() : 0;
  row.axes = d.place.axes_of(e.pose).vector();
  row.set_axes = d.place.axes_of(reference ? *reference : d.place.pose()).vector();
  row.encoder = e.legs.encoder;
  row.leg_error = d.supervisor.leg_errors(e, d.place.pose(), d.place.pivot());
  return row;
}

}  // namespace hexapod::dev
