// The criteria (quality, likelihood, D/E/T-optimality) and the localization
// trials on arrays of poses: `amloc criteria` with the same keywords,
// defaults, checks and messages, and the trial scene of criteria/trials.h.
#include <cmath>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "amloc/core/error.h"
#include "amloc/criteria/evaluator.h"
#include "amloc/criteria/trials.h"
#include "amloc/map/map_io.h"
#include "common.h"

namespace amloc::python {
namespace {

TrialOptions MakeTrialOptions(int trials, uint64_t seed, double pixel_noise, double outlier_share,
                              int min_inliers, double max_position_error,
                              double max_rotation_error_deg, bool motion_prior) {
  TrialOptions to;
  to.repetitions = std::max(1, trials);
  to.seed = seed;
  to.pixel_noise = pixel_noise;
  to.outlier_share = outlier_share;
  to.min_inliers = min_inliers;
  to.max_position_error = max_position_error;
  to.max_rotation_error_deg = max_rotation_error_deg;
  to.use_motion_prior = motion_prior;
  const std::string problems = to.Check();
  if (!problems.empty()) throw InputError("trial options", "", "", problems);
  return to;
}

RecognitionModel TrueModel(const py::object& obj) {
  if (auto m = RecognitionModelFromObject(obj)) return *m;
  return DefaultTrueRecognitionModel();
}

py::dict SummariesToDict(const std::vector<TrialSummary>& s) {
  const auto n = static_cast<py::ssize_t>(s.size());
  py::array_t<double> rate(n), inliers(n), recognised(n), pos(n), rot(n);
  py::array_t<int32_t> reps(n), succ(n), visible(n);
  for (py::ssize_t i = 0; i < n; ++i) {
    rate.mutable_at(i) = s[i].success_rate;
    inliers.mutable_at(i) = s[i].mean_inliers;
    recognised.mutable_at(i) = s[i].mean_recognised;
    pos.mutable_at(i) = s[i].median_position_error;
    rot.mutable_at(i) = s[i].median_rotation_error_deg;
    reps.mutable_at(i) = s[i].repetitions;
    succ.mutable_at(i) = s[i].successes;
    visible.mutable_at(i) = s[i].visible_points;
  }
  py::dict d;
  d["success_rate"] = rate;
  d["repetitions"] = reps;
  d["successes"] = succ;
  d["visible_points"] = visible;
  d["mean_recognised"] = recognised;
  d["mean_inliers"] = inliers;
  d["median_position_error"] = pos;
  d["median_rotation_error_deg"] = rot;
  return d;
}

py::dict OutcomeDict(const TrialOutcome& o) {
  py::dict d;
  d["success"] = o.success;
  d["pnp_ok"] = o.pnp_ok;
  d["visible_points"] = o.visible_points;
  d["recognised"] = o.recognised;
  d["matches"] = o.matches;
  d["inliers"] = o.inliers;
  d["position_error"] = o.position_error;
  d["rotation_error_deg"] = o.rotation_error_deg;
  return d;
}

// A TrialScene that keeps nothing borrowed (it copies what it needs).
struct PyTrialScene {
  std::unique_ptr<TrialScene> scene;
};

}  // namespace

void BindCriteria(py::module_& m) {
  m.def("criterion_names", &AllCriterionNames, "Criterion names in output order.");
  m.def("criterion_higher_is_better", &CriterionHigherIsBetter, py::arg("criterion"));
  m.def("default_true_recognition_model", &DefaultTrueRecognitionModel,
        "The trials' default true recognition model (cos^2, S0 = 0.2, 0.35, 1.3, 2.0).");
  m.def("mix_seed", &MixSeed, py::arg("seed"), py::arg("key"),
        "SplitMix64 of (seed, key): the per-pose seed `amloc criteria --trials` uses.");

  m.def(
      "criteria",
      [](const py::object& map_obj, const py::object& poses, const py::object& ids, int trials,
         const py::object& truth_obj, uint64_t seed, double sigma,
         const py::object& recognition_model, const py::object& true_recognition_model,
         double pixel_noise, double outlier_share, int min_inliers, double max_position_error,
         double max_rotation_error_deg, bool motion_prior, bool ceres) {
        const std::vector<Rigid3d> pose_list = PosesFromObject(poses, "poses");
        const std::vector<int64_t> id_list = IdsFromObject(ids, pose_list.size());
        if (trials < 0) throw InputError("--trials", "", "trials", "must be >= 0");
        CriteriaOptions co;
        co.fisher.pixel_sigma = sigma;
        if (!(sigma > 0)) throw InputError("--sigma", "", "sigma", "must be > 0");
        if (auto model = RecognitionModelFromObject(recognition_model)) {
          co.quality.recognition = *model;
        }
        co.groups = {"quality", "likelihood", "fisher", "fisher_expected"};
        if (ceres) co.groups.push_back("ceres");
        const TrialOptions to =
            MakeTrialOptions(trials, seed, pixel_noise, outlier_share, min_inliers,
                             max_position_error, max_rotation_error_deg, motion_prior);
        const RecognitionModel true_model = TrueModel(true_recognition_model);
        Map holder, truth_holder;
        std::string name = "map";
        if (!py::isinstance<Map>(map_obj)) {
          name = py::str(py::module_::import("os").attr("fspath")(map_obj)).cast<std::string>();
        }
        const Map& map = MapFromObject(map_obj, &holder);
        if (map.points().empty()) throw InputError(name, "", "points", "the map has no points");
        if (map.keyframes().empty()) {
          throw InputError(name, "", "keyframes", "the map has no keyframes");
        }
        const Map* truth = &map;
        if (trials > 0 && !truth_obj.is_none()) truth = &MapFromObject(truth_obj, &truth_holder);

        const auto& names = AllCriterionNames();
        const size_t n = pose_list.size();
        std::vector<CriteriaValues> values(n);
        std::vector<TrialSummary> summaries;
        {
          py::gil_scoped_release release;
          const CriteriaEvaluator evaluator(map, co);
          std::unique_ptr<TrialScene> scene;
          if (trials > 0) scene = std::make_unique<TrialScene>(*truth, map, true_model);
          for (size_t k = 0; k < n; ++k) {
            values[k] = evaluator.Evaluate(pose_list[k]);
            if (scene) {
              TrialOptions per_pose = to;
              per_pose.seed = MixSeed(seed, static_cast<uint64_t>(id_list[k]));
              summaries.push_back(scene->RunTrials(pose_list[k], std::nullopt, per_pose));
            }
          }
        }
        py::dict d;
        d["ids"] = py::array_t<int64_t>(static_cast<py::ssize_t>(n), id_list.data());
        for (size_t c = 0; c < names.size(); ++c) {
          const std::string group = CriterionGroup(names[c]);
          if (std::find(co.groups.begin(), co.groups.end(), group) == co.groups.end()) continue;
          py::array_t<double> a(static_cast<py::ssize_t>(n));
          for (size_t k = 0; k < n; ++k) a.mutable_at(k) = values[k].values[c];
          d[py::str(names[c])] = a;
        }
        const auto& groups = CriterionTimingGroups();
        py::dict times;
        for (size_t g = 0; g < groups.size(); ++g) {
          if (std::find(co.groups.begin(), co.groups.end(), groups[g]) == co.groups.end()) continue;
          py::array_t<double> a(static_cast<py::ssize_t>(n));
          for (size_t k = 0; k < n; ++k) a.mutable_at(k) = values[k].time_us[g];
          times[py::str(groups[g])] = a;
        }
        d["time_us"] = times;
        py::list status;
        py::array_t<uint64_t> visible(static_cast<py::ssize_t>(n));
        for (size_t k = 0; k < n; ++k) {
          status.append(FisherStatusName(values[k].fisher_status));
          visible.mutable_at(k) = values[k].visible_points;
        }
        d["fisher_status"] = status;
        d["visible_points"] = visible;
        if (trials > 0) {
          const py::dict t = SummariesToDict(summaries);
          d["trial_success_rate"] = t["success_rate"];
          d["trial_repetitions"] = t["repetitions"];
          d["trial_mean_inliers"] = t["mean_inliers"];
          d["trial_median_position_error"] = t["median_position_error"];
          d["trial_median_rotation_error_deg"] = t["median_rotation_error_deg"];
        }
        return d;
      },
      py::arg("map"), py::arg("poses"), py::kw_only(), py::arg("ids") = py::none(),
      py::arg("trials") = 0, py::arg("truth") = py::none(), py::arg("seed") = 1,
      py::arg("sigma") = 1.0, py::arg("recognition_model") = py::none(),
      py::arg("true_recognition_model") = py::none(), py::arg("pixel_noise") = 1.0,
      py::arg("outlier_share") = 0.1, py::arg("min_inliers") = 15,
      py::arg("max_position_error") = 0.05, py::arg("max_rotation_error_deg") = 1.0,
      py::arg("motion_prior") = false, py::arg("ceres") = false,
      "`amloc criteria` on arrays: quality, likelihood, D/E/T-optimality (and t_opt_ceres with "
      "ceres=True) of world_from_cam poses, one array (N,) per criterion (-inf/+inf for a "
      "singular information, where the CLI prints null), fisher_status, visible_points, "
      "time_us per group; with trials=M > 0 the localization trials' trial_success_rate, "
      "trial_repetitions, trial_mean_inliers, trial_median_position_error, "
      "trial_median_rotation_error_deg (per-pose seed mix_seed(seed, id), as the CLI).");

  py::class_<PyTrialScene>(
      m, "TrialScene",
      "The scene of the localization trials (criteria/trials.h): truth supplies the exact "
      "geometry, map the 3D points given to PnP (default: the truth itself).")
      .def(py::init([](const py::object& truth_obj, const py::object& map_obj,
                       const py::object& true_recognition_model,
                       const std::optional<camera_t>& camera) {
             Map truth_holder, map_holder;
             const Map& truth = MapFromObject(truth_obj, &truth_holder);
             const Map& map = map_obj.is_none() ? truth : MapFromObject(map_obj, &map_holder);
             const RecognitionModel model = TrueModel(true_recognition_model);
             PyTrialScene s;
             py::gil_scoped_release release;
             s.scene = std::make_unique<TrialScene>(truth, map, model,
                                                    camera.value_or(kInvalidCameraId));
             return s;
           }),
           py::arg("truth"), py::arg("map") = py::none(), py::kw_only(),
           py::arg("true_recognition_model") = py::none(), py::arg("camera") = py::none())
      .def(
          "run_trials",
          [](const PyTrialScene& s, const py::object& poses, const py::object& ids, int trials,
             uint64_t seed, double pixel_noise, double outlier_share, int min_inliers,
             double max_position_error, double max_rotation_error_deg, bool motion_prior) {
            if (trials < 1) throw InputError("--trials", "", "trials", "must be >= 1");
            const std::vector<Rigid3d> pose_list = PosesFromObject(poses, "poses");
            const std::vector<int64_t> id_list = IdsFromObject(ids, pose_list.size());
            const TrialOptions to =
                MakeTrialOptions(trials, seed, pixel_noise, outlier_share, min_inliers,
                                 max_position_error, max_rotation_error_deg, motion_prior);
            std::vector<TrialSummary> out;
            {
              py::gil_scoped_release release;
              for (size_t k = 0; k < pose_list.size(); ++k) {
                TrialOptions per_pose = to;
                per_pose.seed = MixSeed(seed, static_cast<uint64_t>(id_list[k]));
                out.push_back(s.scene->RunTrials(pose_list[k], std::nullopt, per_pose));
              }
            }
            py::dict d = SummariesToDict(out);
            d["ids"] = py::array_t<int64_t>(static_cast<py::ssize_t>(id_list.size()),
                                            id_list.data());
            return d;
          },
          py::arg("poses"), py::kw_only(), py::arg("ids") = py::none(), py::arg("trials") = 10,
          py::arg("seed") = 1, py::arg("pixel_noise") = 1.0, py::arg("outlier_share") = 0.1,
          py::arg("min_inliers") = 15, py::arg("max_position_error") = 0.05,
          py::arg("max_rotation_error_deg") = 1.0, py::arg("motion_prior") = false,
          "`trials` repetitions per world_from_cam pose (seed mix_seed(seed, id) per pose, as "
          "`amloc criteria --trials`); returns arrays success_rate, repetitions, successes, "
          "visible_points, mean_recognised, mean_inliers, median_position_error, "
          "median_rotation_error_deg.")
      .def(
          "run_trial",
          [](const PyTrialScene& s, const py::object& pose, uint64_t seed,
             const py::object& prior, double pixel_noise, double outlier_share,
             int min_inliers, double max_position_error, double max_rotation_error_deg,
             bool motion_prior) {
            const Rigid3d p = PoseFromObject(pose, "pose");
            std::optional<Rigid3d> pr;
            if (!prior.is_none()) pr = PoseFromObject(prior, "prior");
            const TrialOptions to =
                MakeTrialOptions(1, seed, pixel_noise, outlier_share, min_inliers,
                                 max_position_error, max_rotation_error_deg, motion_prior);
            TrialOutcome o;
            {
              py::gil_scoped_release release;
              o = s.scene->RunTrial(p, pr, to, seed);
            }
            return OutcomeDict(o);
          },
          py::arg("pose"), py::arg("seed"), py::kw_only(), py::arg("prior") = py::none(),
          py::arg("pixel_noise") = 1.0, py::arg("outlier_share") = 0.1,
          py::arg("min_inliers") = 15, py::arg("max_position_error") = 0.05,
          py::arg("max_rotation_error_deg") = 1.0, py::arg("motion_prior") = false,
          "One trial with an explicit seed; prior (world_from_cam) is used with "
          "motion_prior=True (None: the perturbed truth).")
      .def(
          "recognition_probability",
          [](const PyTrialScene& s, const py::object& centre_obj) {
            const DoubleArray c = AsDoubleArray(centre_obj, "centre");
            if (c.ndim() != 1 || c.shape(0) != 3) {
              throw InputError("centre", "", "", "expected a camera centre (3,)");
            }
            const Eigen::Vector3d centre(c.at(0), c.at(1), c.at(2));
            const size_t n = s.scene->points().size();
            py::array_t<double> p(static_cast<py::ssize_t>(n));
            for (size_t i = 0; i < n; ++i) p.mutable_at(i) = s.scene->RecognitionProbability(i, centre);
            return p;
          },
          py::arg("centre"), "p_f of every scene point (true model) from a camera centre.")
      .def_property_readonly("num_points",
                             [](const PyTrialScene& s) { return s.scene->points().size(); })
      .def_property_readonly("recognition",
                             [](const PyTrialScene& s) { return s.scene->recognition(); });
}

}  // namespace amloc::python
