"""Fixtures of the Python binding tests: the CLI binary, a synthesized room
written by the CLI, and query poses around one of its keyframes."""

import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import amloc

SOURCE_DIR = pathlib.Path(
    os.environ.get("AMLOC_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))


def _binary():
    path = os.environ.get("AMLOC_BINARY")
    if path:
        return pathlib.Path(path)
    return SOURCE_DIR / "build" / "bin" / "amloc"


@pytest.fixture(scope="session")
def cli():
    """Runs `amloc ARGS...`; returns the CompletedProcess (text)."""
    binary = _binary()
    if not binary.exists():
        pytest.fail(f"the amloc CLI is not built: {binary} (set AMLOC_BINARY)")

    def run(*args, check=True):
        proc = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True,
                              env={**os.environ, "AMLOC_NO_PROGRESS": "1"})
        if check and proc.returncode != 0:
            raise AssertionError(f"amloc {' '.join(map(str, args))} failed "
                                 f"({proc.returncode}): {proc.stderr}")
        return proc

    return run


@pytest.fixture(scope="session")
def cli_json(cli):
    def run(*args):
        return json.loads(cli(*args, "--json").stdout)

    return run


def cli_error(proc):
    """The message of the CLI's one error line 'amloc: error: <message>'."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = [l for l in proc.stderr.splitlines() if l.startswith("amloc: error: ")]
    assert len(lines) == 1, proc.stderr
    return lines[0][len("amloc: error: "):]


@pytest.fixture(scope="session")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("amloc-python")


@pytest.fixture(scope="session")
def room_path(cli, workdir):
    path = workdir / "room.amap"
    cli("map", "synth", "--seed", 3, "--keyframes", 6, "-o", path)
    return path


@pytest.fixture(scope="session")
def room(room_path):
    return amloc.read_map(room_path)


@pytest.fixture(scope="session")
def poses_csv(room, workdir):
    """A coarse planning grid around the middle keyframe (5^3 x 5 = 625 poses,
    heights 0.2..2.2 m: off the floor and ceiling planes, where a pose's
    score jumps with rounding)
    written as a pose CSV; returns (path, ids, poses) as read back."""
    middle = room.keyframe_poses()[room.num_keyframes // 2]
    grid = amloc.grid_poses(middle, step=0.5, range=1.0, yaw_step=0.3, yaw_range=0.6)
    ids = np.arange(100, 100 + len(grid))
    path = workdir / "grid.csv"
    amloc.write_poses(path, grid, ids=ids)
    read_ids, read_poses = amloc.read_poses(path)
    return path, read_ids, read_poses


@pytest.fixture(scope="session")
def truth_room():
    """(noisy map, truth) of a seeded room with map noise."""
    return amloc.synth_room(seed=4, point_noise=0.01, pose_noise_t=0.005, truth=True)
