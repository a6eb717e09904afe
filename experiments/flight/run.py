#!/usr/bin/python3
"""Runner of the flight experiments (issue 9): one `amloc fly` per run.

Reads experiments.yaml, expands it into runs (experiment x variant x seed x
repetition), and runs the missing ones. Each run writes into
OUT/runs/<id>.tmp and is renamed to OUT/runs/<id> when `amloc fly` returns,
with OUT/runs/<id>/run.json (command, exit code, wall time, stderr tail,
snapshot checks). A run whose folder exists is done: an interrupted or
stopped batch resumes where it stopped (--retry-errors reruns the runs whose
`amloc fly` failed).

    /usr/bin/python3 experiments/flight/run.py                      # all runs
    /usr/bin/python3 experiments/flight/run.py --quick -o /tmp/fq   # smoke run
    /usr/bin/python3 experiments/flight/run.py --only stairs,lab360 -j 2
    /usr/bin/python3 experiments/flight/run.py --only stairs --variants paper,naive
    /usr/bin/python3 experiments/flight/run.py --shard 0/4          # runs k with k % 4 == 0
    /usr/bin/python3 experiments/flight/run.py --stop-at 13:10      # start nothing after 13:10 UTC
    /usr/bin/python3 experiments/flight/run.py --list               # print the runs, run nothing

Then: /usr/bin/python3 experiments/flight/collect.py [-o OUT]
"""
import argparse
import concurrent.futures as futures
import datetime
import glob
import hashlib
import json
import os
import shutil
import subprocess
import sys
import threading
import time

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import goals as goals_mod  # noqa: E402


def expand_seeds(spec):
    if isinstance(spec, dict):
        return list(range(int(spec["from"]), int(spec["to"]) + 1))
    return [int(s) for s in spec]


def load_runs(definition, quick, only, only_variants=()):
    with open(definition) as f:
        d = yaml.safe_load(f)
    variants = d.get("variants", {})
    common = [str(a) for a in d.get("common_args", [])]
    runs = []
    for name, exp in d["experiments"].items():
        if only and name not in only:
            continue
        exp = dict(exp)
        if quick:
            exp.update((d.get("quick") or {}).get(name, {}))
        for variant in exp.get("variants", ["paper"]):
            if only_variants and variant not in only_variants:
                continue
            if variant not in variants:
                sys.exit("run.py: %s: experiment %s: unknown variant %r" %
                         (definition, name, variant))
            for seed in expand_seeds(exp["seeds"]):
                for rep in range(int(exp.get("repeat", 1))):
                    rid = "%s__%s__%s__s%03d" % (name, variant, exp["world"], seed)
                    if int(exp.get("repeat", 1)) > 1:
                        rid += "__r%d" % rep
                    runs.append(dict(
                        id=rid, experiment=name, variant=variant, world=exp["world"],
                        seed=seed, repetition=rep, goals=exp["goals"],
                        world_file=exp.get("world_file"),
                        args=common + [str(a) for a in exp.get("args", [])] +
                        [str(a) for a in variants[variant]],
                        check_snapshots=bool(exp.get("check_snapshots", False))))
    return runs


def check_snapshots(amloc, run_dir):
    """`amloc map info --json` on every snapshot of the run: readable or not."""
    out = []
    for path in sorted(glob.glob(os.path.join(run_dir, "**", "*.amap"), recursive=True)):
        p = subprocess.run([amloc, "map", "info", path, "--json"], capture_output=True,
                           text=True)
        entry = dict(path=os.path.relpath(path, run_dir), exit_code=p.returncode)
        if p.returncode == 0:
            try:
                info = json.loads(p.stdout)
                for k in ("num_points", "num_keyframes"):
                    if isinstance(info.get(k), int):
                        entry[k] = info[k]
            except ValueError:
                entry["exit_code"] = -1
                entry["error"] = "map info printed no JSON"
        else:
            entry["error"] = p.stderr.strip().splitlines()[-1:] if p.stderr else ""
        out.append(entry)
    return out


def goals_file(run, out_dir, amloc):
    if run["goals"] != "auto":
        return os.path.normpath(os.path.join(HERE, run["goals"]))
    gdir = os.path.join(out_dir, "goals")
    os.makedirs(gdir, exist_ok=True)
    path = os.path.join(gdir, "%s-%03d.csv" % (run["world"], run["seed"]))
    if not os.path.exists(path):
        g = goals_mod.choose_goal(goals_mod.world_geometry(amloc, run["world"], run["seed"]))
        if g is None:
            raise RuntimeError("no free goal in %s seed %d" % (run["world"], run["seed"]))
        with open(path + ".tmp", "w") as f:
            f.write(goals_mod.goal_csv(g[0], g[1]))
        os.replace(path + ".tmp", path)
    return path


def do_run(run, args):
    final = os.path.join(args.out, "runs", run["id"])
    tmp = final + ".tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(os.path.dirname(final), exist_ok=True)
    goals = goals_file(run, args.out, args.amloc)
    world = (os.path.normpath(os.path.join(HERE, run["world_file"]))
             if run.get("world_file") else run["world"])
    cmd = [args.amloc, "fly", "--world", world, "--goals", goals, "--seed",
           str(run["seed"])] + run["args"] + ["-o", tmp]
    t0 = time.time()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
        rc, stderr = p.returncode, p.stderr
    except subprocess.TimeoutExpired as e:
        rc, stderr = "timeout", (e.stderr or b"").decode(errors="replace") \
            if isinstance(e.stderr, bytes) else (e.stderr or "")
    wall = time.time() - t0
    os.makedirs(tmp, exist_ok=True)
    shown = ["RUN_DIR" if c == tmp else
             os.path.relpath(c, ROOT) if os.path.isabs(c) and c.startswith(ROOT + os.sep) else c
             for c in cmd]
    record = dict(run, amloc_sha256=args.amloc_sha256, git_head=args.git_head, command=shown,
                  exit_code=rc, wall_s=round(wall, 3),
                  stderr_tail=stderr.strip().splitlines()[-20:],
                  report=os.path.exists(os.path.join(tmp, "report.json")),
                  started_utc=datetime.datetime.utcfromtimestamp(t0).strftime(
                      "%Y-%m-%dT%H:%M:%SZ"))
    if run["check_snapshots"]:
        record["snapshots"] = check_snapshots(args.amloc, tmp)
    with open(os.path.join(tmp, "run.json"), "w") as f:
        json.dump(record, f, indent=2)
        f.write("\n")
    shutil.rmtree(final, ignore_errors=True)
    os.replace(tmp, final)
    return record


def summary_line(record):
    if not record["report"]:
        return "no report (exit %s)" % record["exit_code"]
    try:
        with open(os.path.join(record["_dir"], "report.json")) as f:
            r = json.load(f)
    except (OSError, ValueError):
        return "unreadable report"
    keys = ("success", "goals_reached", "collisions", "localization_losses",
            "exploration_entries", "duration_s")
    return " ".join("%s=%s" % (k, r.get(k)) for k in keys)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--definition", default=os.path.join(HERE, "experiments.yaml"))
    ap.add_argument("-o", "--out", default=os.path.join(ROOT, "notebooks-data/flight"))
    ap.add_argument("--amloc", default=os.path.join(ROOT, "build/bin/amloc"))
    ap.add_argument("--quick", action="store_true", help="the smoke-run subset (see the YAML)")
    ap.add_argument("--only", default="", help="comma-separated experiment names")
    ap.add_argument("--variants", default="", help="comma-separated planner variants")
    ap.add_argument("--shard", default="0/1", help="i/N: only runs k with k %% N == i")
    ap.add_argument("-j", "--jobs", type=int, default=1, help="parallel amloc fly processes")
    ap.add_argument("--timeout", type=float, default=3600, help="seconds per run")
    ap.add_argument("--stop-at", default="", help="HH:MM (UTC): start no run after this time")
    ap.add_argument("--max-runs", type=int, default=0, help="start at most this many runs")
    ap.add_argument("--retry-errors", action="store_true",
                    help="rerun runs whose amloc fly exited non-zero or left no report")
    ap.add_argument("--list", action="store_true", help="print the runs and their state")
    args = ap.parse_args()
    args.out = os.path.abspath(args.out)
    args.amloc = os.path.abspath(args.amloc)
    only = set(s for s in args.only.split(",") if s)
    runs = load_runs(args.definition, args.quick, only,
                     set(s for s in args.variants.split(",") if s))
    try:
        i, n = (int(x) for x in args.shard.split("/"))
    except ValueError:
        sys.exit("run.py: --shard: expected i/N, got %r" % args.shard)
    if not (n >= 1 and 0 <= i < n):
        sys.exit("run.py: --shard %s: need 0 <= i < N (shards are numbered from 0)" % args.shard)
    runs = [r for k, r in enumerate(runs) if k % n == i]

    def state(run):
        path = os.path.join(args.out, "runs", run["id"], "run.json")
        if not os.path.exists(path):
            return "todo"
        with open(path) as f:
            rec = json.load(f)
        return "done" if rec["exit_code"] == 0 and rec["report"] else "error"

    states = {r["id"]: state(r) for r in runs}
    if args.list:
        for r in runs:
            print("%-5s %s" % (states[r["id"]], r["id"]))
        print("%d runs: %d done, %d error, %d todo" % (
            len(runs), sum(s == "done" for s in states.values()),
            sum(s == "error" for s in states.values()),
            sum(s == "todo" for s in states.values())))
        return
    todo = [r for r in runs if states[r["id"]] == "todo" or
            (args.retry_errors and states[r["id"]] == "error")]
    if args.max_runs > 0:
        todo = todo[:args.max_runs]
    if not os.path.exists(args.amloc):
        sys.exit("run.py: %s does not exist (build the amloc target)" % args.amloc)
    with open(args.amloc, "rb") as f:
        args.amloc_sha256 = hashlib.sha256(f.read()).hexdigest()
    head = subprocess.run(["git", "-C", ROOT, "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    args.git_head = head.stdout.strip() if head.returncode == 0 else None
    stop_at = None
    if args.stop_at:
        hh, mm = (int(x) for x in args.stop_at.split(":"))
        now = datetime.datetime.utcnow()
        stop_at = now.replace(hour=hh, minute=mm, second=0, microsecond=0)
    print("%d runs in this shard, %d to run (%d done already), %d jobs, output %s" % (
        len(runs), len(todo), len(runs) - len(todo), args.jobs, args.out), file=sys.stderr)
    lock = threading.Lock()
    done = [0]
    skipped = [0]
    t_start = time.time()

    def work(run):
        if stop_at and datetime.datetime.utcnow() >= stop_at:
            with lock:
                skipped[0] += 1
            return None
        try:
            rec = do_run(run, args)
        except Exception as e:  # one broken run must not stop the batch
            with lock:
                print("%s: runner error: %s" % (run["id"], e), file=sys.stderr, flush=True)
            return None
        rec["_dir"] = os.path.join(args.out, "runs", run["id"])
        with lock:
            done[0] += 1
            el = time.time() - t_start
            eta = el / done[0] * (len(todo) - done[0] - skipped[0])
            print("[%d/%d] %s (%.0f s): %s  | elapsed %.0f s, eta %.0f s" % (
                done[0], len(todo), run["id"], rec["wall_s"], summary_line(rec), el, eta),
                file=sys.stderr, flush=True)
        return rec

    with futures.ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        list(pool.map(work, todo))
    print("finished %d runs in %.0f s; %d not started (--stop-at)" % (
        done[0], time.time() - t_start, skipped[0]), file=sys.stderr)


if __name__ == "__main__":
    main()
