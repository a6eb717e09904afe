// Localization quality along a trajectory: `amloc quality --trajectory FILE`
// (slam/quality_trace.h) from Python, on one map or on the snapshot series of
// a SLAM run, with the CLI's checks and messages.
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/core/error.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/slam/quality_trace.h"
#include "amloc/slam/sequence.h"
#include "common.h"

namespace amloc::python {

void BindSlam(py::module_& m) {
  m.def(
      "quality_trajectory",
      [](const py::object& trajectory_obj, const py::object& map_obj,
         const py::object& snapshots_obj, const py::object& s0_max,
         const py::object& alpha_cap, const py::object& recognition_model,
         const std::optional<camera_t>& camera, const py::object& csv,
         const py::object& plot) {
        QualityOptions qo;
        if (!alpha_cap.is_none()) {
          qo.alpha_cap = alpha_cap.cast<double>();
          if (!(*qo.alpha_cap >= 0)) {
            throw InputError("--alpha-cap", "", "alpha_cap", "must be >= 0");
          }
        }
        if (!s0_max.is_none()) {
          qo.s0_max = s0_max.cast<double>();
          if (!(*qo.s0_max > 0)) throw InputError("--s0-max", "", "s0_max", "must be > 0");
        }
        if (auto model = RecognitionModelFromObject(recognition_model)) qo.recognition = *model;
        if (camera) qo.camera_id = *camera;
        if (map_obj.is_none() == snapshots_obj.is_none()) {
          throw InputError("MAP/--snapshots", "", "", "give exactly one of MAP or --snapshots DIR");
        }
        const std::string trajectory = PathString(trajectory_obj);
        slam::TrajectoryFormat format = slam::TrajectoryFormat::kTum;
        std::vector<slam::TrajectoryRecord> poses;
        std::vector<slam::QualityTraceRow> rows;
        {
          py::gil_scoped_release release;
          poses = slam::ReadTrajectoryFile(trajectory, &format);
        }
        std::unique_ptr<slam::SnapshotSeries> series;
        slam::LiveQuality single(qo);
        if (!snapshots_obj.is_none()) {
          for (const auto& r : poses) {
            if (!r.has_timestamp) {
              throw InputError(trajectory, "pose " + std::to_string(r.id), "timestamp",
                               "--snapshots needs a trajectory with timestamps (TUM)");
            }
          }
          const std::string dir = PathString(snapshots_obj);
          py::gil_scoped_release release;
          series = std::make_unique<slam::SnapshotSeries>(dir, qo);
        } else {
          Map holder;
          const std::string name =
              py::isinstance<Map>(map_obj) ? std::string("map") : PathString(map_obj);
          const Map& map = MapFromObject(map_obj, &holder);
          if (map.points().empty()) throw InputError(name, "", "points", "the map has no points");
          if (map.keyframes().empty()) {
            throw InputError(name, "", "keyframes", "the map has no keyframes");
          }
          if (camera && !map.HasCamera(*camera)) {
            throw InputError("--camera", "", "camera",
                             "camera " + std::to_string(*camera) + " does not exist in " + name);
          }
          {
            py::gil_scoped_release release;
            single.Update(map, name);
          }
          if (!single.ready()) {
            throw InputError(name, "", "reference view",
                             "the newest keyframe sees no map point with a nonzero score "
                             "(s0_max = 0); give --s0-max");
          }
        }
        {
          py::gil_scoped_release release;
          rows.reserve(poses.size());
          for (const auto& p : poses) {
            slam::QualityTraceRow row;
            row.id = p.id;
            row.has_timestamp = p.has_timestamp;
            row.timestamp_ns = p.timestamp_ns;
            const slam::LiveQuality* lq = series ? series->At(p.timestamp_ns) : &single;
            if (lq) lq->Evaluate(p.world_from_cam.Inverse(), &row);
            rows.push_back(std::move(row));
          }
        }
        if (!csv.is_none()) slam::WriteQualityTraceCsv(PathString(csv), rows);
        if (!plot.is_none()) {
          slam::PlotQualityTrace(rows, PathString(plot), "quality along " + trajectory);
        }
        const slam::QualityTraceStats st = slam::SummariseQualityTrace(rows);
        constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
        const auto n = static_cast<py::ssize_t>(rows.size());
        py::array_t<int64_t> ids(n), map_keyframes(n);
        py::array_t<double> ts(n), quality(n), s0(n), levels({n, py::ssize_t{4}});
        py::array_t<bool> evaluated(n);
        py::array_t<uint64_t> visible(n);
        py::array_t<double> poses_out({n, py::ssize_t{7}});
        py::list map_names;
        for (py::ssize_t i = 0; i < n; ++i) {
          const auto& r = rows[i];
          ids.mutable_at(i) = r.id;
          ts.mutable_at(i) = r.has_timestamp ? slam::NsToSeconds(r.timestamp_ns) : kNaN;
          evaluated.mutable_at(i) = r.evaluated;
          quality.mutable_at(i) = r.evaluated ? r.quality : kNaN;
          for (py::ssize_t l = 0; l < 4; ++l) {
            levels.mutable_at(i, l) =
                r.evaluated && l < static_cast<py::ssize_t>(r.levels.size()) ? r.levels[l] : kNaN;
          }
          visible.mutable_at(i) = r.visible_points;
          s0.mutable_at(i) = r.evaluated ? r.s0_max : kNaN;
          map_keyframes.mutable_at(i) = r.map_keyframes;
          map_names.append(r.map_name);
          const Rigid3d& p = poses[i].world_from_cam;
          const double v[7] = {p.translation.x(), p.translation.y(), p.translation.z(),
                               p.rotation.w(),    p.rotation.x(),    p.rotation.y(),
                               p.rotation.z()};
          for (int k = 0; k < 7; ++k) poses_out.mutable_at(i, k) = v[k];
        }
        py::dict d;
        d["trajectory_format"] = slam::TrajectoryFormatName(format);
        d["ids"] = ids;
        d["timestamp_s"] = ts;
        d["poses"] = poses_out;
        d["evaluated"] = evaluated;
        d["quality"] = quality;
        d["levels"] = levels;
        d["visible_points"] = visible;
        d["s0_max"] = s0;
        d["map_keyframes"] = map_keyframes;
        d["map"] = map_names;
        d["poses_evaluated"] = st.evaluated;
        d["quality_mean"] = st.quality_mean;
        d["quality_min"] = st.quality_min;
        d["quality_max"] = st.quality_max;
        return d;
      },
      py::arg("trajectory"), py::arg("map") = py::none(), py::kw_only(),
      py::arg("snapshots") = py::none(), py::arg("s0_max") = py::none(),
      py::arg("alpha_cap") = py::none(), py::arg("recognition_model") = py::none(),
      py::arg("camera") = py::none(), py::arg("csv") = py::none(), py::arg("plot") = py::none(),
      "`amloc quality [MAP] --trajectory FILE [--snapshots DIR]`: the localization quality of "
      "every pose of a TUM / KITTI / pose-CSV trajectory, on `map` (amloc.Map or path) or, with "
      "snapshots=DIR, on the snapshot that existed at each pose's time (slam/quality_trace.h). "
      "s0_max defaults to the newest keyframe's view of the map used. Returns arrays ids, "
      "timestamp_s (NaN without), poses (N, 7), evaluated, quality and levels (NaN where no map "
      "existed yet), visible_points, s0_max, map_keyframes, map (names), and the summary "
      "poses_evaluated, quality_mean/min/max. csv / plot write the CLI's CSV and PNG.");
}

}  // namespace amloc::python
