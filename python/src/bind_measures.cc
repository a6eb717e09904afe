// The paper's measures on arrays of poses: localization quality (Sec. III),
// point generation likelihood (Sec. IV), the recognition model (Eq. 5, 6) and
// its fit to measured curves (Fig. 7). Keyword names and defaults are those of
// `amloc quality`, `amloc likelihood` and `amloc recognition fit`; the checks
// and their messages are the CLI's.
#include <chrono>
#include <ctime>
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/core/error.h"
#include "amloc/map/pose_io.h"
#include "amloc/measures/localization_quality.h"
#include "amloc/measures/point_generation.h"
#include "amloc/measures/recognition_model.h"
#include "amloc/recognition/fit.h"
#include "amloc/recognition/measurement.h"
#include "common.h"

namespace amloc::python {
namespace {

std::string MapName(const py::handle& obj) {
  if (py::isinstance<Map>(obj)) return "map";
  return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
}

void CheckMeasuresMap(const Map& map, const std::string& name, const std::optional<camera_t>& camera) {
  if (map.points().empty()) throw InputError(name, "", "points", "the map has no points");
  if (map.keyframes().empty()) throw InputError(name, "", "keyframes", "the map has no keyframes");
  if (camera && !map.HasCamera(*camera)) {
    throw InputError("--camera", "", "camera",
                     "camera " + std::to_string(*camera) + " does not exist in " + name);
  }
}

std::vector<Rigid3d> CamsFromWorld(const std::vector<Rigid3d>& world_from_cam) {
  std::vector<Rigid3d> cams;
  cams.reserve(world_from_cam.size());
  for (const Rigid3d& p : world_from_cam) cams.push_back(p.Inverse());
  return cams;
}

// `amloc quality` as a reusable object: the per-map precomputation once, then
// any number of evaluate() calls.
class PyQuality {
 public:
  PyQuality(const py::object& map_obj, const py::object& alpha_cap, const py::object& s0_max,
            const py::object& recognition_model, const std::optional<camera_t>& camera,
            const py::object& reference_pose) {
    QualityOptions qo;
    if (!alpha_cap.is_none()) {
      qo.alpha_cap = alpha_cap.cast<double>();
      if (!std::isfinite(*qo.alpha_cap)) {
        throw InputError("--alpha-cap", "", "alpha_cap", "expected a finite number");
      }
      if (*qo.alpha_cap < 0) throw InputError("--alpha-cap", "", "alpha_cap", "must be >= 0");
    }
    if (!s0_max.is_none()) {
      qo.s0_max = s0_max.cast<double>();
      if (!std::isfinite(*qo.s0_max)) {
        throw InputError("--s0-max", "", "s0_max", "expected a finite number");
      }
      if (!(*qo.s0_max > 0)) throw InputError("--s0-max", "", "s0_max", "must be > 0");
    }
    if (auto model = RecognitionModelFromObject(recognition_model)) qo.recognition = *model;
    if (camera) qo.camera_id = *camera;
    std::optional<Rigid3d> reference;
    if (!reference_pose.is_none()) reference = PoseFromObject(reference_pose, "--reference-pose");
    Map holder;
    const std::string name = MapName(map_obj);
    const Map& map = MapFromObject(map_obj, &holder);
    CheckMeasuresMap(map, name, camera);
    {
      py::gil_scoped_release release;
      lq_ = std::make_unique<LocalizationQuality>(map, qo);
      if (reference) lq_->SetReference(reference->Inverse());
    }
    reference_name_ = reference ? "--reference-pose" : "the last keyframe";
  }

  // The CLI's refusal of a reference view that sees nothing.
  void CheckS0Max() const {
    if (!(lq_->s0_max() > 0)) {
      throw InputError(reference_name_, "", "reference view",
                       "the reference view sees no map point with a nonzero score (s0_max = 0); "
                       "give another --reference-pose/--reference-id or --s0-max");
    }
  }

  void SetReference(const py::object& pose, const std::string& name) {
    const Rigid3d p = PoseFromObject(pose, "--reference-pose");
    lq_->SetReference(p.Inverse());
    reference_name_ = name;
  }

  py::dict Evaluate(const py::object& poses_obj, bool bins, int threads,
                    const py::object& ids) const {
    CheckS0Max();
    const std::vector<Rigid3d> poses = PosesFromObject(poses_obj, "poses");
    std::vector<QualityResult> results;
    {
      py::gil_scoped_release release;
      results = lq_->EvaluateMany(CamsFromWorld(poses), threads, bins);
    }
    return ToDict(results, bins, IdsFromObject(ids, poses.size()));
  }

  py::dict ToDict(const std::vector<QualityResult>& results, bool bins,
                  const std::vector<int64_t>& ids) const {
    const auto n = static_cast<py::ssize_t>(results.size());
    const int B = lq_->options().bins;
    const auto L = static_cast<py::ssize_t>(lq_->options().excluded_rings.size());
    py::array_t<double> quality(n);
    py::array_t<double> levels({n, L});
    py::array_t<uint64_t> visible(n);
    auto q = quality.mutable_unchecked<1>();
    auto lv = levels.mutable_unchecked<2>();
    auto vis = visible.mutable_unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) {
      q(i) = results[i].quality;
      for (py::ssize_t l = 0; l < L; ++l) lv(i, l) = results[i].levels[l];
      vis(i) = results[i].visible_points;
    }
    py::dict d;
    d["ids"] = py::array_t<int64_t>(n, ids.data());
    d["quality"] = quality;
    d["levels"] = levels;
    d["visible_points"] = visible;
    d["alpha_cap"] = lq_->alpha_cap();
    d["s0_max"] = lq_->s0_max();
    if (bins) {
      py::array_t<double> qb({n, py::ssize_t{B}, py::ssize_t{B}});
      py::array_t<double> s0({n, py::ssize_t{B}, py::ssize_t{B}});
      double* qbp = qb.mutable_data();
      double* s0p = s0.mutable_data();
      for (py::ssize_t i = 0; i < n; ++i) {
        std::copy(results[i].q_b.begin(), results[i].q_b.end(), qbp + i * B * B);
        std::copy(results[i].bin_scores.begin(), results[i].bin_scores.end(), s0p + i * B * B);
      }
      d["bins"] = qb;
      d["bin_scores"] = s0;
    }
    return d;
  }

  const LocalizationQuality& lq() const { return *lq_; }
  LocalizationQuality& lq() { return *lq_; }

 private:
  std::unique_ptr<LocalizationQuality> lq_;
  std::string reference_name_;
};

PointGenerationOptions GenerationOptions(uint64_t seed, int features_per_keyframe,
                                         int reject_threshold, int depth_bins,
                                         const std::optional<camera_t>& camera) {
  PointGenerationOptions opt;
  opt.seed = seed;
  opt.features_per_keyframe = features_per_keyframe;
  opt.reject_threshold = reject_threshold;
  opt.depth_bins = depth_bins;
  if (camera) opt.camera_id = *camera;
  if (opt.features_per_keyframe < 0) {
    throw InputError("--features-per-keyframe", "", "features_per_keyframe", "must be >= 0");
  }
  if (opt.reject_threshold < 0) {
    throw InputError("--reject-threshold", "", "reject_threshold", "must be >= 0");
  }
  if (opt.depth_bins < 1) throw InputError("--depth-bins", "", "depth_bins", "must be >= 1");
  return opt;
}

class PyPotentialPoints {
 public:
  PyPotentialPoints(const py::object& map_obj, uint64_t seed, int features_per_keyframe,
                    int reject_threshold, int depth_bins, const std::optional<camera_t>& camera) {
    const PointGenerationOptions opt =
        GenerationOptions(seed, features_per_keyframe, reject_threshold, depth_bins, camera);
    Map holder;
    const std::string name = MapName(map_obj);
    const Map& map = MapFromObject(map_obj, &holder);
    CheckMeasuresMap(map, name, camera);
    py::gil_scoped_release release;
    pm_ = std::make_unique<PotentialPointMap>(map, opt);
  }

  py::array_t<double> Likelihood(const py::object& poses_obj, int threads,
                                 const py::object& mask_obj) const {
    const std::vector<Rigid3d> poses = PosesFromObject(poses_obj, "poses");
    std::vector<uint8_t> mask;
    if (!mask_obj.is_none()) {
      auto m = py::array_t<uint8_t, py::array::c_style | py::array::forcecast>::ensure(mask_obj);
      if (!m || m.ndim() != 1 || static_cast<size_t>(m.shape(0)) != pm_->size()) {
        PyErr_Clear();
        throw InputError("mask", "", "", "expected one 0/1 entry per potential point (" +
                                             std::to_string(pm_->size()) + ")");
      }
      mask.assign(m.data(), m.data() + m.shape(0));
    }
    std::vector<double> like;
    {
      py::gil_scoped_release release;
      const std::vector<Rigid3d> cams = CamsFromWorld(poses);
      like = mask_obj.is_none() ? pm_->LikelihoodMany(cams, threads)
                                : pm_->LikelihoodMany(cams, mask, threads);
    }
    return py::array_t<double>(static_cast<py::ssize_t>(like.size()), like.data());
  }

  py::dict Points() const {
    const auto& pts = pm_->points();
    const auto n = static_cast<py::ssize_t>(pts.size());
    py::array_t<double> pos({n, py::ssize_t{3}}), centre({n, py::ssize_t{3}});
    py::array_t<double> prob(n), depth(n);
    py::array_t<uint32_t> kf(n), feat(n);
    py::array_t<int32_t> bin(n);
    auto P = pos.mutable_unchecked<2>();
    auto C = centre.mutable_unchecked<2>();
    auto pr = prob.mutable_unchecked<1>();
    auto de = depth.mutable_unchecked<1>();
    auto k = kf.mutable_unchecked<1>();
    auto f = feat.mutable_unchecked<1>();
    auto b = bin.mutable_unchecked<1>();
    for (py::ssize_t i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) {
        P(i, a) = pts[i].position[a];
        C(i, a) = pts[i].source_centre[a];
      }
      pr(i) = pts[i].probability;
      de(i) = pts[i].depth;
      k(i) = pts[i].keyframe_id;
      f(i) = pts[i].feature_idx;
      b(i) = pts[i].depth_bin;
    }
    py::dict d;
    d["position"] = pos;
    d["probability"] = prob;
    d["keyframe_id"] = kf;
    d["source_centre"] = centre;
    d["feature_idx"] = feat;
    d["depth_bin"] = bin;
    d["depth"] = depth;
    return d;
  }

  py::dict Summary() const {
    const PointGenerationSummary& s = pm_->summary();
    py::dict d;
    d["num_keyframes"] = s.num_keyframes;
    d["num_unmapped_features"] = s.num_unmapped_features;
    d["num_rejected_features"] = s.num_rejected_features;
    d["num_selected_features"] = s.num_selected_features;
    d["num_keyframes_without_depths"] = s.num_keyframes_without_depths;
    d["num_potential_points"] = s.num_potential_points;
    return d;
  }

  const PotentialPointMap& pm() const { return *pm_; }

 private:
  std::unique_ptr<PotentialPointMap> pm_;
};

std::string AngleModelName(RecognitionModel::AngleModel m) {
  return m == RecognitionModel::AngleModel::kCos ? "cos" : "cos_power";
}
RecognitionModel::AngleModel AngleModelFromName(const std::string& name) {
  if (name == "cos") return RecognitionModel::AngleModel::kCos;
  if (name == "cos_power") return RecognitionModel::AngleModel::kCosPower;
  throw InputError("recognition model", "", "angle_model",
                   "expected \"cos\" or \"cos_power\", got \"" + name + "\"");
}

py::dict BreakpointFitDict(const recognition::BreakpointFit& f) {
  py::dict d;
  d["S"] = std::vector<double>(f.S.begin(), f.S.end());
  d["rms"] = f.rms;
  d["num_points"] = f.num_points;
  return d;
}

py::dict FitSummaryDict(const recognition::FitSummary& s) {
  py::dict d;
  d["pipeline"] = s.pipeline;
  d["level0"] = BreakpointFitDict(s.level0);
  d["joint"] = BreakpointFitDict(s.joint);
  d["angle_points"] = s.angle_points;
  d["angle_rms_cos"] = s.angle_rms_cos;
  d["angle_exponent"] = s.angle_exponent;
  d["angle_rms_cos_power"] = s.angle_rms_cos_power;
  d["real_points"] = s.real_points;
  d["real_rms"] = s.real_rms;
  py::list levels;
  for (const auto& l : s.levels) {
    py::dict ld;
    ld["level"] = l.level;
    ld["fit"] = BreakpointFitDict(l.fit);
    ld["s_min"] = l.s_min;
    ld["s_max"] = l.s_max;
    ld["identified"] = std::vector<bool>(l.identified.begin(), l.identified.end());
    ld["plateau"] = l.plateau;
    ld["rms_level0_rule"] = l.rms_level0_rule;
    ld["rms_joint_rule"] = l.rms_joint_rule;
    ld["rms_paper"] = l.rms_paper;
    levels.append(ld);
  }
  d["levels"] = levels;
  const auto n = static_cast<py::ssize_t>(s.curves.size());
  py::list protocol, texture;
  py::array_t<int32_t> level(n), view(n), repeats(n), recognisable(n);
  py::array_t<double> nominal(n), sv(n), alpha(n), ratio(n), spread(n), normalized(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    const auto& c = s.curves[i];
    protocol.append(c.protocol);
    texture.append(c.texture);
    level.mutable_at(i) = c.level;
    view.mutable_at(i) = c.view;
    repeats.mutable_at(i) = c.repeats;
    recognisable.mutable_at(i) = c.recognisable;
    nominal.mutable_at(i) = c.nominal;
    sv.mutable_at(i) = c.s;
    alpha.mutable_at(i) = c.alpha_deg;
    ratio.mutable_at(i) = c.ratio;
    spread.mutable_at(i) = c.spread;
    normalized.mutable_at(i) = c.normalized;
  }
  py::dict curves;
  curves["protocol"] = protocol;
  curves["texture"] = texture;
  curves["level"] = level;
  curves["view"] = view;
  curves["nominal"] = nominal;
  curves["s"] = sv;
  curves["alpha_deg"] = alpha;
  curves["ratio"] = ratio;
  curves["spread"] = spread;
  curves["normalized"] = normalized;
  curves["repeats"] = repeats;
  curves["recognisable"] = recognisable;
  d["curves"] = curves;
  d["model"] = s.model.ToMeasuresModel();
  d["report"] = s.BriefReport();
  d["fit_json"] = s.ToJson();
  return d;
}

}  // namespace

void BindMeasures(py::module_& m) {
  // --- Recognition model (measures/recognition_model.h).
  py::class_<RecognitionModel>(
      m, "RecognitionModel",
      "p_f = p_alpha(alpha) * p_s(s, l) (paper Eq. 5, 6): p_alpha = cos(alpha)^k for alpha <= "
      "pi/2, p_s piecewise linear with breakpoints S_l = s0 * 2^l unless `levels` lists "
      "level l. The JSON file format is amloc-recognition-model (docs/measures.md).")
      .def(py::init([](const std::string& angle_model, double angle_exponent,
                       const std::array<double, 4>& s0,
                       const std::vector<std::array<double, 4>>& levels,
                       const std::string& source) {
             RecognitionModel r;
             r.angle_model = AngleModelFromName(angle_model);
             r.angle_exponent = angle_exponent;
             r.s0 = s0;
             r.levels = levels;
             r.source = source;
             r.Check();
             return r;
           }),
           py::kw_only(), py::arg("angle_model") = "cos", py::arg("angle_exponent") = 1.0,
           py::arg("s0") = std::array<double, 4>{0.1, 0.2, 1.5, 2.5},
           py::arg("levels") = std::vector<std::array<double, 4>>{}, py::arg("source") = "",
           "The paper's model by default (cos, S0 = [0.1, 0.2, 1.5, 2.5]).")
      .def_property(
          "angle_model", [](const RecognitionModel& r) { return AngleModelName(r.angle_model); },
          [](RecognitionModel& r, const std::string& n) { r.angle_model = AngleModelFromName(n); })
      .def_readwrite("angle_exponent", &RecognitionModel::angle_exponent)
      .def_readwrite("s0", &RecognitionModel::s0)
      .def_readwrite("levels", &RecognitionModel::levels)
      .def_readwrite("source", &RecognitionModel::source)
      .def("check", &RecognitionModel::Check, py::arg("source_name") = "recognition model")
      .def("breakpoints", &RecognitionModel::Breakpoints, py::arg("level"),
           "S_l of pyramid level `level`.")
      .def("p_alpha", py::vectorize(&RecognitionModel::PAlpha), py::arg("alpha"),
           "p_alpha (Eq. 5) of angles in radians (array or scalar).")
      .def("p_scale", py::vectorize(&RecognitionModel::PScale), py::arg("s"), py::arg("level"),
           "p_s (Eq. 6) of relative scales at pyramid levels (arrays broadcast).")
      .def_static(
          "from_json_file",
          [](const py::object& path) { return RecognitionModel::FromJsonFile(PathString(path)); },
          py::arg("path"))
      .def_static("from_json_string", &RecognitionModel::FromJsonString, py::arg("text"),
                  py::arg("source_name") = "<string>")
      .def("to_json", &RecognitionModel::ToJson)
      .def(py::pickle([](const RecognitionModel& r) { return r.ToJson(); },
                      [](const std::string& t) {
                        return RecognitionModel::FromJsonString(t, "<pickle>");
                      }))
      .def("__repr__", [](const RecognitionModel& r) {
        std::string s = "<amloc.RecognitionModel " + AngleModelName(r.angle_model);
        if (r.angle_model == RecognitionModel::AngleModel::kCosPower) {
          s += "^" + std::to_string(r.angle_exponent);
        }
        s += " s0=[";
        for (int k = 0; k < 4; ++k) s += (k ? ", " : "") + std::to_string(r.s0[k]);
        return s + "]>";
      });
  m.def(
      "read_recognition_model",
      [](const py::object& path) { return RecognitionModel::FromJsonFile(PathString(path)); },
      py::arg("path"),
        "Reads an amloc-recognition-model JSON file.");
  m.def(
      "piecewise_linear_scale",
      [](const DoubleArray& s, const std::array<double, 4>& S) {
        py::array_t<double> out(s.request().shape);
        const double* in = s.data();
        double* o = out.mutable_data();
        for (py::ssize_t i = 0; i < s.size(); ++i) o[i] = PiecewiseLinearScale(in[i], S);
        return out;
      },
      py::arg("s"), py::arg("S"), "Eq. (6) for explicit breakpoints S = [a, b, c, d] (array s).");

  // --- Localization quality.
  py::class_<PyQuality>(
      m, "LocalizationQuality",
      "The localization quality of a map (paper Sec. III, Eq. 1-9), precomputed once; "
      "evaluate() scores arrays of world_from_cam poses. Options as `amloc quality`.")
      .def(py::init<const py::object&, const py::object&, const py::object&, const py::object&,
                    const std::optional<camera_t>&, const py::object&>(),
           py::arg("map"), py::kw_only(), py::arg("alpha_cap") = py::none(),
           py::arg("s0_max") = py::none(), py::arg("recognition_model") = py::none(),
           py::arg("camera") = py::none(), py::arg("reference_pose") = py::none(),
           "map: amloc.Map or path. alpha_cap: radians (default: upper quartile of "
           "alpha_max). s0_max: explicit (> 0) instead of the reference view. "
           "recognition_model: amloc.RecognitionModel or JSON path. camera: query camera id "
           "(default: smallest). reference_pose: world_from_cam of the reference view "
           "(default: the last keyframe).")
      .def("evaluate", &PyQuality::Evaluate, py::arg("poses"), py::kw_only(),
           py::arg("bins") = false, py::arg("threads") = 0, py::arg("ids") = py::none(),
           "Scores (N, 7) or (N, 4, 4) world_from_cam poses; returns a dict of arrays: "
           "quality (N,), levels (N, 4), visible_points (N,), and with bins=True bins (N, 8, 8) "
           "= q_b and bin_scores (N, 8, 8) = s_0(b) (row = image row band v, column = u).")
      .def("set_reference",
           [](PyQuality& q, const py::object& pose) { q.SetReference(pose, "--reference-pose"); },
           py::arg("pose"), "Sets s0_max from the view world_from_cam `pose`.")
      .def_property(
          "s0_max", [](const PyQuality& q) { return q.lq().s0_max(); },
          [](PyQuality& q, double v) {
            if (!(v > 0) || !std::isfinite(v)) {
              throw InputError("--s0-max", "", "s0_max", "must be > 0");
            }
            q.lq().SetS0Max(v);
          })
      .def_property_readonly("alpha_cap", [](const PyQuality& q) { return q.lq().alpha_cap(); })
      .def_property_readonly("num_points", [](const PyQuality& q) { return q.lq().num_points(); })
      .def_property_readonly("camera_id", [](const PyQuality& q) { return q.lq().camera().id; })
      .def(
          "point_qualities",
          [](const PyQuality& q) {
            const size_t n = q.lq().num_points();
            py::array_t<double> v(static_cast<py::ssize_t>(n));
            py::array_t<uint64_t> ids(static_cast<py::ssize_t>(n));
            for (size_t i = 0; i < n; ++i) {
              v.mutable_at(i) = q.lq().PointQualityOf(i);
              ids.mutable_at(i) = q.lq().PointIdOf(i);
            }
            return py::make_tuple(ids, v);
          },
          "(point ids, q_f) of every point (Eq. 1, 2), in point id order.");

  m.def(
      "quality",
      [](const py::object& map, const py::object& poses, const py::object& ids,
         const py::object& reference_pose, const std::optional<int64_t>& reference_id,
         const py::object& s0_max, const py::object& alpha_cap,
         const py::object& recognition_model, const std::optional<camera_t>& camera, bool bins,
         int threads) {
        const int num_reference = (!reference_pose.is_none() ? 1 : 0) + (reference_id ? 1 : 0) +
                                  (!s0_max.is_none() ? 1 : 0);
        if (num_reference > 1) {
          throw InputError("--reference-pose/--reference-id/--s0-max", "", "",
                           "give at most one of --reference-pose, --reference-id, --s0-max");
        }
        const std::vector<Rigid3d> pose_list = PosesFromObject(poses, "poses");
        const std::vector<int64_t> id_list = IdsFromObject(ids, pose_list.size());
        py::object reference = reference_pose;
        if (reference_id) {
          std::optional<size_t> found;
          for (size_t k = 0; k < id_list.size(); ++k) {
            if (id_list[k] == *reference_id) found = k;
          }
          if (!found) {
            throw InputError("--reference-id", "", "reference_id",
                             "no pose with id " + std::to_string(*reference_id) +
                                 " among the query poses");
          }
          reference = PoseToArray(pose_list[*found]);
        }
        PyQuality q(map, alpha_cap, s0_max, recognition_model, camera,
                    reference_id ? py::object(py::none()) : reference);
        if (reference_id) {
          q.SetReference(reference, "pose id " + std::to_string(*reference_id));
        }
        q.CheckS0Max();
        std::vector<QualityResult> results;
        {
          py::gil_scoped_release release;
          results = q.lq().EvaluateMany(CamsFromWorld(pose_list), threads, bins);
        }
        return q.ToDict(results, bins, id_list);
      },
      py::arg("map"), py::arg("poses"), py::kw_only(), py::arg("ids") = py::none(),
      py::arg("reference_pose") = py::none(), py::arg("reference_id") = py::none(),
      py::arg("s0_max") = py::none(), py::arg("alpha_cap") = py::none(),
      py::arg("recognition_model") = py::none(), py::arg("camera") = py::none(),
      py::arg("bins") = false, py::arg("threads") = 0,
      "`amloc quality` on arrays: localization quality (paper Sec. III) of world_from_cam "
      "poses (N, 7) [tx,ty,tz,qw,qx,qy,qz] or (N, 4, 4). ids: pose ids (default 0..N-1; "
      "reference_id refers to them). At most one of reference_pose / reference_id / s0_max "
      "(default reference: the last keyframe). Returns a dict: ids, quality (N,), levels "
      "(N, 4), visible_points (N,), alpha_cap, s0_max; with bins=True also bins (N, 8, 8) "
      "and bin_scores (N, 8, 8). The GIL is released while scoring.");

  m.def(
      "_time_quality_cpp",
      [](PyQuality& q, const py::object& poses, int repeats, int threads, bool bins) {
        const std::vector<Rigid3d> cams = CamsFromWorld(PosesFromObject(poses, "poses"));
        std::vector<std::pair<double, double>> seconds;
        py::gil_scoped_release release;
        for (int r = 0; r < repeats; ++r) {
          const std::clock_t c0 = std::clock();
          const auto t0 = std::chrono::steady_clock::now();
          const std::vector<QualityResult> res = q.lq().EvaluateMany(cams, threads, bins);
          const auto t1 = std::chrono::steady_clock::now();
          const std::clock_t c1 = std::clock();
          seconds.emplace_back(std::chrono::duration<double>(t1 - t0).count(),
                               static_cast<double>(c1 - c0) / CLOCKS_PER_SEC);
          if (res.size() != cams.size()) throw InternalError("EvaluateMany lost poses");
        }
        return seconds;
      },
      py::arg("quality"), py::arg("poses"), py::arg("repeats") = 5, py::arg("threads") = 0,
      py::arg("bins") = false,
      "Benchmark helper: (wall, process CPU) seconds of each of `repeats` C++ "
      "LocalizationQuality::EvaluateMany calls on the poses (converted once, outside the "
      "timing).");

  // --- Point generation likelihood.
  py::class_<PyPotentialPoints>(
      m, "PotentialPointMap",
      "The potential point map of a map (paper Sec. IV), built once; likelihood() scores "
      "arrays of world_from_cam poses. Options as `amloc likelihood`.")
      .def(py::init<const py::object&, uint64_t, int, int, int, const std::optional<camera_t>&>(),
           py::arg("map"), py::kw_only(), py::arg("seed") = 1,
           py::arg("features_per_keyframe") = 100, py::arg("reject_threshold") = 3,
           py::arg("depth_bins") = 20, py::arg("camera") = py::none())
      .def("likelihood", &PyPotentialPoints::Likelihood, py::arg("poses"), py::kw_only(),
           py::arg("threads") = 0, py::arg("mask") = py::none(),
           "Likelihood (N,) of world_from_cam poses; mask: optional 0/1 per potential point.")
      .def(
          "visible_points",
          [](const PyPotentialPoints& p, const py::object& pose) {
            const std::vector<uint32_t> v = p.pm().VisiblePoints(PoseFromObject(pose, "pose").Inverse());
            return py::array_t<uint32_t>(static_cast<py::ssize_t>(v.size()), v.data());
          },
          py::arg("pose"), "Indices of the potential points a world_from_cam view sees.")
      .def("points", &PyPotentialPoints::Points,
           "The potential points as arrays: position (M, 3), probability, keyframe_id, "
           "source_centre (M, 3), feature_idx, depth_bin, depth.")
      .def_property_readonly("summary", &PyPotentialPoints::Summary)
      .def("__len__", [](const PyPotentialPoints& p) { return p.pm().size(); });

  m.def(
      "likelihood",
      [](const py::object& map, const py::object& poses, const py::object& ids, uint64_t seed,
         int features_per_keyframe, int reject_threshold, int depth_bins,
         const std::optional<camera_t>& camera, int threads) {
        const std::vector<Rigid3d> pose_list = PosesFromObject(poses, "poses");
        const std::vector<int64_t> id_list = IdsFromObject(ids, pose_list.size());
        GenerationOptions(seed, features_per_keyframe, reject_threshold, depth_bins, camera);
        PyPotentialPoints pm(map, seed, features_per_keyframe, reject_threshold, depth_bins,
                             camera);
        std::vector<double> like;
        {
          py::gil_scoped_release release;
          like = pm.pm().LikelihoodMany(CamsFromWorld(pose_list), threads);
        }
        py::dict d;
        d["ids"] = py::array_t<int64_t>(static_cast<py::ssize_t>(id_list.size()), id_list.data());
        d["likelihood"] = py::array_t<double>(static_cast<py::ssize_t>(like.size()), like.data());
        d["potential_points"] = pm.pm().size();
        return d;
      },
      py::arg("map"), py::arg("poses"), py::kw_only(), py::arg("ids") = py::none(),
      py::arg("seed") = 1, py::arg("features_per_keyframe") = 100,
      py::arg("reject_threshold") = 3, py::arg("depth_bins") = 20,
      py::arg("camera") = py::none(), py::arg("threads") = 0,
      "`amloc likelihood` on arrays: point generation likelihood (paper Sec. IV) of "
      "world_from_cam poses. Returns a dict: ids, likelihood (N,), potential_points.");

  // --- Recognition model fit (recognition/fit.h).
  m.def(
      "read_measurements",
      [](const py::object& path) {
        const auto records = recognition::ReadMeasurementsCsv(PathString(path));
        const auto n = static_cast<py::ssize_t>(records.size());
        py::list pipeline, protocol, texture;
        py::array_t<uint64_t> seed(n);
        py::array_t<int32_t> view(n), level(n), recognisable(n), recognised(n);
        py::array_t<double> nominal(n), mean_s(n), mean_alpha(n), ratio(n);
        for (py::ssize_t i = 0; i < n; ++i) {
          const auto& r = records[i];
          pipeline.append(r.pipeline);
          protocol.append(r.protocol);
          texture.append(r.texture);
          seed.mutable_at(i) = r.seed;
          view.mutable_at(i) = r.view;
          level.mutable_at(i) = r.level;
          recognisable.mutable_at(i) = r.recognisable;
          recognised.mutable_at(i) = r.recognised;
          nominal.mutable_at(i) = r.nominal;
          mean_s.mutable_at(i) = r.mean_s;
          mean_alpha.mutable_at(i) = r.mean_alpha_deg;
          ratio.mutable_at(i) = r.Ratio();
        }
        py::dict d;
        d["pipeline"] = pipeline;
        d["protocol"] = protocol;
        d["texture"] = texture;
        d["seed"] = seed;
        d["view"] = view;
        d["level"] = level;
        d["nominal"] = nominal;
        d["mean_s"] = mean_s;
        d["mean_alpha_deg"] = mean_alpha;
        d["recognisable"] = recognisable;
        d["recognised"] = recognised;
        d["ratio"] = ratio;
        return d;
      },
      py::arg("path"),
      "Reads a recognition measurement CSV (amloc recognition measure) strictly, as a dict of "
      "columns.");
  m.def(
      "fit_recognition_model",
      [](const py::object& measurements, const std::string& pipeline, bool no_normalize,
         int min_recognisable, const std::string& s0_from, bool explicit_levels) {
        recognition::FitOptions fo;
        fo.pipeline = pipeline;
        fo.normalize = !no_normalize;
        fo.min_recognisable = min_recognisable;
        fo.s0_from = s0_from;
        fo.explicit_levels = explicit_levels;
        fo.Check();
        recognition::FitSummary s;
        std::vector<std::string> paths;
        if (py::isinstance<py::str>(measurements) || py::hasattr(measurements, "__fspath__")) {
          paths.push_back(py::str(py::module_::import("os").attr("fspath")(measurements)));
        } else {
          for (const py::handle h : measurements) {
            paths.push_back(py::str(py::module_::import("os").attr("fspath")(h)));
          }
        }
        {
          py::gil_scoped_release release;
          std::vector<recognition::MeasurementRecord> records;
          for (const std::string& path : paths) {
            const auto r = recognition::ReadMeasurementsCsv(path);
            records.insert(records.end(), r.begin(), r.end());
          }
          s = recognition::FitRecognitionModel(records, fo);
        }
        return FitSummaryDict(s);
      },
      py::arg("measurements"), py::kw_only(), py::arg("pipeline") = "",
      py::arg("no_normalize") = false, py::arg("min_recognisable") = 20,
      py::arg("s0_from") = "joint", py::arg("explicit_levels") = false,
      "`amloc recognition fit` on one measurement CSV or a list of them (pooled): the Eq. 5/6 fit (paper Fig. 7). Returns a "
      "dict: level0 / joint breakpoint fits {S, rms, num_points}, per-level reports, angle "
      "fit, the aggregated curves (arrays), model (amloc.RecognitionModel), report (text).");
  m.def(
      "fit_breakpoints",
      [](const std::vector<double>& s, const std::vector<double>& p) {
        if (s.size() != p.size()) throw InputError("fit_breakpoints", "", "", "s and p differ in length");
        if (s.size() < 4) throw InputError("fit_breakpoints", "", "", "need at least 4 points");
        std::vector<recognition::ScalePoint> pts;
        for (size_t i = 0; i < s.size(); ++i) pts.push_back({s[i], p[i]});
        recognition::BreakpointFit f;
        {
          py::gil_scoped_release release;
          f = recognition::FitBreakpoints(pts);
        }
        return BreakpointFitDict(f);
      },
      py::arg("s"), py::arg("p"),
      "Multi-start least-squares fit of Eq. (6) breakpoints to (s, p) points: {S, rms, "
      "num_points}.");
}

}  // namespace amloc::python
