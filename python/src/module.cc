// The extension module amloc._amloc: exceptions, pose-array glue, and the
// registration of the module parts (bind_*.cc). The package amloc
// (python/amloc/__init__.py) re-exports everything.
#include <cmath>
#include <string>

#include <Eigen/Geometry>

#include "amloc/core/error.h"
#include "amloc/core/logging.h"
#include "amloc/map/map_io.h"
#include "amloc/map/pose_io.h"
#include "common.h"

namespace amloc::python {
namespace {

// Python classes of the C++ exceptions (created in PYBIND11_MODULE; they live
// as long as the module, so the handles are never released).
py::handle g_input_error;
py::handle g_not_found_error;
py::handle g_internal_error;

void RaiseInputError(py::handle cls, const InputError& e) {
  py::object exc = cls(py::str(e.what()));
  exc.attr("source") = e.source();
  exc.attr("record") = e.record();
  exc.attr("field") = e.field();
  exc.attr("message") = e.message();
  PyErr_SetObject(cls.ptr(), exc.ptr());
}

bool IsPathLike(const py::handle& obj) {
  return py::isinstance<py::str>(obj) || py::hasattr(obj, "__fspath__");
}

Rigid3d PoseFromRow(const double* r, const std::string& what, const std::string& record) {
  for (int k = 0; k < 7; ++k) {
    if (!std::isfinite(r[k])) {
      throw InputError(what, record, "pose", "non-finite value " + std::to_string(r[k]));
    }
  }
  const Eigen::Quaterniond q = CheckedQuaternion(r[3], r[4], r[5], r[6], what, record);
  return Rigid3d(q, Eigen::Vector3d(r[0], r[1], r[2]));
}

Rigid3d PoseFromMatrix(const double* m, const std::string& what, const std::string& record) {
  Eigen::Matrix4d T;
  for (int i = 0; i < 4; ++i) {
    for (int j = 0; j < 4; ++j) {
      T(i, j) = m[4 * i + j];
      if (!std::isfinite(T(i, j))) {
        throw InputError(what, record, "pose", "non-finite matrix entry");
      }
    }
  }
  if (std::abs(T(3, 0)) > 1e-9 || std::abs(T(3, 1)) > 1e-9 || std::abs(T(3, 2)) > 1e-9 ||
      std::abs(T(3, 3) - 1.0) > 1e-9) {
    throw InputError(what, record, "pose", "the last row of a 4x4 pose must be [0, 0, 0, 1]");
  }
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const double ortho = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (ortho > 1e-6 || R.determinant() < 0) {
    throw InputError(what, record, "pose",
                     "the rotation block is not a rotation (R^T R != I or det < 0 beyond 1e-6)");
  }
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();  // the same rotation; qw >= 0 as written
  return Rigid3d(q, T.block<3, 1>(0, 3));
}

}  // namespace

std::string PathString(const py::handle& obj) {
  return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
}

DoubleArray AsDoubleArray(const py::handle& obj, const std::string& what) {
  DoubleArray arr = DoubleArray::ensure(obj);
  if (!arr) {
    PyErr_Clear();
    throw InputError(what, "", "", "expected an array of numbers");
  }
  return arr;
}

std::vector<Rigid3d> PosesFromObject(const py::handle& obj, const std::string& what,
                                     bool* single) {
  if (py::isinstance<py::str>(obj)) {
    if (single) *single = true;
    return {ParsePoseString(obj.cast<std::string>(), what)};
  }
  const DoubleArray arr = AsDoubleArray(obj, what);
  const double* data = arr.data();
  std::vector<Rigid3d> poses;
  const auto nd = arr.ndim();
  const bool is_single = (nd == 1 && arr.shape(0) == 7) ||
                         (nd == 2 && arr.shape(0) == 4 && arr.shape(1) == 4);
  if (single) *single = is_single;
  if (nd == 1 && arr.shape(0) == 7) return {PoseFromRow(data, what, "row 0")};
  if (nd == 2 && arr.shape(0) == 4 && arr.shape(1) == 4) {
    return {PoseFromMatrix(data, what, "matrix 0")};
  }
  if (nd == 2 && arr.shape(1) == 7) {
    const size_t n = static_cast<size_t>(arr.shape(0));
    poses.reserve(n);
    for (size_t i = 0; i < n; ++i) {
      poses.push_back(PoseFromRow(data + 7 * i, what, "row " + std::to_string(i)));
    }
    return poses;
  }
  if (nd == 3 && arr.shape(1) == 4 && arr.shape(2) == 4) {
    const size_t n = static_cast<size_t>(arr.shape(0));
    poses.reserve(n);
    for (size_t i = 0; i < n; ++i) {
      poses.push_back(PoseFromMatrix(data + 16 * i, what, "matrix " + std::to_string(i)));
    }
    return poses;
  }
  std::string shape = "(";
  for (py::ssize_t d = 0; d < nd; ++d) {
    shape += (d ? ", " : "") + std::to_string(arr.shape(d));
  }
  shape += nd == 1 ? ",)" : ")";
  throw InputError(what, "", "shape",
                   "expected (N, 7) rows tx,ty,tz,qw,qx,qy,qz or (N, 4, 4) world_from_cam "
                   "matrices (or one pose (7,) / (4, 4)), got " + shape);
}

Rigid3d PoseFromObject(const py::handle& obj, const std::string& what) {
  bool single = false;
  std::vector<Rigid3d> poses = PosesFromObject(obj, what, &single);
  if (!single) throw InputError(what, "", "shape", "expected one pose, (7,) or (4, 4)");
  return poses.front();
}

py::array_t<double> PosesToArray(const std::vector<Rigid3d>& poses) {
  py::array_t<double> out({static_cast<py::ssize_t>(poses.size()), py::ssize_t{7}});
  auto r = out.mutable_unchecked<2>();
  for (size_t i = 0; i < poses.size(); ++i) {
    const Rigid3d& p = poses[i];
    const double v[7] = {p.translation.x(), p.translation.y(), p.translation.z(),
                         p.rotation.w(),    p.rotation.x(),    p.rotation.y(),
                         p.rotation.z()};
    for (int k = 0; k < 7; ++k) r(i, k) = v[k];
  }
  return out;
}

py::array_t<double> PoseToArray(const Rigid3d& p) {
  py::array_t<double> out(py::ssize_t{7});
  auto r = out.mutable_unchecked<1>();
  const double v[7] = {p.translation.x(), p.translation.y(), p.translation.z(), p.rotation.w(),
                       p.rotation.x(),    p.rotation.y(),    p.rotation.z()};
  for (int k = 0; k < 7; ++k) r(k) = v[k];
  return out;
}

std::vector<int64_t> IdsFromObject(const py::handle& ids, size_t n) {
  std::vector<int64_t> out;
  if (ids.is_none()) {
    out.resize(n);
    for (size_t i = 0; i < n; ++i) out[i] = static_cast<int64_t>(i);
    return out;
  }
  py::array_t<int64_t, py::array::c_style | py::array::forcecast> arr =
      py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(ids);
  if (!arr || arr.ndim() != 1) {
    PyErr_Clear();
    throw InputError("ids", "", "", "expected a 1-D sequence of integer pose ids");
  }
  if (static_cast<size_t>(arr.shape(0)) != n) {
    throw InputError("ids", "", "", "got " + std::to_string(arr.shape(0)) + " ids for " +
                                        std::to_string(n) + " poses");
  }
  out.assign(arr.data(), arr.data() + n);
  return out;
}

const Map& MapFromObject(const py::handle& obj, Map* holder) {
  if (py::isinstance<Map>(obj)) return obj.cast<const Map&>();
  if (IsPathLike(obj)) {
    const std::string path = PathString(obj);
    py::gil_scoped_release release;
    *holder = ReadMap(path);
    return *holder;
  }
  throw InputError("map", "", "", "expected an amloc.Map or a path to a map");
}

std::optional<RecognitionModel> RecognitionModelFromObject(const py::handle& obj) {
  if (obj.is_none()) return std::nullopt;
  if (py::isinstance<RecognitionModel>(obj)) return obj.cast<RecognitionModel>();
  if (IsPathLike(obj)) return RecognitionModel::FromJsonFile(PathString(obj));
  throw InputError("recognition_model", "", "",
                   "expected an amloc.RecognitionModel or a path to a JSON model file");
}

uintptr_t PoseBufferAddress(const py::handle& obj) {
  const DoubleArray arr = AsDoubleArray(obj, "poses");
  return reinterpret_cast<uintptr_t>(arr.data());
}

}  // namespace amloc::python

PYBIND11_MODULE(_amloc, m) {
  namespace py = pybind11;
  using namespace amloc::python;
  m.doc() =
      "amloc: active monocular localization (Mostegel, Wendel & Bischof, ICRA 2014) on numpy "
      "arrays. Import the package `amloc`, not this module.";

  py::exception<amloc::InputError> input_error(m, "InputError", PyExc_ValueError);
  py::exception<amloc::NotFoundError> not_found(m, "NotFoundError", input_error.ptr());
  py::exception<amloc::InternalError> internal(m, "InternalError", PyExc_RuntimeError);
  g_input_error = input_error.release();
  g_not_found_error = not_found.release();
  g_internal_error = internal.release();
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const amloc::NotFoundError& e) {
      RaiseInputError(g_not_found_error, e);
    } catch (const amloc::InputError& e) {
      RaiseInputError(g_input_error, e);
    } catch (const amloc::InternalError& e) {
      PyErr_SetString(g_internal_error.ptr(), e.what());
    }
  });

  // Logs (glog) go to stderr, warnings and above, as in the CLI without -v.
  if (google::IsGoogleLoggingInitialized()) {
    FLAGS_logtostderr = true;
    FLAGS_minloglevel = 1;
  } else {
    amloc::InitLogging("amloc-python", false);
  }
  m.def(
      "set_verbose", [](bool verbose) { FLAGS_minloglevel = verbose ? 0 : 1; },
      py::arg("verbose") = true,
      "Log progress (INFO) to stderr, as the CLI's -v; False: warnings and errors only.");

  m.def("_pose_buffer_address", &PoseBufferAddress, py::arg("poses"),
        "Address of the float64 buffer the bindings read for `poses` (equal to "
        "poses.ctypes.data when no copy is made).");

  BindMap(m);
  BindMeasures(m);
  BindCriteria(m);
  BindPlanning(m);
  BindSlam(m);
}
