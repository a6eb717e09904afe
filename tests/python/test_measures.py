"""amloc.quality / likelihood / criteria / plan equal the CLI's numbers on the
same inputs; bad arguments raise amloc.InputError with the CLI's message;
pose arrays are read in place."""

import json
import math

import numpy as np
import pytest

import amloc
from conftest import cli_error


def test_quality_equals_cli(room_path, poses_csv, cli_json):
    path, ids, poses = poses_csv
    expected = cli_json("quality", room_path, "--poses", path, "--bins", "--threads", 2)
    got = amloc.quality(room_path, poses, ids=ids, bins=True, threads=2)
    assert got.alpha_cap == expected["alpha_cap"]
    assert got.s0_max == expected["s0_max"]
    exp = expected["poses"]
    np.testing.assert_array_equal(got.ids, [p["id"] for p in exp])
    np.testing.assert_array_equal(got.quality, [p["quality"] for p in exp])
    np.testing.assert_array_equal(got.levels, [p["levels"] for p in exp])
    np.testing.assert_array_equal(got.visible_points, [p["visible_points"] for p in exp])
    np.testing.assert_array_equal(got.bins, [p["bins"] for p in exp])
    assert got.bins.shape == (len(poses), 8, 8)
    # Sanity: the grid holds localizable and non-localizable poses.
    assert got.quality.max() > 0.3 and got.quality.min() < 0.1


def test_quality_options_equal_cli(room_path, room, poses_csv, cli_json, workdir):
    path, ids, poses = poses_csv
    model = amloc.RecognitionModel(angle_model="cos_power", angle_exponent=2.0,
                                   s0=(0.2, 0.35, 1.3, 2.0))
    model_path = workdir / "model.json"
    model_path.write_text(model.to_json())
    expected = cli_json("quality", room_path, "--poses", path, "--reference-id", ids[7],
                        "--alpha-cap", 0.05, "--recognition-model", model_path)
    got = amloc.quality(room, poses, ids=ids, reference_id=int(ids[7]), alpha_cap=0.05,
                        recognition_model=model)
    assert got.s0_max == expected["s0_max"] and got.alpha_cap == 0.05
    np.testing.assert_array_equal(got.quality, [p["quality"] for p in expected["poses"]])
    # A model given as a path is the same model.
    again = amloc.quality(room, poses[:20], ids=ids[:20], reference_id=int(ids[7]),
                          alpha_cap=0.05, recognition_model=str(model_path))
    np.testing.assert_array_equal(again.quality, got.quality[:20])


def test_quality_object_reuse_and_matrices(room, poses_csv):
    _, ids, poses = poses_csv
    lq = amloc.LocalizationQuality(room)
    a = lq.evaluate(poses)
    b = amloc.quality(room, poses)
    np.testing.assert_array_equal(a["quality"], b.quality)
    # (N, 4, 4) world_from_cam matrices give the same scores (the quaternion
    # is recovered from the matrix, so allow rounding).
    c = lq.evaluate(amloc.poses_to_matrices(poses))
    np.testing.assert_allclose(c["quality"], b.quality, atol=1e-9)
    # One pose (7,) gives a length-1 result.
    one = lq.evaluate(poses[3])
    assert one["quality"].shape == (1,) and one["quality"][0] == b.quality[3]
    ids_q, qf = lq.point_qualities()
    assert len(qf) == lq.num_points == room.num_points
    assert ((qf >= 0) & (qf <= 1)).all()


def test_poses_read_in_place():
    poses = np.zeros((10, 7))
    poses[:, 3] = 1.0
    assert amloc._amloc._pose_buffer_address(poses) == poses.ctypes.data
    big = np.zeros((5103, 4, 4))
    assert amloc._amloc._pose_buffer_address(big) == big.ctypes.data
    # Not float64 or not contiguous: converted once (a copy, a different buffer).
    assert amloc._amloc._pose_buffer_address(poses.astype(np.float32)) != poses.ctypes.data
    strided = np.zeros((10, 14))[:, ::2]
    assert amloc._amloc._pose_buffer_address(strided) != strided.ctypes.data


def test_quality_errors_have_the_cli_messages(room_path, poses_csv, cli):
    path, ids, poses = poses_csv
    cases = [
        (["--reference-id", ids[0], "--s0-max", 2.0],
         dict(reference_id=int(ids[0]), s0_max=2.0)),
        (["--alpha-cap", -1], dict(alpha_cap=-1.0)),
        (["--s0-max", 0], dict(s0_max=0.0)),
        (["--reference-id", 5], dict(reference_id=5)),
        (["--camera", 42], dict(camera=42)),
    ]
    for args, kwargs in cases:
        expected = cli_error(cli("quality", room_path, "--poses", path, *args, check=False))
        with pytest.raises(amloc.InputError) as e:
            amloc.quality(str(room_path), poses, ids=ids, **kwargs)
        assert str(e.value) == expected, args


def test_bad_pose_arrays(room):
    lq = amloc.LocalizationQuality(room)
    with pytest.raises(amloc.InputError, match="expected \\(N, 7\\)"):
        lq.evaluate(np.zeros((3, 6)))
    bad = np.zeros((2, 7))
    bad[:, 3] = 1.0
    bad[1, 3] = 1.5
    with pytest.raises(amloc.InputError) as e:
        lq.evaluate(bad)
    assert e.value.source == "poses" and e.value.record == "row 1"
    bad[1, 3] = math.nan
    with pytest.raises(amloc.InputError, match="non-finite"):
        lq.evaluate(bad)
    shear = np.tile(np.eye(4), (1, 1, 1))
    shear[0, 0, 1] = 0.5
    with pytest.raises(amloc.InputError, match="not a rotation"):
        lq.evaluate(shear)
    with pytest.raises(amloc.InputError, match="ids"):
        amloc.quality(room, np.tile([0, 0, 1, 1, 0, 0, 0.0], (3, 1)), ids=[1, 2])
    with pytest.raises(amloc.InputError, match="the map has no points"):
        amloc.quality(amloc.Map(), np.tile([0, 0, 1, 1, 0, 0, 0.0], (3, 1)))


def test_likelihood_equals_cli(room_path, poses_csv, cli_json):
    path, ids, poses = poses_csv
    expected = cli_json("likelihood", room_path, "--poses", path, "--seed", 7,
                        "--features-per-keyframe", 50, "--depth-bins", 10)
    got = amloc.likelihood(room_path, poses, ids=ids, seed=7, features_per_keyframe=50,
                           depth_bins=10)
    assert got.potential_points == expected["potential_points"] > 0
    np.testing.assert_array_equal(got.likelihood, [p["likelihood"] for p in expected["poses"]])
    assert got.likelihood.max() > 0
    pm = amloc.PotentialPointMap(room_path, seed=7, features_per_keyframe=50, depth_bins=10)
    np.testing.assert_array_equal(pm.likelihood(poses), got.likelihood)
    assert len(pm) == got.potential_points == len(pm.points()["probability"])
    # Masking every potential point in gives the same; masking all out gives 0.
    np.testing.assert_array_equal(pm.likelihood(poses[:5], mask=np.ones(len(pm), np.uint8)),
                                  got.likelihood[:5])
    assert (pm.likelihood(poses[:5], mask=np.zeros(len(pm), np.uint8)) == 0).all()


def test_likelihood_errors_have_the_cli_messages(room_path, poses_csv, cli):
    path, _, poses = poses_csv
    for args, kwargs in [(["--depth-bins", 0], dict(depth_bins=0)),
                         (["--reject-threshold", -1], dict(reject_threshold=-1)),
                         (["--features-per-keyframe", -2], dict(features_per_keyframe=-2))]:
        expected = cli_error(cli("likelihood", room_path, "--poses", path, *args, check=False))
        with pytest.raises(amloc.InputError) as e:
            amloc.likelihood(room_path, poses, **kwargs)
        assert str(e.value) == expected


def _few_poses(poses_csv, workdir, n=6):
    _, ids, poses = poses_csv
    pick = np.linspace(0, len(poses) - 1, n).astype(int)
    path = workdir / f"few{n}.csv"
    amloc.write_poses(path, poses[pick], ids=ids[pick])
    return path, ids[pick], poses[pick]


def test_criteria_equals_cli(room_path, poses_csv, workdir, cli_json):
    path, ids, poses = _few_poses(poses_csv, workdir)
    expected = cli_json("criteria", room_path, "--poses", path, "--trials", 3, "--seed", 5)
    got = amloc.criteria(room_path, poses, ids=ids, trials=3, seed=5)
    for k, p in enumerate(expected["poses"]):
        assert p["id"] == got.ids[k]
        for name in amloc.criterion_names():
            if name in p:
                v = p[name]
                g = got[name][k]
                if v is None:
                    assert not math.isfinite(g), name
                else:
                    assert g == v, (name, g, v)
            else:
                assert name not in got or math.isnan(got[name][k]), name
        assert got.fisher_status[k] == p["fisher_status"]
        assert got.visible_points[k] == p["visible_points"]
        assert got.trial_success_rate[k] == p["trial_success_rate"]
        assert got.trial_mean_inliers[k] == p["trial_mean_inliers"]
    assert "t_opt_ceres" not in got
    # The trial scene alone reproduces the criteria's trials.
    scene = amloc.TrialScene(room_path)
    t = scene.run_trials(poses, ids=ids, trials=3, seed=5)
    np.testing.assert_array_equal(t["success_rate"], got.trial_success_rate)


def test_criteria_errors(room_path, poses_csv, workdir, cli):
    path, ids, poses = _few_poses(poses_csv, workdir, 2)
    for args, kwargs in [(["--sigma", 0], dict(sigma=0.0)),
                         (["--trials", -1], dict(trials=-1)),
                         (["--trials", 2, "--outlier-share", 1.5], dict(trials=2, outlier_share=1.5))]:
        expected = cli_error(cli("criteria", room_path, "--poses", path, *args, check=False))
        with pytest.raises(amloc.InputError) as e:
            amloc.criteria(room_path, poses, ids=ids, **kwargs)
        assert str(e.value) == expected


def test_plan_equals_cli(room_path, room, cli_json):
    pose = room.keyframe_poses()[room.num_keyframes // 2]
    goal = pose.copy()
    goal[0] += 2.0
    pose_s, goal_s = amloc.format_pose(pose), amloc.format_pose(goal)
    expected = cli_json("plan", room_path, "--pose", pose_s, "--goal", goal_s, "--threads", 1)
    got = amloc.plan(room_path, pose_s, goal_s, threads=1)
    assert got.status == "ok"
    assert got.mode == expected["mode"]
    np.testing.assert_array_equal(got.pose, expected["pose"])
    for key in ["quality", "likelihood", "collision", "goal_distance", "refined_gain",
                "candidates_evaluated"]:
        assert got[key] == expected[key], key
    assert len(got.top) == len(expected["top"])
    for a, b in zip(got.top, expected["top"]):
        np.testing.assert_array_equal(a["pose"], b["pose"])
        assert a["quality"] == b["quality"] and a["rejection"] == b["rejection"]
    # The Planner object, poses as arrays: the same cycle.
    planner = amloc.Planner(room)
    again = planner.plan(pose, goal, threads=1)
    np.testing.assert_array_equal(again["pose"], got.pose)
    assert planner.collision(np.array([pose[:3]]))[0] == got.current_collision
    with pytest.raises(amloc.InputError, match="expected auto, goal"):
        amloc.plan(room, pose, goal, mode="fly")
    # Goal-space exploration: the keywords are the CLI's options (a goal 1 m
    # to the side, whose ball reaches space the room's rays did not cross).
    side = pose.copy()
    side[1] += 1.0
    side_s = amloc.format_pose(side)
    expected = cli_json("plan", room_path, "--pose", pose_s, "--goal", side_s, "--threads", 1,
                        "--mode", "explore", "--goal-space-exploration",
                        "--goal-space-distance", 5)
    got = amloc.plan(room_path, pose_s, side_s, threads=1, mode="explore",
                     goal_space_exploration=True, goal_space_distance=5)
    assert got.goal_space_cells > 0 and got.goal_space_points > 0
    assert got.mode == expected["mode"]
    np.testing.assert_array_equal(got.pose, expected["pose"])
    for key in ["likelihood", "goal_space_cells", "goal_space_points"]:
        assert got[key] == expected[key], key


def _plan_with_flag_equals_cli(room_path, room, cli_json, flag, **keywords):
    """amloc.plan with `keywords` gives what `amloc plan FLAG` prints."""
    pose = room.keyframe_poses()[room.num_keyframes // 2]
    goal = pose.copy()
    goal[0] += 2.0
    pose_s, goal_s = amloc.format_pose(pose), amloc.format_pose(goal)
    expected = cli_json("plan", room_path, "--pose", pose_s, "--goal", goal_s, "--threads", 1,
                        flag)
    got = amloc.plan(room_path, pose_s, goal_s, threads=1, **keywords)
    assert got.mode == expected["mode"]
    np.testing.assert_array_equal(got.pose, expected["pose"])
    for key in ["quality", "collision", "goal_distance", "candidates_evaluated"]:
        assert got[key] == expected[key], key


def test_plan_free_subcells_equals_cli(room_path, room, cli_json, workdir):
    _plan_with_flag_equals_cli(room_path, room, cli_json, "--free-subcells", free_subcells=True)
    # Never less likely to collide than the cell test, at the same positions.
    cells = amloc.Planner(room)
    masked = amloc.Planner(room, free_subcells=True)
    positions = room.keyframe_poses()[:, :3]
    assert np.all(masked.collision(positions) >= cells.collision(positions))
    # A .bt file keeps no masks: refused before it is read, as by the CLI.
    with pytest.raises(amloc.InputError, match="sub-cell masks"):
        amloc.Planner(room, octomap=workdir / "no_such.bt", free_subcells=True)


def test_plan_view_carving_equals_cli(room_path, room, cli_json, workdir):
    _plan_with_flag_equals_cli(room_path, room, cli_json, "--view-carving", view_carving=True)
    # Carving only adds free evidence: never more likely to collide at the
    # same positions, and less somewhere between the keyframes.
    rays = amloc.Planner(room)
    carved = amloc.Planner(room, view_carving=True)
    # A lattice over the room's points, 0.25 m apart.
    xyz = room.to_arrays()["point_xyz"]
    lo, hi = xyz.min(axis=0), xyz.max(axis=0)
    axes = [np.arange(a, b, 0.25) for a, b in zip(lo, hi)]
    positions = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    assert np.all(carved.collision(positions) <= rays.collision(positions))
    assert np.any(carved.collision(positions) < rays.collision(positions))
    with pytest.raises(amloc.InputError, match="view-carving"):
        amloc.Planner(room, octomap=workdir / "no_such.bt", view_carving=True)


def test_plan_quality_source_equals_cli(room_path, room, cli):
    pose = room.keyframe_poses()[room.num_keyframes // 2]
    goal = pose.copy()
    goal[0] += 2.0
    pose_s, goal_s = amloc.format_pose(pose), amloc.format_pose(goal)
    paper = amloc.plan(room_path, pose_s, goal_s, threads=1)
    for source in ["d-opt", "t-opt"]:
        proc = cli("plan", room_path, "--pose", pose_s, "--goal", goal_s, "--threads", 1,
                   "--quality-source", source, "--json", check=False)
        got = amloc.plan(room_path, pose_s, goal_s, threads=1, quality_source=source)
        # The score is the criterion's, not the paper's Q.
        assert got.current_quality != paper.current_quality
        if proc.returncode == 4:
            assert got.status == "no_safe_pose"
            continue
        assert proc.returncode == 0, proc.stderr
        expected = json.loads(proc.stdout)
        assert got.status == "ok" and got.mode == expected["mode"]
        np.testing.assert_array_equal(got.pose, expected["pose"])
        for key in ["quality", "collision", "goal_distance"]:
            assert got[key] == expected[key], key
    assert cli("plan", room_path, "--pose", pose_s, "--goal", goal_s, "--quality-source",
               "x-opt", check=False).returncode != 0
    with pytest.raises(amloc.InputError, match="quality-source.*expected paper, d-opt"):
        amloc.plan(room_path, pose_s, goal_s, quality_source="x-opt")


def test_recognition_model_hand_values(tmp_path):
    m = amloc.RecognitionModel()
    assert m.angle_model == "cos" and list(m.s0) == [0.1, 0.2, 1.5, 2.5]
    np.testing.assert_allclose(m.p_alpha([0.0, math.pi / 3, math.pi / 2 + 0.1]),
                               [1.0, 0.5, 0.0], atol=1e-15)
    # Eq. (6) with S_0 = [0.1, 0.2, 1.5, 2.5]: ramps halfway at 0.15 and 2.0;
    # level 1 doubles the breakpoints: halfway at 0.3 and 4.0.
    np.testing.assert_allclose(m.p_scale([0.05, 0.15, 1.0, 2.0, 3.0], 0),
                               [0, 0.5, 1, 0.5, 0], atol=1e-12)
    np.testing.assert_allclose(m.p_scale([0.3, 4.0], 1), [0.5, 0.5], atol=1e-12)
    np.testing.assert_allclose(m.probability(math.pi / 3, 0.15, 0), 0.25, atol=1e-12)
    sq = amloc.RecognitionModel(angle_model="cos_power", angle_exponent=2.0)
    np.testing.assert_allclose(sq.p_alpha(math.pi / 3), 0.25, atol=1e-15)
    path = tmp_path / "m.json"
    path.write_text(sq.to_json())
    back = amloc.read_recognition_model(path)
    assert back.angle_model == "cos_power" and back.angle_exponent == 2.0
    with pytest.raises(amloc.InputError):
        amloc.RecognitionModel(s0=(0.3, 0.2, 1.5, 2.5))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "amloc-recognition-model", "version": 1, "x": 1}))
    with pytest.raises(amloc.InputError, match="x"):
        amloc.read_recognition_model(bad)


def test_fit_breakpoints_recovers_a_trapezoid():
    S = np.array([0.2, 0.5, 1.5, 3.0])
    s = np.linspace(0.05, 4.0, 60)
    p = amloc.piecewise_linear_scale(s, S)
    fit = amloc.fit_breakpoints(s, p)
    np.testing.assert_allclose(fit["S"], S, rtol=0.02, atol=0.01)
    assert fit["rms"] < 1e-3


def test_criteria_ceres_equals_t_opt_and_truth_map(room, truth_room, poses_csv):
    _, ids, poses = poses_csv
    few = poses[::200]
    got = amloc.criteria(room, few, ceres=True)
    # criteria/evaluator.h: t_opt_ceres is numerically t_opt (the literal
    # ceres::Covariance path of the same information).
    np.testing.assert_allclose(got.t_opt_ceres, got.t_opt, rtol=1e-6)
    assert "ceres" in got.time_us
    # Trials against a separate truth run (the map is the noisy estimate).
    noisy, truth = truth_room
    t = amloc.criteria(noisy, few, trials=2, truth=truth)
    assert t.trial_success_rate.shape == (len(few),)
    assert ((t.trial_success_rate >= 0) & (t.trial_success_rate <= 1)).all()


def test_plan_goal_reached_and_explain(room):
    pose = room.keyframe_poses()[room.num_keyframes // 2]
    r = amloc.plan(room, pose, pose, threads=1)
    # planner.h: within goal_tolerance of the goal, nothing is evaluated and
    # the pose is the current pose.
    assert r.status == "goal_reached"
    np.testing.assert_allclose(r.pose, pose, atol=1e-12)
    goal = pose.copy()
    goal[0] += 2.0
    e = amloc.plan(room, pose, goal, threads=1, explain=True)
    assert e.candidates_evaluated == 5103
    assert len(e.rejected) > 0 and all(c["rejection"] for c in e.rejected)


def test_concurrent_calls_from_python_threads(room, poses_csv):
    # The GIL is released inside evaluate(): two Python threads score at once
    # and each gets exactly the single-threaded result.
    import threading

    _, _, poses = poses_csv
    lq = amloc.LocalizationQuality(room)
    expected = lq.evaluate(poses, threads=1)["quality"]
    out = [None, None]

    def work(k):
        out[k] = lq.evaluate(poses, threads=1)["quality"]

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for o in out:
        np.testing.assert_array_equal(o, expected)


def test_exception_classes():
    assert issubclass(amloc.NotFoundError, amloc.InputError)
    assert issubclass(amloc.InputError, ValueError)
    assert issubclass(amloc.InternalError, RuntimeError)
    with pytest.raises(amloc.InputError) as e:
        amloc.read_poses("/nonexistent/poses.csv")
    assert e.value.source == "/nonexistent/poses.csv"
    assert "amloc" == type(e.value).__module__


def test_plan_with_octomap_file_equals_cli(room_path, room, workdir, cli):
    bt = workdir / "room.bt"
    cli("octomap", room_path, "-o", bt)
    pose = room.keyframe_poses()[room.num_keyframes // 2]
    for dy in (1.5, -1.0):
        goal = pose.copy()
        goal[1] += dy
        args = ["plan", room_path, "--pose", amloc.format_pose(pose), "--goal",
                amloc.format_pose(goal), "--octomap", bt, "--mode", "goal", "--top", 3,
                "--threads", 1, "--json"]
        proc = cli(*args, check=False)
        got = amloc.plan(room_path, pose, goal, octomap=bt, mode="goal", top=3, threads=1)
        if proc.returncode == 4:
            # The CLI's exit 4 "no safe pose" is a status in Python, with the same reason.
            assert got.status == "no_safe_pose"
            assert f"no safe pose (goal mode): {got.reason}" in proc.stderr
        else:
            assert proc.returncode == 0, proc.stderr
            expected = json.loads(proc.stdout)
            assert got.status == "ok" and got.mode == expected["mode"]
            np.testing.assert_array_equal(got.pose, expected["pose"])
            assert got.collision == expected["collision"] and got.quality == expected["quality"]


def test_quality_trajectory_equals_cli(room_path, room, poses_csv, cli_json):
    path, ids, poses = poses_csv
    expected = cli_json("quality", room_path, "--trajectory", path)
    got = amloc.quality_trajectory(path, room_path)
    assert got.trajectory_format == expected["trajectory_format"]
    assert got.poses_evaluated == expected["poses_evaluated"] == len(poses)
    exp = expected["per_pose"]
    np.testing.assert_array_equal(got.ids, [p["id"] for p in exp])
    np.testing.assert_array_equal(got.quality, [p["quality"] for p in exp])
    np.testing.assert_array_equal(got.levels, [p["levels"] for p in exp])
    # The default reference is the newest keyframe, as amloc.quality's.
    np.testing.assert_array_equal(got.quality, amloc.quality(room, poses).quality)
    with pytest.raises(amloc.InputError, match="exactly one of MAP or --snapshots"):
        amloc.quality_trajectory(path)


def test_quality_trajectory_on_snapshots(room, workdir, cli_json):
    # Two snapshots of one room: the first three keyframes (newest at 3 s) and
    # all six (newest at 6 s). A pose at time t is scored on the newest
    # snapshot whose newest keyframe is older than t, none before 3 s.
    arrays = room.to_arrays()
    arrays["keyframe_timestamps_ns"] = (np.arange(1, room.num_keyframes + 1) * 1e9).astype(np.int64)
    arrays["keyframe_has_timestamp"] = np.ones(room.num_keyframes, bool)
    full = amloc.Map.from_arrays(arrays)
    early = {k: v for k, v in arrays.items() if not k.startswith("track_")}
    keep_kf = arrays["keyframe_ids"][:3]
    kf_sel = np.isin(arrays["keyframe_ids"], keep_kf)
    f_sel = np.isin(arrays["feature_keyframe_ids"], keep_kf)
    for k in ["keyframe_ids", "keyframe_camera_ids", "keyframe_cam_from_world",
              "keyframe_timestamps_ns", "keyframe_has_timestamp", "keyframe_pose_covariances"]:
        early[k] = arrays[k][kf_sel]
    early["keyframe_names"] = [n for n, s in zip(arrays["keyframe_names"], kf_sel) if s]
    for k in ["feature_keyframe_ids", "feature_xy", "feature_levels", "feature_scales",
              "feature_orientations", "feature_point_ids"]:
        early[k] = arrays[k][f_sel]
    seen = np.unique(early["feature_point_ids"][early["feature_point_ids"] >= 0])
    p_sel = np.isin(arrays["point_ids"].astype(np.int64), seen)
    for k in ["point_ids", "point_xyz", "point_colors", "point_errors", "point_covariances"]:
        early[k] = arrays[k][p_sel]
    early_map = amloc.Map.from_arrays(early)
    snaps = workdir / "snapshots"
    snaps.mkdir()
    amloc.write_map(early_map, snaps / "kf_000003.amap")
    amloc.write_map(full, snaps / "kf_000006.amap")
    pose = room.keyframe_poses()[2]
    tum = workdir / "traj.txt"
    q = pose  # tx ty tz qw qx qy qz -> TUM: t tx ty tz qx qy qz qw
    line = lambda t: f"{t} {q[0]!r} {q[1]!r} {q[2]!r} {q[4]!r} {q[5]!r} {q[6]!r} {q[3]!r}\n"
    tum.write_text(line(2.5) + line(4.0) + line(7.0))
    got = amloc.quality_trajectory(tum, snapshots=snaps)
    np.testing.assert_array_equal(got.evaluated, [False, True, True])
    np.testing.assert_array_equal(got.map_keyframes, [0, 3, 6])
    assert got.quality[1] == amloc.quality(early_map, pose).quality[0]
    assert got.quality[2] == amloc.quality(full, pose).quality[0]
    expected = cli_json("quality", "--trajectory", tum, "--snapshots", snaps)
    np.testing.assert_array_equal(got.quality[1:], [p["quality"] for p in expected["per_pose"][1:]])
    assert expected["per_pose"][0]["quality"] is None
