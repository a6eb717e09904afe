#!/usr/bin/python3
"""amloc.quality from Python against the same C++ call, side by side.

Usage:
  PYTHONPATH=build/python /usr/bin/python3 benchmarks/python_quality_bench.py
      [--points 10000] [--threads 1] [--rounds 15] [--json out.json]
      [--bench-binary build/bin/bench_measures]

The case of bench_measures' BM_Quality/room_1e4: a synthetic room of ~1e4
points (amloc.synth_room with the landmark count from a 20,000-landmark pilot,
as the C++ benchmark sizes it) and the paper's planning grid of
9 x 9 x 9 positions x 7 yaws = 5,103 world_from_cam poses around the middle
keyframe (amloc.grid_poses). Per round, in alternating order:

  C++     amloc._amloc._time_quality_cpp: LocalizationQuality::EvaluateMany on
          the 5,103 poses, timed inside C++ (poses converted beforehand);
  Python  LocalizationQuality.evaluate(poses): the binding's call from Python,
          (5103, 7) float64 array in, numpy arrays out, timed with
          time.perf_counter / time.process_time around the call.

Both are wall and process-CPU seconds on the same object in the same process.
It reports medians and minima and the overhead (Python / C++ - 1). The
one-shot amloc.quality(map, poses) (which also builds the per-map data, as the
CLI does) is timed too. With --bench-binary the Google Benchmark binary's
BM_Quality/0/<threads>/1 runs afterwards for reference (another process, its
own scene of the same recipe).

It reports, it never fails on time. On a shared machine compare CPU times.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

import amloc


def scene(points_target):
    pilot = amloc.synth_room(points=20000)
    ratio = pilot.num_points / 20000
    room = amloc.synth_room(points=int(points_target / ratio))
    middle = room.keyframe_poses()[room.num_keyframes // 2]
    return room, amloc.grid_poses(middle)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=10000, help="target map points")
    ap.add_argument("--threads", type=int, default=1, help="EvaluateMany threads (0 = all)")
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--json", help="also write the numbers to this JSON file")
    ap.add_argument("--bench-binary", help="bench_measures binary to run for reference")
    a = ap.parse_args()

    room, grid = scene(a.points)
    assert grid.shape == (5103, 7) and grid.flags.c_contiguous
    t0 = time.perf_counter()
    lq = amloc.LocalizationQuality(room)
    build_s = time.perf_counter() - t0
    # Warm up both paths once (page faults, TBB threads).
    lq.evaluate(grid, threads=a.threads)
    amloc._amloc._time_quality_cpp(lq, grid, 1, a.threads)

    cpp_wall, cpp_cpu, py_wall, py_cpu = [], [], [], []
    for r in range(a.rounds):
        order = ("cpp", "py") if r % 2 == 0 else ("py", "cpp")
        for which in order:
            if which == "cpp":
                (w, c), = amloc._amloc._time_quality_cpp(lq, grid, 1, a.threads)
                cpp_wall.append(w)
                cpp_cpu.append(c)
            else:
                c0, w0 = time.process_time(), time.perf_counter()
                res = lq.evaluate(grid, threads=a.threads)
                w1, c1 = time.perf_counter(), time.process_time()
                py_wall.append(w1 - w0)
                py_cpu.append(c1 - c0)
                assert res["quality"].shape == (5103,)
    w0 = time.perf_counter()
    one_shot = amloc.quality(room, grid, threads=a.threads)
    one_shot_s = time.perf_counter() - w0
    visible = float(one_shot.visible_points.sum())

    def stats(v):
        return {"median_ms": 1e3 * statistics.median(v), "min_ms": 1e3 * min(v)}

    out = {
        "map_points": room.num_points,
        "poses": int(len(grid)),
        "threads": a.threads,
        "rounds": a.rounds,
        "load_average": os.getloadavg(),
        "build_ms": 1e3 * build_s,
        "cpp_wall": stats(cpp_wall), "python_wall": stats(py_wall),
        "cpp_cpu": stats(cpp_cpu), "python_cpu": stats(py_cpu),
        "overhead_wall_median": statistics.median(py_wall) / statistics.median(cpp_wall) - 1,
        "overhead_cpu_median": statistics.median(py_cpu) / statistics.median(cpp_cpu) - 1,
        "overhead_wall_min": min(py_wall) / min(cpp_wall) - 1,
        "cpp_ns_per_visible_pair_cpu": 1e9 * statistics.median(cpp_cpu) / visible,
        "one_shot_quality_ms": 1e3 * one_shot_s,
    }
    print(f"map {out['map_points']} points, {out['poses']} poses, threads={a.threads}, "
          f"{a.rounds} rounds, load average {out['load_average'][0]:.1f}")
    print(f"per-map build (LocalizationQuality): {out['build_ms']:.1f} ms")
    print(f"{'':8s} {'wall median':>12s} {'wall min':>10s} {'CPU median':>11s} {'CPU min':>9s}")
    for name, w, c in (("C++", cpp_wall, cpp_cpu), ("Python", py_wall, py_cpu)):
        print(f"{name:8s} {1e3 * statistics.median(w):10.2f}ms {1e3 * min(w):8.2f}ms "
              f"{1e3 * statistics.median(c):9.2f}ms {1e3 * min(c):7.2f}ms")
    print(f"Python overhead: wall {100 * out['overhead_wall_median']:+.1f}% (median), "
          f"{100 * out['overhead_wall_min']:+.1f}% (min); CPU {100 * out['overhead_cpu_median']:+.1f}% "
          f"(median)")
    print(f"C++ CPU per visible point-pose pair: {out['cpp_ns_per_visible_pair_cpu']:.1f} ns")
    print(f"amloc.quality(map, poses) one shot (build + score): {out['one_shot_quality_ms']:.1f} ms")
    if a.bench_binary:
        proc = subprocess.run([a.bench_binary, f"--benchmark_filter=^BM_Quality/0/{max(a.threads, 1)}/1/",
                               "--benchmark_repetitions=5",
                               "--benchmark_format=json"], capture_output=True, text=True)
        if proc.returncode == 0:
            runs = [b for b in json.loads(proc.stdout)["benchmarks"]
                    if b.get("run_type") == "iteration"]
            b = sorted(runs, key=lambda r: r["real_time"])[len(runs) // 2]  # median run
            out["bench_measures"] = {k: b[k] for k in ("real_time", "cpu_time", "grid_ms",
                                                       "map_points", "time_unit") if k in b}
            print(f"bench_measures BM_Quality/0/{max(a.threads, 1)}/1 (median of {len(runs)}): "
                  f"grid {b.get('grid_ms', 0):.2f} ms "
                  f"(real {b['real_time']:.2f} {b['time_unit']}, CPU {b['cpu_time']:.2f} "
                  f"{b['time_unit']}, {int(b.get('map_points', 0))} points)")
        else:
            print("bench_measures failed:", proc.stderr.strip().splitlines()[-1:])
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
