// Shared glue of the Python bindings: pose arrays in and out, maps given as a
// Map object or a path, small conversions. No algorithms here.
//
// Pose arrays (the CLI's convention, world_from_cam):
//   (N, 7) float64, rows [tx, ty, tz, qw, qx, qy, qz]  (camera centre and
//          camera-to-world rotation, as `--pose` and pose CSV files), or
//   (N, 4, 4) float64 homogeneous world_from_cam matrices; a single pose may
//   be (7,) or (4, 4).
// A C-contiguous float64 array is read in place (no copy); anything else is
// converted once by numpy. Quaternions whose norm differs from 1 by more than
// 1e-6 are rejected as the CLI rejects them; rotation matrices must be
// orthonormal with determinant +1 to 1e-6.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "amloc/geometry/rigid3.h"
#include "amloc/map/map.h"
#include "amloc/measures/recognition_model.h"

namespace amloc::python {

namespace py = pybind11;

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// The float64 C-contiguous array of `obj`: the same object (no copy) when it
// already is one, else numpy's conversion.
DoubleArray AsDoubleArray(const py::handle& obj, const std::string& what);

// Poses (world_from_cam) from an array as described above. `single` (optional)
// receives whether a single pose (7,) / (4, 4) was given. `what` names the
// argument in errors ("poses").
std::vector<Rigid3d> PosesFromObject(const py::handle& obj, const std::string& what,
                                     bool* single = nullptr);
// One pose from a (7,) / (4, 4) array or a "tx,ty,tz,qw,qx,qy,qz" string.
Rigid3d PoseFromObject(const py::handle& obj, const std::string& what);
// (N, 7) array [tx, ty, tz, qw, qx, qy, qz].
py::array_t<double> PosesToArray(const std::vector<Rigid3d>& poses);
// Row [tx, ty, tz, qw, qx, qy, qz].
py::array_t<double> PoseToArray(const Rigid3d& pose);

// Ids of N poses: `ids` (a sequence of integers, length N) or 0..N-1.
std::vector<int64_t> IdsFromObject(const py::handle& ids, size_t n);

// A map given as an amloc.Map or a path (read like the CLI's LoadMap; the
// GIL is released while reading). `holder` keeps a map read from a path.
const Map& MapFromObject(const py::handle& obj, Map* holder);

// A recognition model given as None (the default), an amloc.RecognitionModel
// or a path to a JSON model file.
std::optional<RecognitionModel> RecognitionModelFromObject(const py::handle& obj);

// os.fspath(obj) as a string (str, pathlib.Path, any os.PathLike).
std::string PathString(const py::handle& obj);

// Pointer to the first element of the array the binding reads for `obj`
// (tests compare it with numpy's to show that no copy was made).
uintptr_t PoseBufferAddress(const py::handle& obj);

// Module parts.
void BindMap(py::module_& m);
void BindMeasures(py::module_& m);
void BindCriteria(py::module_& m);
void BindPlanning(py::module_& m);
void BindSlam(py::module_& m);

}  // namespace amloc::python
