#include "amloc/recognition/fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <tuple>

#include <ceres/ceres.h>
#include <nlohmann/json.hpp>

#include "amloc/core/check.h"
#include "amloc/core/error.h"
#include "amloc/core/logging.h"

namespace amloc::recognition {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// r = p_s(s; S(y)) - p with S0 = e^y0, S_k = S_{k-1} (1 + e^yk): ordered
// and positive for any y; y is box-bounded so that unconstrained directions
// (no data beyond a breakpoint) stay finite and strictly increasing.
struct ScaleResidual {
  double s, p;
  template <typename T>
  bool operator()(const T* y, T* r) const {
    using std::exp;
    const T S0 = exp(y[0]);
    const T S1 = S0 * (T(1.0) + exp(y[1]));
    const T S2 = S1 * (T(1.0) + exp(y[2]));
    const T S3 = S2 * (T(1.0) + exp(y[3]));
    const T x(s);
    T ps;
    if (x <= S0 || x >= S3) {
      ps = T(0.0);
    } else if (x < S1) {
      ps = (x - S0) / (S1 - S0);
    } else if (x <= S2) {
      ps = T(1.0);
    } else {
      ps = (S3 - x) / (S3 - S2);
    }
    r[0] = ps - T(p);
    return true;
  }
};

constexpr double kMinLogS0 = -6.907755278982137;  // log(1e-3)
constexpr double kMaxLogS0 = 4.605170185988092;   // log(100)
constexpr double kMinLogStep = -4.605170185988092;  // ratio S_k / S_{k-1} >= 1.01
constexpr double kMaxLogStep = 4.605170185988092;   // ratio <= 101

Breakpoints FromParams(const double* y) {
  Breakpoints S;
  S[0] = std::exp(y[0]);
  for (int k = 1; k < 4; ++k) S[k] = S[k - 1] * (1.0 + std::exp(y[k]));
  return S;
}

}  // namespace

double ScaleRms(const std::vector<ScalePoint>& points, const Breakpoints& S) {
  if (points.empty()) return kNaN;
  double sum = 0;
  for (const auto& pt : points) sum += std::pow(PScale(pt.s, S) - pt.p, 2);
  return std::sqrt(sum / points.size());
}

BreakpointFit FitBreakpoints(const std::vector<ScalePoint>& points) {
  THROW_CHECK_GE(points.size(), 4u);
  BreakpointFit best;
  best.num_points = static_cast<int>(points.size());
  double best_cost = std::numeric_limits<double>::infinity();
  std::vector<Breakpoints> starts{kPaperPtamS0};
  for (double s0 : {0.03, 0.06, 0.12, 0.25, 0.5, 1.0}) {
    for (double r1 : {1.5, 3.0}) {
      for (double s2 : {1.2, 1.8, 3.0, 6.0, 12.0, 24.0}) {
        for (double r3 : {1.5, 3.0}) {
          if (s0 * r1 >= s2) continue;
          starts.push_back({s0, s0 * r1, s2, s2 * r3});
        }
      }
    }
  }
  for (const Breakpoints& start : starts) {
    double y[4] = {std::log(start[0]), std::log(start[1] / start[0] - 1),
                   std::log(start[2] / start[1] - 1), std::log(start[3] / start[2] - 1)};
    for (int k = 0; k < 4; ++k) {
      y[k] = std::clamp(y[k], k == 0 ? kMinLogS0 : kMinLogStep, k == 0 ? kMaxLogS0 : kMaxLogStep);
    }
    ceres::Problem problem;
    for (const auto& pt : points) {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<ScaleResidual, 1, 4>(new ScaleResidual{pt.s, pt.p}),
          nullptr, y);
    }
    problem.SetParameterLowerBound(y, 0, kMinLogS0);
    problem.SetParameterUpperBound(y, 0, kMaxLogS0);
    for (int k = 1; k < 4; ++k) {
      problem.SetParameterLowerBound(y, k, kMinLogStep);
      problem.SetParameterUpperBound(y, k, kMaxLogStep);
    }
    ceres::Solver::Options opts;
    opts.linear_solver_type = ceres::DENSE_QR;
    opts.max_num_iterations = 100;
    opts.logging_type = ceres::SILENT;
    opts.num_threads = 1;
    ceres::Solver::Summary summary;
    ceres::Solve(opts, &problem, &summary);
    const Breakpoints S = FromParams(y);
    const double rms = ScaleRms(points, S);
    if (std::isfinite(rms) && rms < best_cost - 1e-12) {
      best_cost = rms;
      best.S = S;
      best.rms = rms;
    }
  }
  return best;
}

double AngleRms(const std::vector<AnglePoint>& points, double exponent) {
  if (points.empty()) return kNaN;
  double sum = 0;
  for (const auto& pt : points) sum += std::pow(PAngle(pt.alpha_rad, exponent) - pt.p, 2);
  return std::sqrt(sum / points.size());
}

double FitCosExponent(const std::vector<AnglePoint>& points) {
  THROW_CHECK(!points.empty());
  // Coarse scan, then golden section around the best scan point (log k).
  double lo = std::log(0.05), hi = std::log(20.0);
  double best_x = 0, best_f = std::numeric_limits<double>::infinity();
  const int n = 60;
  for (int i = 0; i <= n; ++i) {
    const double x = lo + (hi - lo) * i / n;
    const double f = AngleRms(points, std::exp(x));
    if (f < best_f) {
      best_f = f;
      best_x = x;
    }
  }
  const double step = (hi - lo) / n;
  double a = std::max(lo, best_x - step), b = std::min(hi, best_x + step);
  const double g = (std::sqrt(5.0) - 1) / 2;
  double c = b - g * (b - a), d = a + g * (b - a);
  double fc = AngleRms(points, std::exp(c)), fd = AngleRms(points, std::exp(d));
  for (int it = 0; it < 60; ++it) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - g * (b - a);
      fc = AngleRms(points, std::exp(c));
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + g * (b - a);
      fd = AngleRms(points, std::exp(d));
    }
  }
  return std::exp((a + b) / 2);
}

std::vector<CurvePoint> AggregateCurves(const std::vector<MeasurementRecord>& records,
                                        const std::string& pipeline, bool normalize,
                                        std::vector<double>* plateaus_out) {
  struct Acc {
    CurvePoint point;
    long recognised = 0, recognisable = 0;
    double sum_s = 0, sum_alpha = 0;
    long alpha_weight = 0;
    std::vector<double> repeat_ratios;
  };
  std::map<std::tuple<std::string, std::string, int, int>, Acc> groups;
  std::vector<long> plateau_num(kNumLevels, 0), plateau_den(kNumLevels, 0);
  for (const auto& r : records) {
    if (r.pipeline != pipeline) continue;
    const std::string texture = r.protocol == "real" ? r.texture : "";
    Acc& a = groups[{r.protocol, texture, r.level, r.view}];
    a.point.protocol = r.protocol;
    a.point.texture = texture;
    a.point.level = r.level;
    a.point.view = r.view;
    a.point.nominal = r.nominal;
    a.recognised += r.recognised;
    a.recognisable += r.recognisable;
    if (r.recognisable > 0) {
      a.sum_s += r.mean_s * r.recognisable;
      if (std::isfinite(r.mean_alpha_deg)) {
        a.sum_alpha += r.mean_alpha_deg * r.recognisable;
        a.alpha_weight += r.recognisable;
      }
    }
    if (r.recognisable >= 5) a.repeat_ratios.push_back(r.Ratio());
    const bool identical = ((r.protocol == "closer" || r.protocol == "away") &&
                            std::abs(r.nominal - 1.0) < 1e-9) ||
                           (r.protocol == "arc" && std::abs(r.nominal) < 1e-9);
    if (identical) {
      plateau_num[r.level] += r.recognised;
      plateau_den[r.level] += r.recognisable;
    }
  }
  std::vector<double> plateaus(kNumLevels, 1.0);
  if (normalize) {
    for (int l = 0; l < kNumLevels; ++l) {
      if (plateau_den[l] > 0 && plateau_num[l] > 0) {
        plateaus[l] = static_cast<double>(plateau_num[l]) / plateau_den[l];
      }
    }
  }
  if (plateaus_out) *plateaus_out = plateaus;
  std::vector<CurvePoint> out;
  for (auto& [key, a] : groups) {
    CurvePoint p = a.point;
    p.recognisable = static_cast<int>(a.recognisable);
    p.repeats = static_cast<int>(a.repeat_ratios.size());
    p.ratio = a.recognisable > 0 ? static_cast<double>(a.recognised) / a.recognisable : kNaN;
    p.s = a.recognisable > 0 ? a.sum_s / a.recognisable : kNaN;
    p.alpha_deg = a.alpha_weight > 0 ? a.sum_alpha / a.alpha_weight : kNaN;
    double mean = 0, var = 0;
    for (double v : a.repeat_ratios) mean += v;
    if (!a.repeat_ratios.empty()) mean /= a.repeat_ratios.size();
    for (double v : a.repeat_ratios) var += (v - mean) * (v - mean);
    p.spread = a.repeat_ratios.size() > 1 ? std::sqrt(var / (a.repeat_ratios.size() - 1)) : 0.0;
    p.normalized = p.protocol == "real" ? p.ratio : p.ratio / plateaus[p.level];
    out.push_back(p);
  }
  // Order: protocol, texture, level, then the scale/angle axis.
  std::sort(out.begin(), out.end(), [](const CurvePoint& a, const CurvePoint& b) {
    return std::tie(a.protocol, a.texture, a.level, a.view) <
           std::tie(b.protocol, b.texture, b.level, b.view);
  });
  return out;
}

void FitOptions::Check() const {
  if (s0_from != "joint" && s0_from != "level0") {
    throw InputError("fit options", "", "s0_from", "must be \"joint\" or \"level0\"");
  }
  if (min_recognisable < 1) throw InputError("fit options", "", "min_recognisable", "must be >= 1");
}

FitSummary FitRecognitionModel(const std::vector<MeasurementRecord>& records,
                               const FitOptions& options) {
  options.Check();
  std::set<std::string> pipelines;
  for (const auto& r : records) pipelines.insert(r.pipeline);
  FitSummary out;
  if (options.pipeline.empty()) {
    if (pipelines.size() != 1) {
      throw InputError("measurements", "", "pipeline",
                       pipelines.empty() ? "no records"
                                         : "records of several pipelines; choose one with --pipeline");
    }
    out.pipeline = *pipelines.begin();
  } else {
    if (!pipelines.count(options.pipeline)) {
      throw InputError("measurements", "", "pipeline", "no records of pipeline '" + options.pipeline + "'");
    }
    out.pipeline = options.pipeline;
  }
  std::vector<double> plateaus;
  out.curves = AggregateCurves(records, out.pipeline, options.normalize, &plateaus);

  std::vector<std::vector<ScalePoint>> per_level(kNumLevels);
  std::vector<ScalePoint> joint;
  std::vector<AnglePoint> angle;
  for (const auto& c : out.curves) {
    if (c.recognisable < options.min_recognisable || !std::isfinite(c.normalized)) continue;
    if (c.protocol == "closer" || c.protocol == "away") {
      per_level[c.level].push_back({c.s, c.normalized});
      joint.push_back({c.s / std::ldexp(1.0, c.level), c.normalized});
    } else if (c.protocol == "arc" && std::isfinite(c.alpha_deg)) {
      angle.push_back({c.alpha_deg * kPi / 180.0, c.normalized});
    }
  }
  if (per_level[0].size() < 4) {
    throw InputError("measurements", "", "closer/away",
                     "fewer than 4 level-0 scale points with >= " +
                         std::to_string(options.min_recognisable) +
                         " recognisable features; cannot fit Eq. (6)");
  }
  out.level0 = FitBreakpoints(per_level[0]);
  out.joint = FitBreakpoints(joint);
  for (int l = 0; l < kNumLevels; ++l) {
    LevelReport rep;
    rep.level = l;
    rep.plateau = plateaus[l];
    const auto& pts = per_level[l];
    if (pts.size() >= 4) {
      rep.fit = FitBreakpoints(pts);
    } else {
      rep.fit.num_points = static_cast<int>(pts.size());
      rep.fit.rms = kNaN;
    }
    rep.s_min = std::numeric_limits<double>::infinity();
    rep.s_max = -rep.s_min;
    for (const auto& p : pts) {
      rep.s_min = std::min(rep.s_min, p.s);
      rep.s_max = std::max(rep.s_max, p.s);
    }
    for (int k = 0; k < 4; ++k) {
      // 2% inside the range: a breakpoint pushed onto the last sample by the
      // optimiser (flat cost beyond it) is not identified.
      rep.identified[k] = !pts.empty() && rep.fit.S[k] >= 1.02 * rep.s_min &&
                          rep.fit.S[k] <= rep.s_max / 1.02;
    }
    rep.rms_level0_rule = ScaleRms(pts, ScaleBreakpoints(out.level0.S, l));
    rep.rms_joint_rule = ScaleRms(pts, ScaleBreakpoints(out.joint.S, l));
    rep.rms_paper = ScaleRms(pts, ScaleBreakpoints(kPaperPtamS0, l));
    out.levels.push_back(rep);
  }
  out.angle_points = static_cast<int>(angle.size());
  if (!angle.empty()) {
    out.angle_rms_cos = AngleRms(angle, 1.0);
    out.angle_exponent = FitCosExponent(angle);
    out.angle_rms_cos_power = AngleRms(angle, out.angle_exponent);
  } else {
    out.angle_rms_cos = out.angle_rms_cos_power = kNaN;
  }
  RecognitionModel& m = out.model;
  const bool use_power = !angle.empty() && out.angle_rms_cos - out.angle_rms_cos_power > 0.02 &&
                         out.angle_rms_cos_power < 0.8 * out.angle_rms_cos;
  m.angle_model = use_power ? "cos_power" : "cos";
  m.angle_exponent = use_power ? out.angle_exponent : 1.0;
  m.s0 = options.s0_from == "joint" ? out.joint.S : out.level0.S;
  if (options.explicit_levels) {
    for (const auto& rep : out.levels) {
      m.levels.push_back(rep.fit.num_points >= 4 ? rep.fit.S : ScaleBreakpoints(m.s0, rep.level));
    }
  }
  // Real-image check: the (unnormalised) model against the real ratios.
  double sum = 0;
  for (const auto& c : out.curves) {
    if (c.protocol != "real" || c.recognisable < options.min_recognisable) continue;
    const double alpha = std::isfinite(c.alpha_deg) ? c.alpha_deg * kPi / 180.0 : 0.0;
    sum += std::pow(m.Probability(alpha, c.s, c.level) - c.ratio, 2);
    ++out.real_points;
  }
  out.real_rms = out.real_points > 0 ? std::sqrt(sum / out.real_points) : kNaN;
  m.source = "amloc recognition fit: pipeline " + out.pipeline + ", " +
             std::to_string(records.size()) + " measurement records";
  m.fit_json = out.ToJson();
  return out;
}

namespace {
nlohmann::ordered_json Num(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}
}  // namespace

std::string FitSummary::ToJson() const {
  nlohmann::ordered_json j;
  j["pipeline"] = pipeline;
  j["paper_ptam_s0"] = kPaperPtamS0;
  j["joint"] = {{"s0", joint.S}, {"rms", Num(joint.rms)}, {"points", joint.num_points}};
  j["level0_only"] = {{"s0", level0.S}, {"rms", Num(level0.rms)}, {"points", level0.num_points}};
  auto& lv = j["per_level"] = nlohmann::ordered_json::array();
  for (const auto& r : levels) {
    lv.push_back({{"level", r.level},
                  {"breakpoints", r.fit.S},
                  {"rms", Num(r.fit.rms)},
                  {"points", r.fit.num_points},
                  {"s_range", {Num(r.s_min), Num(r.s_max)}},
                  {"identified", r.identified},
                  {"plateau", Num(r.plateau)},
                  {"rms_level0_rule", Num(r.rms_level0_rule)},
                  {"rms_joint_rule", Num(r.rms_joint_rule)},
                  {"rms_paper", Num(r.rms_paper)}});
  }
  j["angle"] = {{"points", angle_points},
                {"rms_cos", Num(angle_rms_cos)},
                {"cos_power_exponent", Num(angle_exponent)},
                {"rms_cos_power", Num(angle_rms_cos_power)}};
  j["real_check"] = {{"points", real_points}, {"rms", Num(real_rms)}};
  return j.dump();
}

std::string FitSummary::BriefReport() const {
  std::ostringstream s;
  s.precision(4);
  auto bp = [&](const Breakpoints& b) {
    std::ostringstream t;
    t.precision(4);
    t << "[" << b[0] << ", " << b[1] << ", " << b[2] << ", " << b[3] << "]";
    return t.str();
  };
  s << "pipeline " << pipeline << "\n";
  s << "  joint S0 (S_l = S0 2^l): " << bp(joint.S) << "  rms " << joint.rms << " (" << joint.num_points << " points)\n";
  s << "  level-0 S0:              " << bp(level0.S) << "  rms " << level0.rms << "\n";
  s << "  paper PTAM S0:           " << bp(kPaperPtamS0) << "\n";
  for (const auto& r : levels) {
    s << "  level " << r.level << ": free " << bp(r.fit.S) << " rms " << r.fit.rms
      << " | rms level0*2^l " << r.rms_level0_rule << ", joint*2^l " << r.rms_joint_rule
      << ", paper " << r.rms_paper << " | plateau " << r.plateau << "\n";
  }
  s << "  angle: rms cos " << angle_rms_cos << ", cos^" << angle_exponent << " rms "
    << angle_rms_cos_power << " -> " << model.angle_model << "\n";
  s << "  real-image check: rms " << real_rms << " over " << real_points << " points\n";
  return s.str();
}

}  // namespace amloc::recognition
