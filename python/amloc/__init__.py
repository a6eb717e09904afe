"""amloc: active monocular localization on numpy arrays.

Python bindings of the amloc toolkit (Mostegel, Wendel & Bischof, ICRA 2014):
maps in every format, the localization quality and point generation
likelihood, the covariance criteria and localization trials, the recognition
model and its fit, and one planning cycle. Keyword options carry the names
(snake case of the CLI's long options) and defaults of `amloc quality`,
`amloc likelihood`, `amloc criteria` and `amloc plan`; bad input raises
amloc.InputError (a ValueError) with the CLI's message.

Poses are world_from_cam, as on the command line: (N, 7) rows
[tx, ty, tz, qw, qx, qy, qz] (camera centre, camera-to-world rotation) or
(N, 4, 4) homogeneous matrices. A C-contiguous float64 array is read in place.

See docs/python.md.
"""

from . import _amloc
from ._amloc import (  # noqa: F401  (re-exports)
    InputError,
    InternalError,
    LocalizationQuality,
    Map,
    NotFoundError,
    Planner,
    PotentialPointMap,
    RecognitionModel,
    TrialScene,
    criterion_higher_is_better,
    criterion_names,
    default_true_recognition_model,
    detect_map_format,
    fit_breakpoints,
    format_pose,
    invert_poses,
    look_at,
    map_format_names,
    matrices_to_poses,
    mix_seed,
    parse_pose,
    piecewise_linear_scale,
    poses_to_matrices,
    read_map,
    read_measurements,
    read_poses,
    read_recognition_model,
    set_verbose,
    synth_room,
    write_map,
    write_poses,
)

__version__ = "0.1.0"

for _cls in (InputError, NotFoundError, InternalError):
    _cls.__module__ = "amloc"


def _probability(self, alpha, s, level):
    """p_f = p_alpha(alpha) * p_s(s, level) (Eq. 5); numpy arrays broadcast."""
    return self.p_alpha(alpha) * self.p_scale(s, level)


RecognitionModel.probability = _probability


class Result(dict):
    """A dict of results whose keys are also attributes (r.quality == r["quality"])."""

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def __dir__(self):
        return list(self.keys()) + dir(dict)


def _result(fn):
    def wrapped(*args, **kwargs):
        return Result(fn(*args, **kwargs))

    wrapped.__name__ = fn.__name__
    wrapped.__qualname__ = fn.__name__
    wrapped.__doc__ = fn.__doc__
    wrapped.__wrapped__ = fn
    return wrapped


quality = _result(_amloc.quality)
likelihood = _result(_amloc.likelihood)
criteria = _result(_amloc.criteria)
plan = _result(_amloc.plan)
quality_trajectory = _result(_amloc.quality_trajectory)
fit_recognition_model = _result(_amloc.fit_recognition_model)


def grid_poses(pose, step=0.3, range=1.2, yaw_step=0.2, yaw_range=0.6):  # noqa: A002
    """The planner's candidate grid around a world_from_cam pose, as (N, 7) poses.

    x, y, z offsets -range..range in steps of `step` (z up, the world frame of
    the synthetic rooms), yaw offsets -yaw_range..yaw_range in steps of
    `yaw_step` about +z, applied to the pose's orientation; with the defaults
    9 x 9 x 9 x 7 = 5,103 poses (the paper's grid, the benchmark's case).
    Order: x slowest, then y, z, yaw.
    """
    import numpy as np

    p = np.asarray(pose, dtype=np.float64).reshape(7)
    n = int(np.floor(range / step + 1e-9))
    m = int(np.floor(yaw_range / yaw_step + 1e-9))
    offsets = np.arange(-n, n + 1) * step
    yaws = np.arange(-m, m + 1) * yaw_step
    qw, qx, qy, qz = p[3:]
    out = []
    for dx in offsets:
        for dy in offsets:
            for dz in offsets:
                for dyaw in yaws:
                    # q_yaw * q (rotation about world +z applied on the left).
                    cw, sw = np.cos(dyaw / 2), np.sin(dyaw / 2)
                    w = cw * qw - sw * qz
                    x = cw * qx - sw * qy
                    y = cw * qy + sw * qx
                    z = cw * qz + sw * qw
                    out.append([p[0] + dx, p[1] + dy, p[2] + dz, w, x, y, z])
    return np.ascontiguousarray(out, dtype=np.float64)


__all__ = [
    "InputError", "InternalError", "NotFoundError", "Result",
    "Map", "read_map", "write_map", "detect_map_format", "map_format_names", "synth_room",
    "read_poses", "write_poses", "parse_pose", "format_pose", "poses_to_matrices",
    "matrices_to_poses", "invert_poses", "look_at", "grid_poses",
    "RecognitionModel", "read_recognition_model", "piecewise_linear_scale",
    "read_measurements", "fit_recognition_model", "fit_breakpoints",
    "LocalizationQuality", "quality", "quality_trajectory", "PotentialPointMap", "likelihood",
    "criteria", "criterion_names", "criterion_higher_is_better",
    "default_true_recognition_model", "mix_seed", "TrialScene",
    "Planner", "plan", "set_verbose",
]
