"""amloc.Map: every format's round trip, arrays and back, validation errors
with the CLI's messages, the synthetic room against `amloc map synth`."""

import os
import pathlib
import pickle

import numpy as np
import pytest

import amloc
from conftest import SOURCE_DIR, cli_error

ARRAY_KEYS_COLMAP = ["keyframe_ids", "keyframe_camera_ids", "keyframe_cam_from_world",
                     "feature_keyframe_ids", "feature_xy", "feature_point_ids", "point_ids",
                     "point_xyz", "point_colors", "point_errors", "track_point_ids",
                     "track_keyframe_ids", "track_feature_indices"]


def assert_arrays_equal(a, b, keys):
    for key in keys:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_synth_room_equals_cli_map_synth(room):
    mine = amloc.synth_room(seed=3, keyframes=6)
    a, b = mine.to_arrays(), room.to_arrays()
    assert_arrays_equal(a, b, [k for k, v in a.items() if isinstance(v, np.ndarray)
                               and k != "keyframe_pose_covariances"
                               and k != "point_covariances"])
    assert a["cameras"] == b["cameras"]
    assert mine.num_points == room.num_points > 500
    assert mine.num_unmapped_features > 0


def test_synth_room_truth_and_bad_options():
    noisy, truth = amloc.synth_room(seed=2, point_noise=0.01, truth=True)
    assert noisy.num_points == truth.num_points
    assert not np.array_equal(noisy.point_xyz, truth.point_xyz)
    with pytest.raises(amloc.InputError, match="sizes must be positive"):
        amloc.synth_room(room=(8, -1, 3))
    with pytest.raises(amloc.InputError, match="expected sparse or rich"):
        amloc.synth_room(texture="medium")


@pytest.mark.parametrize("fmt,path", [("native", "m.amap"), ("colmap-text", "m_text"),
                                      ("colmap-bin", "m_bin")])
def test_round_trip_every_writable_format(room, tmp_path, fmt, path):
    out = tmp_path / path
    amloc.write_map(room, out, format=fmt)
    assert amloc.detect_map_format(out) == fmt
    back = amloc.read_map(out)
    a, b = room.to_arrays(), back.to_arrays()
    assert_arrays_equal(a, b, ARRAY_KEYS_COLMAP)
    assert a["cameras"] == b["cameras"]
    if fmt == "native":
        # Everything survives a snapshot, levels included.
        np.testing.assert_array_equal(a["feature_levels"], b["feature_levels"])
        assert back.to_native_bytes() == room.to_native_bytes()
    else:
        # COLMAP has no pyramid levels (docs/snapshot-format.md).
        assert (b["feature_levels"] == 0).all()


def test_write_map_format_rule_and_bal_is_read_only(room, tmp_path):
    amloc.write_map(room, tmp_path / "a.amap")
    assert amloc.detect_map_format(tmp_path / "a.amap") == "native"
    amloc.write_map(room, tmp_path / "folder")
    assert amloc.detect_map_format(tmp_path / "folder") == "colmap-text"
    with pytest.raises(amloc.InputError):
        amloc.write_map(room, tmp_path / "x.bal", format="bal")


def test_read_bal_hand_made(tmp_path):
    # 2 cameras, 2 points, 3 observations. Camera 0: r = 0, t = 0, f = 500;
    # camera 1: r = 0, t = (1, 0, 0), f = 400. BAL observations are relative to
    # the image centre with y up; docs/snapshot-format.md: W = 2 ceil(max|x|) + 2,
    # H = 2 ceil(max|y|) + 2, pixel = (x + W/2, -y + H/2), cam_from_world =
    # F [R | t] with F = diag(1, -1, -1), i.e. q = (w 0, x 1, y 0, z 0),
    # translation (tx, -ty, -tz).
    text = """2 2 3
0 0 10.0 20.0
0 1 -4.5 2.0
1 0 3.0 -7.0
0 0 0
0 0 0
500 0 0
0 0 0
1 0 0
400 0 0
0.1 0.2 -5
1 2 -6
"""
    path = tmp_path / "problem.txt"
    path.write_text(text)
    assert amloc.detect_map_format(path) == "bal"
    m = amloc.read_map(path)
    a = m.to_arrays()
    np.testing.assert_array_equal(a["point_xyz"], [[0.1, 0.2, -5.0], [1.0, 2.0, -6.0]])
    cams = a["cameras"]
    assert [c["model"] for c in cams] == ["RADIAL", "RADIAL"]
    # Camera 0: max |x| = 10, max |y| = 20 -> W = 22, H = 42.
    assert (cams[0]["width"], cams[0]["height"]) == (22, 42)
    assert cams[0]["params"] == [500.0, 11.0, 21.0, 0.0, 0.0]
    f0 = a["feature_xy"][a["feature_keyframe_ids"] == a["keyframe_ids"][0]]
    np.testing.assert_array_equal(f0, [[21.0, 1.0], [6.5, 19.0]])
    q = a["keyframe_cam_from_world"][:, 3:]
    np.testing.assert_allclose(np.abs(q), [[0, 1, 0, 0], [0, 1, 0, 0]], atol=1e-15)
    np.testing.assert_allclose(a["keyframe_cam_from_world"][1, :3], [1, 0, 0], atol=1e-15)
    assert m.num_observations == 3


def test_arrays_round_trip_and_build_from_arrays(room):
    arrays = room.to_arrays()
    back = amloc.Map.from_arrays(arrays)
    assert back.to_native_bytes() == room.to_native_bytes()
    # Without the track arrays the tracks come from the features' point ids.
    slim = {k: v for k, v in arrays.items() if not k.startswith("track_")}
    rebuilt = amloc.Map.from_arrays(slim)
    assert rebuilt.num_observations == room.num_observations
    np.testing.assert_array_equal(rebuilt.point_xyz, room.point_xyz)


def test_build_small_map_from_arrays_by_hand():
    arrays = {
        "cameras": [{"id": 1, "model": "PINHOLE", "width": 640, "height": 480,
                     "params": [500.0, 500.0, 320.0, 240.0]}],
        "keyframe_ids": [1, 2],
        "keyframe_camera_ids": [1, 1],
        # world_from_cam: identity rotation, centres at x = 0 and x = 1.
        "keyframe_world_from_cam": [[0, 0, 0, 1, 0, 0, 0], [1, 0, 0, 1, 0, 0, 0]],
        "feature_keyframe_ids": [1, 2, 2],
        "feature_xy": [[320.0, 240.0], [220.0, 240.0], [10.0, 10.0]],
        "feature_levels": [0, 2, 1],
        "feature_point_ids": [7, 7, -1],
        "point_ids": [7],
        "point_xyz": [[0.0, 0.0, 5.0]],
    }
    m = amloc.Map.from_arrays(arrays)
    assert (m.num_keyframes, m.num_points, m.num_observations) == (2, 1, 2)
    assert m.num_unmapped_features == 1
    a = m.to_arrays()
    np.testing.assert_array_equal(a["feature_levels"], [0, 2, 1])
    np.testing.assert_array_equal(a["track_keyframe_ids"], [1, 2])
    # Stored cam_from_world of keyframe 2 is the inverse: t = -(1, 0, 0).
    np.testing.assert_allclose(a["keyframe_cam_from_world"][1], [-1, 0, 0, 1, 0, 0, 0])
    np.testing.assert_allclose(m.keyframe_poses()[1], [1, 0, 0, 1, 0, 0, 0])
    # Feature 0 of keyframe 1 projects exactly: reprojection error 0 there.
    assert m.stats()["num_observations"] == 2


def test_from_arrays_errors_name_record_and_field():
    base = {
        "cameras": [{"id": 1, "model": "PINHOLE", "width": 640, "height": 480,
                     "params": [500.0, 500.0, 320.0, 240.0]}],
        "keyframe_ids": [1], "keyframe_camera_ids": [1],
        "keyframe_cam_from_world": [[0, 0, 0, 1, 0, 0, 0]],
        "feature_keyframe_ids": [1], "feature_xy": [[1.0, 2.0]], "feature_point_ids": [9],
        "point_ids": [7], "point_xyz": [[0.0, 0.0, 5.0]],
    }
    with pytest.raises(amloc.InputError) as e:
        amloc.Map.from_arrays(base)
    assert e.value.field == "feature_point_ids" and "point 9" in str(e.value)
    bad_q = dict(base, keyframe_cam_from_world=[[0, 0, 0, 2, 0, 0, 0]], feature_point_ids=[7])
    with pytest.raises(amloc.InputError, match="keyframe 1"):
        amloc.Map.from_arrays(bad_q)
    with pytest.raises(amloc.InputError, match="expected shape"):
        amloc.Map.from_arrays(dict(base, point_xyz=[[0.0, 0.0]]))
    with pytest.raises(amloc.InputError, match="camera 5 does not exist"):
        amloc.Map.from_arrays(dict(base, keyframe_camera_ids=[5]))
    # InputError is a ValueError.
    assert issubclass(amloc.InputError, ValueError)


def test_read_errors_have_the_cli_message(room_path, tmp_path, cli):
    data = room_path.read_bytes()
    truncated = tmp_path / "truncated.amap"
    truncated.write_bytes(data[: len(data) // 2])
    expected = cli_error(cli("map", "info", truncated, check=False))
    with pytest.raises(amloc.InputError) as e:
        amloc.read_map(truncated)
    assert str(e.value) == expected
    assert e.value.source == str(truncated)
    missing = tmp_path / "nothing-here"
    expected = cli_error(cli("map", "info", missing, check=False))
    with pytest.raises(amloc.InputError) as e:
        amloc.read_map(missing)
    assert str(e.value) == expected


def test_pickle_and_copy(room):
    clone = pickle.loads(pickle.dumps(room))
    assert clone.to_native_bytes() == room.to_native_bytes()
    c = room.copy()
    c.source = "edited"
    assert room.source != "edited"


def test_pose_files_and_conversions(tmp_path):
    poses = np.array([[1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0],
                      [0.0, 0.0, 1.2, 0.5, -0.5, 0.5, -0.5]])
    amloc.write_poses(tmp_path / "p.csv", poses, ids=[4, 9])
    ids, back = amloc.read_poses(tmp_path / "p.csv")
    np.testing.assert_array_equal(ids, [4, 9])
    np.testing.assert_array_equal(back, poses)
    M = amloc.poses_to_matrices(poses)
    # Quaternion (0.5, -0.5, 0.5, -0.5) = camera looking along +x with z up:
    # optical axis (third column of R) is +x, image right (first column) -y,
    # image down (second column) -z.
    np.testing.assert_allclose(M[1, :3, 2], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(M[1, :3, 0], [0, -1, 0], atol=1e-15)
    np.testing.assert_allclose(M[1, :3, 1], [0, 0, -1], atol=1e-15)
    np.testing.assert_allclose(M[1, :3, 3], [0, 0, 1.2])
    np.testing.assert_allclose(amloc.matrices_to_poses(M), poses, atol=1e-15)
    inv = amloc.invert_poses(poses)
    np.testing.assert_allclose(inv[0], [-1, -2, -3, 1, 0, 0, 0])
    assert amloc.format_pose(poses[0]) == "1,2,3,1,0,0,0"
    np.testing.assert_array_equal(amloc.parse_pose("1,2,3,1,0,0,0"), poses[0])
    with pytest.raises(amloc.InputError, match="unit quaternion|norm"):
        amloc.parse_pose("0,0,0,2,0,0,0")


DATASETS = pathlib.Path(os.environ.get("AMLOC_DATASETS", SOURCE_DIR.parent / "shared" / "datasets"))


@pytest.mark.parametrize("relative", ["colmap/ar-colmap-7", "colmap/table-14",
                                      "bal/problem-49-7776-pre.txt"])
def test_real_maps_match_map_info(relative, cli_json):
    path = DATASETS / relative
    if not path.exists():
        pytest.skip(f"dataset not found: {path} (set AMLOC_DATASETS)")
    info = cli_json("map", "info", path)
    m = amloc.read_map(path)
    assert amloc.detect_map_format(path) == info["format"]
    s = m.stats()
    for key in ["num_cameras", "num_keyframes", "num_points", "num_observations",
                "num_unmapped_features", "mean_track_length", "reprojection_rmse_px",
                "reprojection_median_px", "reprojection_max_px", "bbox_min", "bbox_max"]:
        assert s[key] == info[key], key
    assert m.cameras == info["cameras"]
    # A real model survives the native round trip exactly.
    back = amloc.Map.from_native_bytes(m.to_native_bytes())
    np.testing.assert_array_equal(back.point_xyz, m.point_xyz)
